"""Robot parameters: a validated, frozen description of a physical TWIP robot.

Robots come from TOML files (schema in DESIGN.md) or preset names (``twip robots``). A preset
may also be a *published linear model* (a paper's A and B with no physical parameters); it
loads as a :class:`~twipkit.model.linear.LinearModel` through :func:`load_robot`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass

from twipkit.errors import ParameterError
from twipkit.io import read_toml
from twipkit.validation import check_number

if TYPE_CHECKING:  # a published linear-model robot loads as one (a type, not a run-time import)
    from twipkit.model.linear import LinearModel

__all__ = [
    "PARAM_NAMES",
    "MotorParams",
    "RobotParams",
    "list_presets",
    "load_params",
    "load_robot",
    "preset_path",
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
        where = f"robot {self.name!r}"
        for name in _POSITIVE:
            _check_number(getattr(self, name), name, where, positive=True)
        for name in _NON_NEGATIVE:
            _check_number(getattr(self, name), name, where, positive=False)
        _check_number(self.slope, "slope", where, positive=None)
        if abs(self.slope) >= math.pi / 2:
            raise ParameterError(f"{where}: slope must be in (-pi/2, pi/2) rad; got {self.slope}")
        if self.motor is not None:
            for name in ("gear_ratio", "resistance", "voltage_limit"):
                _check_number(getattr(self.motor, name), f"motor.{name}", where, positive=True)
            for name in ("rotor_inertia", "torque_constant", "back_emf_constant"):
                _check_number(getattr(self.motor, name), f"motor.{name}", where, positive=False)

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

_POSITIVE = ("gravity", "body_mass", "com_height", "inertia_pitch", "inertia_yaw",
             "inertia_roll", "wheel_mass", "wheel_radius", "half_track", "wheel_inertia_spin",
             "wheel_inertia_diameter")
_NON_NEGATIVE = ("friction_body_wheel", "friction_wheel_ground")


def _check_number(value: Any, name: str, where: str, *, positive: bool | None) -> None:
    # positive: True -> > 0, False -> >= 0, None -> any finite number
    check_number(value, f"{where}: {name}", positive=positive is True,
                 non_negative=positive is False, error=ParameterError)


# --------------------------------------------------------------------------- TOML schema
# section -> {key: (field name, required)}
_SCHEMA: dict[str, dict[str, tuple[str, bool]]] = {
    "robot": {"name": ("name", True), "source": ("source", True), "gravity": ("gravity", True),
              "notes": ("notes", False)},
    "body": {"mass": ("body_mass", True), "com_height": ("com_height", True),
             "inertia_pitch": ("inertia_pitch", True), "inertia_yaw": ("inertia_yaw", True),
             "inertia_roll": ("inertia_roll", True)},
    "wheel": {"mass": ("wheel_mass", True), "radius": ("wheel_radius", True),
              "half_track": ("half_track", True), "inertia_spin": ("wheel_inertia_spin", True),
              "inertia_diameter": ("wheel_inertia_diameter", True)},
    "motor": {k: (k, True) for k in ("gear_ratio", "rotor_inertia", "torque_constant",
                                     "back_emf_constant", "resistance", "voltage_limit")},
    "friction": {"body_wheel": ("friction_body_wheel", False),
                 "wheel_ground": ("friction_wheel_ground", False)},
    "ground": {"slope": ("slope", False)},
}
_REQUIRED_SECTIONS = ("robot", "body", "wheel")
_LINEAR_SECTIONS = ("robot", "linear_model")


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


def _read_toml(robot: str | Path) -> tuple[dict[str, Any], str]:
    text_path = Path(robot)
    if isinstance(robot, str) and not robot.endswith(".toml") and robot in list_presets():
        text_path = preset_path(robot)
    elif not text_path.is_file():
        if isinstance(robot, str) and not robot.endswith(".toml"):
            preset_path(robot)  # raises with the list of presets
        raise ParameterError(f"robot file {str(robot)!r} does not exist")
    data = read_toml(text_path, what="robot file", error=ParameterError)
    return data, str(text_path)


def load_robot(robot: str | Path | RobotParams) -> RobotParams | LinearModel:
    """Load a robot: a :class:`RobotParams`, or a published ``LinearModel`` preset.

    Parameters
    ----------
    robot : str or Path or RobotParams
        A preset name (``twip robots``), a path to a robot TOML file, or parameters.
    """
    if isinstance(robot, RobotParams):
        return robot
    data, where = _read_toml(robot)
    if "linear_model" in data:
        return _linear_from_dict(data, where)
    return params_from_dict(data, where)


def load_params(robot: str | Path | RobotParams) -> RobotParams:
    """Like :func:`load_robot`, but the robot must have physical parameters."""
    loaded = load_robot(robot)
    if not isinstance(loaded, RobotParams):
        raise ParameterError(f"robot {robot!s} is a published linear model without physical "
                             "parameters; this needs a physical robot (e.g. muhammad2013)")
    return loaded


def params_from_dict(data: dict[str, Any], where: str = "<dict>") -> RobotParams:
    """Build :class:`RobotParams` from a parsed robot TOML document, validating every key."""
    unknown_sections = sorted(set(data) - set(_SCHEMA))
    if unknown_sections:
        raise ParameterError(f"{where}: unknown section [{unknown_sections[0]}]; expected "
                             f"{', '.join('[' + s + ']' for s in _SCHEMA)}")
    fields: dict[str, Any] = {}
    for section in _SCHEMA:
        if section not in data:
            if section in _REQUIRED_SECTIONS:
                raise ParameterError(f"{where}: missing section [{section}]")
            continue
        table = data[section]
        if not isinstance(table, dict):
            raise ParameterError(f"{where}: [{section}] must be a table of keys")
        schema = _SCHEMA[section]
        for key in table:
            if key not in schema:
                raise ParameterError(f"{where}: unknown key {section}.{key}; expected one of "
                                     f"{', '.join(schema)}")
        for key, (field_name, required) in schema.items():
            if key in table:
                fields[field_name] = table[key]
            elif required:
                raise ParameterError(f"{where}: missing key {section}.{key}")
    motor = None
    if "motor" in data:
        motor = MotorParams(**{k: fields.pop(k) for k in _SCHEMA["motor"]})
    notes = fields.pop("notes", ())
    if isinstance(notes, str) or not all(isinstance(n, str) for n in notes):
        raise ParameterError(f"{where}: robot.notes must be a list of strings")
    for key in ("name", "source"):
        if not isinstance(fields[key], str) or not fields[key]:
            raise ParameterError(f"{where}: robot.{key} must be a non-empty string")
    try:
        return RobotParams(motor=motor, notes=tuple(notes), **fields)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def _linear_from_dict(data: dict[str, Any], where: str) -> Any:
    import numpy as np

    from twipkit.model.linear import LinearModel

    unknown = sorted(set(data) - set(_LINEAR_SECTIONS))
    if unknown:
        raise ParameterError(f"{where}: unknown section [{unknown[0]}] in a linear-model robot")
    robot, lin = data.get("robot", {}), data["linear_model"]
    for key in ("name", "source"):
        if key not in robot:
            raise ParameterError(f"{where}: missing key robot.{key}")
    expected = {"A", "B", "input_unit", "notes"}
    for key in lin:
        if key not in expected:
            raise ParameterError(f"{where}: unknown key linear_model.{key}; expected one of "
                                 f"{', '.join(sorted(expected))}")
    for key in ("A", "B", "input_unit"):
        if key not in lin:
            raise ParameterError(f"{where}: missing key linear_model.{key}")
    try:
        A = np.array(lin["A"], dtype=float)
        B = np.array(lin["B"], dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}: linear_model.A and .B must be tables of numbers") from None
    if A.shape != (6, 6) or B.shape != (6, 2) or not np.all(np.isfinite(A)) or not np.all(
            np.isfinite(B)):
        raise ParameterError(f"{where}: linear_model.A must be 6x6 and B 6x2, finite; got "
                             f"{A.shape} and {B.shape}")
    return LinearModel(A=A, B=B, E=None, operating_point={}, operating_input=np.zeros(2),
                       method="published", robot=robot["name"], input_unit=lin["input_unit"],
                       source=robot["source"])
