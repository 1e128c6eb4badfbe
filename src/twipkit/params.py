"""Robot parameters: a validated, frozen description of a physical TWIP robot.

Robots come from TOML files (schema: :mod:`twipkit.config.robot`; key reference:
docs/reference/robot.md) or preset names (``twip robots``). A preset
may also be a *published linear model* (a paper's A and B with no physical parameters): this
module reads its file (:func:`read_robot_file`) but builds no model; it loads as a
:class:`~twipkit.model.linear.LinearModel` through :func:`twipkit.model.load_robot`
(the model layer, where that type lives).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from twipkit.errors import ParameterError
from twipkit.io import read_toml

__all__ = [
    "PARAM_NAMES",
    "MotorParams",
    "RobotParams",
    "is_linear_robot",
    "list_presets",
    "load_params",
    "preset_path",
    "read_robot_file",
]


@dataclass(frozen=True)
class MotorParams:
    """A brushed DC motor with a gear head, one per wheel (armature inductance neglected).

    Attributes
    ----------
    gear_ratio : float
        Rotor turns per wheel turn relative to the body, dimensionless (> 0).
    rotor_inertia : float
        Rotor inertia about its axis, kg m^2 (>= 0).
    torque_constant : float
        N m / A (>= 0).
    back_emf_constant : float
        V s / rad (>= 0).
    resistance : float
        Armature resistance, ohm (> 0).
    voltage_limit : float
        Largest voltage the drive can apply, V (> 0).
    """

    gear_ratio: float
    rotor_inertia: float
    torque_constant: float
    back_emf_constant: float
    resistance: float
    voltage_limit: float


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of a two-wheeled inverted pendulum robot, SI units.

    ::

              |  body: mass, inertias about its centre of mass G
              G
              |  com_height (axle to G)
        ======O======   axle, wheels of radius wheel_radius at +/- half_track
    """

    name: str
    source: str
    gravity: float
    body_mass: float
    com_height: float
    inertia_pitch: float
    inertia_yaw: float
    inertia_roll: float
    wheel_mass: float
    wheel_radius: float
    half_track: float
    wheel_inertia_spin: float
    wheel_inertia_diameter: float
    motor: MotorParams | None = None
    friction_body_wheel: float = 0.0
    friction_wheel_ground: float = 0.0
    slope: float = 0.0
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        # the robot file's schema is the one definition of what a robot may be
        from twipkit.config.messages import validate
        from twipkit.config.robot import PhysicalRobotFile

        validate(PhysicalRobotFile, self.document(), f"robot {self.name!r}", ParameterError)

    def document(self) -> dict[str, Any]:
        """The robot file's document (sections and keys of the file, SI values)."""
        doc: dict[str, Any] = {
            "robot": {"name": self.name, "source": self.source, "gravity": self.gravity,
                      "notes": list(self.notes)},
            "body": {"mass": self.body_mass, "com_height": self.com_height,
                     "inertia_pitch": self.inertia_pitch, "inertia_yaw": self.inertia_yaw,
                     "inertia_roll": self.inertia_roll},
            "wheel": {"mass": self.wheel_mass, "radius": self.wheel_radius,
                      "half_track": self.half_track, "inertia_spin": self.wheel_inertia_spin,
                      "inertia_diameter": self.wheel_inertia_diameter},
        }
        if self.motor is not None:
            doc["motor"] = dataclasses.asdict(self.motor)
        doc["friction"] = {"body_wheel": self.friction_body_wheel,
                           "wheel_ground": self.friction_wheel_ground}
        doc["ground"] = {"slope": self.slope}
        return doc

    @property
    def input_unit(self) -> str:
        """``"V"`` for a robot with motors (inputs are voltages), else ``"N m"``."""
        return "V" if self.motor is not None else "N m"

    def vector(self) -> list[float]:
        """Parameters in :data:`PARAM_NAMES` order, for the generated numeric code.

        A robot without motors has gear ratio 1 and zero rotor inertia and motor constants.
        """
        m = self.motor
        motor = (
            (m.gear_ratio, m.rotor_inertia, m.torque_constant, m.back_emf_constant, m.resistance)
            if m is not None
            else (1.0, 0.0, 0.0, 0.0, 1.0)
        )
        return [
            self.gravity, self.body_mass, self.com_height, self.inertia_pitch, self.inertia_yaw,
            self.inertia_roll, self.wheel_mass, self.wheel_radius, self.half_track,
            self.wheel_inertia_spin, self.wheel_inertia_diameter, *motor,
            self.friction_body_wheel, self.friction_wheel_ground, self.slope,
        ]

    def scaled(self, *, body_mass: float = 1.0, body_inertia: float = 1.0) -> RobotParams:
        """A copy with the body's mass and/or its three inertias multiplied by factors.

        Muhammad et al. (2013)'s robustness test doubles both (``scaled(body_mass=2,
        body_inertia=2)``).
        """
        return dataclasses.replace(
            self,
            name=f"{self.name} (mass x{body_mass:g}, inertia x{body_inertia:g})",
            body_mass=self.body_mass * body_mass,
            inertia_pitch=self.inertia_pitch * body_inertia,
            inertia_yaw=self.inertia_yaw * body_inertia,
            inertia_roll=self.inertia_roll * body_inertia,
        )

    def table(self) -> list[tuple[str, float | str, str]]:
        """Rows (name, value, unit) for printing."""
        rows: list[tuple[str, float | str, str]] = [
            ("name", self.name, ""), ("source", self.source, ""),
            ("gravity", self.gravity, "m/s^2"), ("body.mass", self.body_mass, "kg"),
            ("body.com_height", self.com_height, "m"),
            ("body.inertia_pitch", self.inertia_pitch, "kg m^2"),
            ("body.inertia_yaw", self.inertia_yaw, "kg m^2"),
            ("body.inertia_roll", self.inertia_roll, "kg m^2"),
            ("wheel.mass", self.wheel_mass, "kg"), ("wheel.radius", self.wheel_radius, "m"),
            ("wheel.half_track", self.half_track, "m"),
            ("wheel.inertia_spin", self.wheel_inertia_spin, "kg m^2"),
            ("wheel.inertia_diameter", self.wheel_inertia_diameter, "kg m^2"),
        ]
        if self.motor is not None:
            m = self.motor
            rows += [
                ("motor.gear_ratio", m.gear_ratio, ""),
                ("motor.rotor_inertia", m.rotor_inertia, "kg m^2"),
                ("motor.torque_constant", m.torque_constant, "N m/A"),
                ("motor.back_emf_constant", m.back_emf_constant, "V s/rad"),
                ("motor.resistance", m.resistance, "ohm"),
                ("motor.voltage_limit", m.voltage_limit, "V"),
            ]
        rows += [
            ("friction.body_wheel", self.friction_body_wheel, "N m s/rad"),
            ("friction.wheel_ground", self.friction_wheel_ground, "N m s/rad"),
            ("ground.slope", self.slope, "rad"),
        ]
        return rows


PARAM_NAMES: tuple[str, ...] = (
    "gravity", "body_mass", "com_height", "inertia_pitch", "inertia_yaw", "inertia_roll",
    "wheel_mass", "wheel_radius", "half_track", "wheel_inertia_spin", "wheel_inertia_diameter",
    "gear_ratio", "rotor_inertia", "torque_constant", "back_emf_constant", "resistance",
    "friction_body_wheel", "friction_wheel_ground", "slope",
)
"""Order of the parameter vector the generated code takes (:meth:`RobotParams.vector`)."""


def list_presets() -> list[str]:
    """Names of the robot presets shipped with twipkit."""
    folder = resources.files("twipkit") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def preset_path(name: str) -> Path:
    """Path of the preset TOML file called ``name``."""
    if name not in list_presets():
        raise ParameterError(f"unknown robot {name!r}: expected a preset name "
                             f"({', '.join(list_presets())}) or a path to a robot TOML file")
    return Path(str(resources.files("twipkit") / "presets" / f"{name}.toml"))


def robot_file_path(robot: str | Path) -> Path:
    """The file of a robot preset name or robot file.

    Raises
    ------
    ParameterError
        An unknown preset, a missing file.
    """
    text_path = Path(robot)
    if isinstance(robot, str) and not robot.endswith(".toml") and robot in list_presets():
        return preset_path(robot)
    if not text_path.is_file():
        if isinstance(robot, str) and not robot.endswith(".toml"):
            preset_path(robot)  # raises with the list of presets
        raise ParameterError(f"robot file {str(robot)!r} does not exist")
    return text_path


def read_robot_file(robot: str | Path) -> tuple[dict[str, Any], str]:
    """The parsed TOML of a robot preset name or robot file, and the name errors give it.

    Raises
    ------
    ParameterError
        An unknown preset, a missing file, invalid TOML.
    """
    text_path = robot_file_path(robot)
    data = read_toml(text_path, what="robot file", error=ParameterError)
    return data, str(text_path)


def is_linear_robot(data: dict[str, Any]) -> bool:
    """Whether a parsed robot file is a published linear model ([linear_model])."""
    return "linear_model" in data


def load_params(robot: str | Path | RobotParams) -> RobotParams:
    """The physical parameters of a robot (preset name, robot file or parameters).

    Raises
    ------
    ParameterError
        A bad file, or a published linear model (no physical parameters).
    """
    if isinstance(robot, RobotParams):
        return robot
    # the same file with the same contents gives the same parameters: kept, as studies and
    # sweeps ask for one robot thousands of times (reading the bytes is cheap; parsing and
    # validating them is what costs, about 2 ms)
    path = robot_file_path(robot)
    try:
        contents = path.read_bytes()
    except OSError:
        contents = None             # read_robot_file below says what is wrong
    key = (str(robot), str(path.resolve()), contents)
    if contents is not None and key in _LOADED:
        return _LOADED[key]
    data, where = read_robot_file(robot)
    if is_linear_robot(data):
        raise ParameterError(f"robot {robot!s} is a published linear model without physical "
                             "parameters; this needs a physical robot (e.g. muhammad2013)")
    params = params_from_dict(data, where)
    if contents is not None:
        if len(_LOADED) >= 64:
            _LOADED.clear()
        _LOADED[key] = params
    return params


_LOADED: dict[tuple[str, str, bytes | None], RobotParams] = {}
"""Robot files read by :func:`load_params` (RobotParams are frozen: safe to share)."""


def params_from_dict(data: dict[str, Any], where: str = "<dict>") -> RobotParams:
    """Build :class:`RobotParams` from a parsed robot TOML document, validating every key
    against the robot file's schema (:mod:`twipkit.config.robot`)."""
    from twipkit.config.messages import validate
    from twipkit.config.robot import PhysicalRobotFile

    doc = validate(PhysicalRobotFile, data, where, ParameterError)
    return params_from_document(doc)


def params_from_document(doc: Any) -> RobotParams:
    """:class:`RobotParams` from a validated :class:`~twipkit.config.robot.PhysicalRobotFile`."""
    motor = None if doc.motor is None else MotorParams(**doc.motor.model_dump())
    return RobotParams(
        name=doc.robot.name, source=doc.robot.source, gravity=doc.robot.gravity,
        body_mass=doc.body.mass, com_height=doc.body.com_height,
        inertia_pitch=doc.body.inertia_pitch, inertia_yaw=doc.body.inertia_yaw,
        inertia_roll=doc.body.inertia_roll, wheel_mass=doc.wheel.mass,
        wheel_radius=doc.wheel.radius, half_track=doc.wheel.half_track,
        wheel_inertia_spin=doc.wheel.inertia_spin,
        wheel_inertia_diameter=doc.wheel.inertia_diameter, motor=motor,
        friction_body_wheel=doc.friction.body_wheel,
        friction_wheel_ground=doc.friction.wheel_ground, slope=doc.ground.slope,
        notes=tuple(doc.robot.notes))
