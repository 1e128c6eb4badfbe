"""The robot file: a physical robot (body, wheels, optional motors, friction, ground) or a
published linear model (a paper's A and B). Declared once here; :mod:`twipkit.params`
reads files with it and checks every :class:`~twipkit.params.RobotParams` against it.

Every key's unit, meaning and bounds are in the field descriptions (the key reference in
docs/ is generated from them).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field

from twipkit.config.base import Table
from twipkit.config.fields import NonEmptyStr, angle, fail, given, number

__all__ = ["Body", "Friction", "Ground", "LinearModelTable", "LinearRobotFile", "Motor",
           "PhysicalRobotFile", "RobotInfo", "Wheel", "robot_model_for"]

# Upper bounds far beyond any two-wheeled robot (a car weighs 1e3 kg): values past them are
# typos or overflow tests, refused with the key instead of overflowing the model
_KG = number("kg", gt=0, lt=1e5)
_M = number("m", gt=0, lt=1e3)
_KGM2 = number("kg m^2", gt=0, lt=1e6)


class RobotInfo(Table):
    """[robot]: what the robot is and where its numbers come from."""

    name: NonEmptyStr
    """Short name, shown in results and plots."""
    source: NonEmptyStr
    """Where the numbers come from (a paper, a datasheet, your measurements)."""
    gravity: number("m/s^2", gt=0, lt=1e3) = 9.81  # type: ignore[valid-type]
    """Gravitational acceleration, m/s^2."""
    notes: list[str] = Field(default_factory=list)
    """Free-text notes (assumptions, measurements), a list of strings."""


class LinearRobotInfo(RobotInfo):
    """[robot] of a published linear model (gravity is inside its A matrix)."""

    gravity: number("m/s^2", gt=0, lt=1e3) | None = None  # type: ignore[valid-type]
    """Not used by a linear model (its A matrix holds gravity); allowed for symmetry."""


class Body(Table):
    """[body]: the pendulum body above the axle (everything but the wheels)."""

    mass: _KG  # type: ignore[valid-type]
    """Body mass, kg (everything but the two wheels)."""
    com_height: _M  # type: ignore[valid-type]
    """Height of the body's centre of mass above the wheel axle, m."""
    inertia_pitch: _KGM2  # type: ignore[valid-type]
    """Body moment of inertia about the pitch axis through its centre of mass (parallel to
    the axle), kg m^2."""
    inertia_yaw: _KGM2  # type: ignore[valid-type]
    """Body moment of inertia about the vertical axis through its centre of mass, kg m^2."""
    inertia_roll: _KGM2  # type: ignore[valid-type]
    """Body moment of inertia about the forward axis through its centre of mass, kg m^2."""


class Wheel(Table):
    """[wheel]: one of the two identical wheels."""

    mass: _KG  # type: ignore[valid-type]
    """Mass of one wheel, kg."""
    radius: _M  # type: ignore[valid-type]
    """Wheel radius, m."""
    half_track: _M  # type: ignore[valid-type]
    """Half the distance between the two wheels' contact points, m (axle midpoint to a
    wheel)."""
    inertia_spin: _KGM2  # type: ignore[valid-type]
    """One wheel's moment of inertia about its axle, kg m^2 (a uniform disc: m r^2 / 2)."""
    inertia_diameter: _KGM2  # type: ignore[valid-type]
    """One wheel's moment of inertia about a diameter, kg m^2 (a uniform disc: m r^2 / 4)."""


class Motor(Table):
    """[motor]: a brushed DC motor with a gear head on each wheel (armature inductance
    neglected). With it the robot's inputs are motor voltages (V); without, wheel torques."""

    gear_ratio: number("", gt=0, lt=1e5)  # type: ignore[valid-type]
    """Rotor turns per wheel turn (relative to the body), dimensionless."""
    rotor_inertia: number("kg m^2", ge=0, lt=1e3)  # type: ignore[valid-type]
    """Rotor inertia about its axis, kg m^2 (reflected through the gear head by the
    model)."""
    torque_constant: number("N m/A", ge=0, lt=1e3)  # type: ignore[valid-type]
    """Motor torque constant at the rotor, N m/A."""
    back_emf_constant: number("V s/rad", ge=0, lt=1e3)  # type: ignore[valid-type]
    """Back-EMF constant at the rotor, V s/rad (equal to the torque constant in SI units for
    an ideal motor)."""
    resistance: number("ohm", gt=0, lt=1e6)  # type: ignore[valid-type]
    """Armature (terminal) resistance, ohm."""
    voltage_limit: number("V", gt=0, lt=1e5)  # type: ignore[valid-type]
    """Largest voltage the drive can apply, V."""


class Friction(Table):
    """[friction]: viscous friction (linear in speed)."""

    body_wheel: number("N m s/rad", ge=0, lt=1e6) = 0.0  # type: ignore[valid-type]
    """Between body and wheel (bearing, gear head), N m s/rad of relative wheel speed."""
    wheel_ground: number("N m s/rad", ge=0, lt=1e6) = 0.0  # type: ignore[valid-type]
    """Rolling resistance between wheel and ground, N m s/rad of wheel speed."""


class Ground(Table):
    """[ground]: the surface the robot drives on."""

    slope: angle(gt=-math.pi / 2, lt=math.pi / 2) = 0.0  # type: ignore[valid-type]
    """Ground slope, rad (or "5deg"), uphill along the world +X axis."""


class PhysicalRobotFile(Table):
    """A robot file with physical parameters: [robot], [body], [wheel] required; [motor],
    [friction], [ground] optional."""

    robot: RobotInfo
    body: Body
    wheel: Wheel
    motor: Motor | None = None
    friction: Friction = Field(default_factory=Friction)
    ground: Ground = Field(default_factory=Ground)


def _matrix(rows: int, cols: int) -> Any:
    def check(value: Any) -> list[list[float]]:
        shape = f"{rows} rows of {cols} numbers"
        if not isinstance(value, list) or len(value) != rows or not all(
                isinstance(r, list) and len(r) == cols for r in value):
            raise fail(f"expected {shape}; got {given(value)}")
        for i, row in enumerate(value):
            for j, v in enumerate(row):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(
                        v):
                    raise fail(f"expected {shape}, finite; row {i + 1} item {j + 1} is "
                               f"{given(v)}")
        return [[float(v) for v in row] for row in value]

    from typing import Annotated

    from pydantic import PlainValidator, WithJsonSchema

    schema = {"type": "array", "minItems": rows, "maxItems": rows,
              "items": {"type": "array", "minItems": cols, "maxItems": cols,
                        "items": {"type": "number"}}}
    return Annotated[list, PlainValidator(check), WithJsonSchema(schema)]


class LinearModelTable(Table):
    """[linear_model]: a published linearised model dx/dt = A x + B u, states x, v, psi,
    psi_dot, phi, phi_dot; inputs left, right."""

    A: _matrix(6, 6)  # type: ignore[valid-type]
    """State matrix, 6 rows of 6 numbers (1/s, state units)."""
    B: _matrix(6, 2)  # type: ignore[valid-type]
    """Input matrix, 6 rows of 2 numbers (left, right), state unit per input unit and s."""
    input_unit: Literal["N m", "V"]
    """What the inputs are: wheel torques ("N m") or motor voltages ("V")."""
    notes: list[str] = Field(default_factory=list)
    """Free-text notes."""


class LinearRobotFile(Table):
    """A robot file holding a published linear model: [robot] and [linear_model] only."""

    robot: LinearRobotInfo
    linear_model: LinearModelTable


def robot_model_for(data: Any) -> type[Table]:
    """The schema a parsed robot document follows: linear if it has [linear_model]."""
    if isinstance(data, dict) and "linear_model" in data:
        return LinearRobotFile
    return PhysicalRobotFile
