"""A MuJoCo model (MJCF) of a twipkit robot, and the map between its state and twipkit's.

What is exported, and how each part of twipkit's model (:mod:`twipkit.model.symbolic`) is
written in MuJoCo's terms::

            chassis: slides X, Y, Z, hinges yaw (z), roll (x), pitch (y), all at the axle O;
            |        inertial = body mass at com_height, inertias (roll, pitch, yaw) about G
            G
            |
    wheel_left =====O===== wheel_right    hinges about the axle, relative to the chassis;
     (sphere R)              (sphere R)   collision spheres of the wheel radius

* **Body and wheels**: the chassis carries the body's mass at ``com_height`` above the axle
  with its principal inertias; each wheel is a hinge on the chassis with its mass and its
  spin and diametral inertias (axisymmetric, so hinging it on the pitching chassis instead of
  the heading frame changes nothing).
* **Rolling without slip**: each wheel touches the ground through a *sphere* of the wheel's
  radius (``condim=3``, elliptic cone, friction 50, stiff ``solref``/``solimp``, and MuJoCo's
  no-slip solver): a sphere touches the plane at one point below the wheel centre, as the
  twipkit model's thin wheel does, with no scrubbing torque when turning (a cylinder would
  touch along a line). This is MuJoCo's own way to roll: a no-slip condition is
  non-holonomic, and MuJoCo's equality constraints are holonomic (positions only), so
  coupling the wheel joints to the chassis slides by equalities can express rolling only on
  a straight line. The contact is soft, so agreement with twipkit is to about 1e-4 of each
  signal's range, not to round-off (``tests/test_export_mjcf.py``).
* **Height and roll**: the chassis keeps its Z slide and roll hinge, so the ground's normal
  force is real (twipkit's model has no roll and a rigid ground: in MuJoCo these two degrees
  of freedom stay within about 1e-6 m and 1e-6 rad).
* **Motors**: one actuator per wheel joint. Without a ``[motor]`` the inputs are wheel
  torques (``motor``, gear 1); with one, voltages: ``general`` actuators with gear
  ``gear_ratio``, gain ``K_t / R_a`` and velocity bias ``-K_t K_e / R_a``, so the wheel torque
  is ``N K_t (V - K_e N w_rel) / R_a`` (twipkit's law); ``ctrlrange`` is the voltage limit.
* **Rotor inertia**: a fixed tendon ``pitch + gear_ratio * wheel`` with armature
  ``rotor_inertia``: its kinetic energy ``J_r (phi_dot + N w_rel)^2 / 2`` is exactly the rotor
  of twipkit's model (the rotor turns with the body plus ``N`` times the wheel's rate relative
  to it). A joint armature ``N^2 J_r`` would miss the coupling of rotor and pitch.
* **Friction**: ``body_wheel`` is the wheel joint's damping (it acts on the wheel's rate
  relative to the body, with the reaction on the body); ``wheel_ground`` is the damping of a
  fixed tendon ``pitch + wheel``, the wheel's absolute spin rate.
* **Slope**: the ground plane and the robot sit in a frame turned by the slope about the
  world's y axis; gravity points straight down, so a viewer shows the hill. Downhill is -x of
  that frame, as in twipkit (a positive slope pulls the robot toward -x).

The state map (:func:`twip_state`, :func:`set_twip_state`) reads and writes twipkit's six
states and the position ``X, Y`` in the slope frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import ParameterError
from twipkit.names import N_STATES
from twipkit.params import RobotParams, load_params

__all__ = ["JOINTS", "MjcfOptions", "mjcf_xml", "set_twip_state", "twip_state", "write_mjcf"]

JOINTS: tuple[str, ...] = ("X", "Y", "Z", "yaw", "roll", "pitch", "wheel_left", "wheel_right")
"""Joint names of the exported model, in qpos / qvel order (one coordinate each)."""


@dataclass(frozen=True)
class MjcfOptions:
    """Simulation settings written into the model's ``<option>`` and contacts.

    Attributes
    ----------
    timestep : float
        Integration step, s.
    friction : float
        Sliding friction coefficient of wheel and ground: high, so the wheels never slip.
    solref : tuple of float
        Contact time constant (s) and damping ratio: stiff, a few timesteps.
    noslip_iterations : int
        Iterations of MuJoCo's no-slip solver, which removes the soft contact's creep.
    integrator : str
        MuJoCo's integrator (``"RK4"``: with 0.1 ms steps the exported model follows
        twipkit's to about 1e-4 of each signal's range).
    solimp : tuple of float
        Contact impedance (``dmin, dmax, width``): near 1, a hard contact.
    """

    timestep: float = 0.0001
    friction: float = 50.0
    solref: tuple[float, float] = (0.0002, 1.0)
    noslip_iterations: int = 20
    integrator: str = "RK4"
    solimp: tuple[float, float, float] = (0.999, 0.9999, 0.0001)

    def __post_init__(self) -> None:
        for name, value in (("timestep", self.timestep), ("friction", self.friction),
                            ("solref[0]", self.solref[0]), ("solref[1]", self.solref[1])):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"MJCF option {name} must be a positive number; got "
                                     f"{value!r}")
        if self.solref[0] < 2 * self.timestep:
            raise ParameterError(f"MJCF option solref[0] ({self.solref[0]} s) must be at least "
                                 f"two timesteps ({2 * self.timestep} s) for a stable contact")
        if self.integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
            raise ParameterError(f"MJCF option integrator must be RK4, Euler, implicit or "
                                 f"implicitfast; got {self.integrator!r}")
        if isinstance(self.noslip_iterations, bool) or not isinstance(
                self.noslip_iterations, int) or self.noslip_iterations < 0:
            raise ParameterError(f"MJCF option noslip_iterations must be a non-negative "
                                 f"integer; got {self.noslip_iterations!r}")


def _f(value: float) -> str:
    return repr(float(value))


def _check_inertia(name: str, values: tuple[float, float, float]) -> None:
    # A rigid body's principal inertias obey the triangle inequality; MuJoCo refuses others.
    a, b, c = values
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        if p + q < r * (1.0 - 1e-12):
            raise ParameterError(f"{name} inertias {values} kg m^2 are not those of a rigid body "
                                 f"(each must be at most the sum of the other two); MuJoCo "
                                 f"cannot load them")


def mjcf_xml(robot: str | Path | RobotParams, *, options: MjcfOptions | None = None) -> str:
    """The MJCF document of a robot (module docstring for what it contains).

    Parameters
    ----------
    robot : str or Path or RobotParams
        A preset name, a robot TOML file or parameters; a physical robot (a published linear
        model has no bodies to export).
    options : MjcfOptions, optional
        Timestep and contact settings.

    Returns
    -------
    str
        The XML text; ``mujoco.MjModel.from_xml_string`` loads it.

    Examples
    --------
    >>> xml = mjcf_xml("muhammad2013")
    >>> "<mujoco model=\\"muhammad2013\\">" in xml
    True
    """
    p = load_params(robot)
    o = options or MjcfOptions()
    _check_inertia(f"robot {p.name!r}: body", (p.inertia_roll, p.inertia_pitch, p.inertia_yaw))
    _check_inertia(f"robot {p.name!r}: wheel", (p.wheel_inertia_diameter,
                                                p.wheel_inertia_spin,
                                                p.wheel_inertia_diameter))
    R, L, d = p.wheel_radius, p.half_track, p.com_height
    m = p.motor
    width = 0.25 * R
    if m is None:
        limit = None
        actuator = "\n".join(
            f'    <motor name="{side}" joint="wheel_{side}" gear="1"/>'
            for side in ("left", "right"))
        unit = "wheel torque, N m"
    else:
        limit = m.voltage_limit
        gain = m.torque_constant / m.resistance
        bias = -m.torque_constant * m.back_emf_constant / m.resistance
        actuator = "\n".join(
            f'    <general name="{side}" joint="wheel_{side}" gear="{_f(m.gear_ratio)}" '
            f'gainprm="{_f(gain)}" biastype="affine" biasprm="0 0 {_f(bias)}" '
            f'ctrlrange="{_f(-limit)} {_f(limit)}"/>' for side in ("left", "right"))
        unit = "motor voltage, V"
    tendons = []
    if m is not None and m.rotor_inertia > 0:
        for side in ("left", "right"):
            tendons.append(
                f'    <fixed name="rotor_{side}" armature="{_f(m.rotor_inertia)}">\n'
                f'      <joint joint="pitch" coef="1"/>\n'
                f'      <joint joint="wheel_{side}" coef="{_f(m.gear_ratio)}"/>\n'
                f'    </fixed>')
    if p.friction_wheel_ground > 0:
        for side in ("left", "right"):
            tendons.append(
                f'    <fixed name="ground_{side}" damping="{_f(p.friction_wheel_ground)}">\n'
                f'      <joint joint="pitch" coef="1"/>\n'
                f'      <joint joint="wheel_{side}" coef="1"/>\n'
                f'    </fixed>')
    tendon = ("  <tendon>\n" + "\n".join(tendons) + "\n  </tendon>\n") if tendons else ""
    # MuJoCo mixes the two geoms' contact parameters (solref and solimp averaged, friction
    # the larger): the floor gets the same ones, or its defaults (solref 0.02 s) would soften
    # the contact tenfold and let the wheels creep sideways in turns.
    ground = (f'condim="3" friction="{_f(o.friction)} 0 0" '
              f'solref="{_f(o.solref[0])} {_f(o.solref[1])}" '
              f'solimp="{" ".join(_f(v) for v in o.solimp)}"')
    contact = f'contype="0" conaffinity="1" {ground}'

    visual = 'contype="0" conaffinity="0"'
    wheel_inertia = (f"{_f(p.wheel_inertia_diameter)} {_f(p.wheel_inertia_spin)} "
                     f"{_f(p.wheel_inertia_diameter)}")
    wheels = []
    for side, y in (("left", L), ("right", -L)):
        wheels.append(f'''      <body name="wheel_{side}" pos="0 {_f(y)} 0">
        <joint name="wheel_{side}" type="hinge" axis="0 1 0"
               damping="{_f(p.friction_body_wheel)}"/>
        <inertial pos="0 0 0" mass="{_f(p.wheel_mass)}"
                  diaginertia="{wheel_inertia}"/>
        <geom name="contact_{side}" type="sphere" size="{_f(R)}" group="3" rgba="0 0 0 0"
              {contact}/>
        <geom name="tyre_{side}" type="cylinder" size="{_f(R)} {_f(width / 2)}"
              euler="1.5707963267948966 0 0" {visual} rgba="0.15 0.15 0.15 1"/>
        <geom name="spoke_{side}" type="box"
              size="{_f(0.9 * R)} {_f(width * 0.55)} {_f(0.08 * R)}" {visual}
              rgba="0.85 0.6 0.1 1"/>
      </body>''')
    body_h = max(2.0 * d, 1.5 * R)
    return f'''<mujoco model="{p.name}">
  <!-- twipkit export of robot {p.name!r} ({p.source}).
       Inputs (actuators left, right): {unit}. Joints (qpos/qvel order): {", ".join(JOINTS)}.
       See twipkit.export.mjcf for how each part of twipkit's model is written here. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="{_f(o.timestep)}" gravity="0 0 {_f(-p.gravity)}" integrator="{o.integrator}"
          cone="elliptic" noslip_iterations="{o.noslip_iterations}"/>
  <visual><global offwidth="960" offheight="720"/></visual>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <frame name="ground" euler="0 {_f(-p.slope)} 0">
      <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="0"
            rgba="0.8 0.85 0.9 1" {ground}/>
      <body name="chassis" pos="0 0 {_f(R)}">
        <joint name="X" type="slide" axis="1 0 0"/>
        <joint name="Y" type="slide" axis="0 1 0"/>
        <joint name="Z" type="slide" axis="0 0 1"/>
        <joint name="yaw" type="hinge" axis="0 0 1"/>
        <joint name="roll" type="hinge" axis="1 0 0"/>
        <joint name="pitch" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 {_f(d)}" mass="{_f(p.body_mass)}"
                  diaginertia="{_f(p.inertia_roll)} {_f(p.inertia_pitch)} {_f(p.inertia_yaw)}"/>
        <geom name="body" type="box" pos="0 0 {_f(body_h / 2)}"
              size="{_f(0.3 * R)} {_f(0.8 * L)} {_f(body_h / 2)}" {visual} rgba="0.2 0.4 0.8 1"/>
        <site name="com" pos="0 0 {_f(d)}" size="{_f(0.1 * R)}"/>
{chr(10).join(wheels)}
      </body>
    </frame>
  </worldbody>
{tendon}  <actuator>
{actuator}
  </actuator>
</mujoco>
'''


def write_mjcf(robot: str | Path | RobotParams, out: str | Path, *,
               options: MjcfOptions | None = None) -> Path:
    """Write :func:`mjcf_xml` of ``robot`` to ``out`` (a ``.xml`` file); returns the path."""
    text = mjcf_xml(robot, options=options)
    out = Path(out)
    if out.suffix.lower() != ".xml":
        raise ParameterError(f"--out: expected a file name ending in .xml; got {str(out)!r}")
    if out.exists() and out.is_dir():
        raise ParameterError(f"--out: {str(out)!r} is a folder; expected a .xml file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return out


def _joint_index(model: Any) -> tuple[np.ndarray, np.ndarray]:
    import mujoco

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINTS]
    if min(ids) < 0:
        missing = [n for n, i in zip(JOINTS, ids) if i < 0]
        raise ParameterError(f"not a twipkit MJCF model: joints {missing} are missing")
    return (np.array([model.jnt_qposadr[i] for i in ids]),
            np.array([model.jnt_dofadr[i] for i in ids]))


def twip_state(model: Any, data: Any) -> np.ndarray:
    """twipkit's state and position from a MuJoCo state of an exported model.

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        Set up by :func:`set_twip_state` (which starts the wheel angles so that the
        odometric ``x`` below is the state's).

    Returns
    -------
    numpy.ndarray (8,)
        ``x`` (m, from the wheel angles: ``R`` times the mean absolute wheel turn), ``v``
        (m/s, the axle's velocity along the heading), ``psi``, ``psi_dot``, ``phi``,
        ``phi_dot`` (rad, rad/s), then ``X``, ``Y`` (m, in the slope frame).
    """
    qa, va = _joint_index(model)
    q, u = data.qpos[qa], data.qvel[va]
    R = 0.5 * (model.geom_size[_geom(model, "contact_left")][0]
               + model.geom_size[_geom(model, "contact_right")][0])
    psi = q[3]
    v = u[0] * math.cos(psi) + u[1] * math.sin(psi)
    x = R * (0.5 * (q[6] + q[7]) + q[5])
    return np.array([x, v, psi, u[3], q[5], u[5], q[0], q[1]])


def _geom(model: Any, name: str) -> int:
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def set_twip_state(model: Any, data: Any, state: np.ndarray, *, X: float = 0.0,
                   Y: float = 0.0) -> None:
    """Put an exported model in twipkit state ``state`` (6,), rolling without slip.

    The wheels' angles start at ``x / R - phi`` (so that ``R`` times their mean absolute turn
    is ``x``: :func:`twip_state`) and their rates are those of rolling (twipkit's
    ``(v -/+ L psi_dot) / R - phi_dot``), so no contact starts by slipping. Calls
    ``mujoco.mj_forward``.
    """
    import mujoco

    s = np.asarray(state, dtype=float).reshape(-1)
    if s.shape != (N_STATES,) or not np.all(np.isfinite(s)):
        raise ParameterError(f"state must be 6 finite numbers (x, v, psi, psi_dot, phi, "
                             f"phi_dot); got {np.shape(state)}")
    qa, va = _joint_index(model)
    R = model.geom_size[_geom(model, "contact_left")][0]
    L = model.body_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "wheel_left")][1]
    x, v, psi, w, phi, pd = s
    data.qpos[:] = 0.0
    data.qvel[:] = 0.0
    data.qpos[qa] = [X, Y, 0.0, psi, 0.0, phi, x / R - phi, x / R - phi]
    data.qvel[va] = [v * math.cos(psi), v * math.sin(psi), 0.0, w, 0.0, pd,
                     (v - L * w) / R - pd, (v + L * w) / R - pd]
    mujoco.mj_forward(model, data)
