"""From a motor's data sheet to the robot file's ``[motor]`` table, with unit checks.

A brushed DC gear motor's data sheet gives the rated voltage ``V``, the no-load speed
``w0``, the stall torque ``T_s`` and the stall current ``I_s`` (sometimes the no-load
current ``I_0``, the terminal resistance ``R``), quoted either at the gearbox's output
shaft or at the motor's own shaft, and the gear ratio ``G``. The ideal DC motor
(armature inductance neglected, as in twipkit's model) then has, on the motor side::

    R   = V / I_s                  (or the measured terminal resistance)
    k_t = T_s,motor / I_s          N m / A   torque constant (stall: all current is torque)
    k_e = (V - I_0 R) / w0,motor   V s / rad back-EMF constant (no load: V = I_0 R + k_e w0)

with ``T_s,motor = T_s / G`` and ``w0,motor = G w0`` for figures quoted at the gearbox.
In SI units ``k_t`` and ``k_e`` are the same number (power balance of an ideal motor), so
their ratio is a unit check: a ratio near ``G`` or ``1/G`` means the torque and the speed
were quoted on different sides of the gearbox; near ``60 / (2 pi) = 9.55`` an rpm taken
for rad/s; near 0.098 or 0.0071 a torque in kgf cm or oz in taken for N m. Real motors
lose some stall torque to friction and gearbox efficiency, so ``k_t`` from the stall torque
is typically 70-100 % of ``k_e``: ratios within [0.5, 2] pass (outside the 0.85-1.15 band
with a warning), anything else is an error that names the likely mistake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twipkit.errors import ParameterError
from twipkit.params import MotorParams
from twipkit.validation import check_number

__all__ = ["MotorDatasheet", "MotorFit", "motor_from_datasheet", "motor_toml"]

RATIO_ERROR = (0.5, 2.0)
"""k_t / k_e outside this range is an error (a unit or gearbox-side mistake)."""
RATIO_WARN = (0.85, 1.15)
"""k_t / k_e outside this range (but inside :data:`RATIO_ERROR`) gives a warning."""


@dataclass(frozen=True)
class MotorDatasheet:
    """What a builder reads off a gear motor's data sheet, SI units.

    Attributes
    ----------
    rated_voltage : float
        V (> 0).
    no_load_speed : float
        rad/s (> 0), at the side named by ``side``.
    stall_torque : float
        N m (> 0), at the side named by ``side``.
    stall_current : float or None
        A (> 0); needed unless ``resistance`` is given.
    gear_ratio : float
        Motor turns per wheel turn (>= 1 for a reduction).
    side : {"gearbox", "motor"}
        Where the speed and torque are quoted: the gearbox's output shaft or the motor's.
    resistance : float or None
        Measured terminal resistance, ohm; overrides ``V / I_s``.
    no_load_current : float
        A (>= 0), 0 if not given.
    rotor_inertia : float or None
        kg m^2 (motor side, with the gear head's input stage), None if not given.
    voltage_limit : float or None
        The most the drive applies (the battery), V; the rated voltage if None.
    """

    rated_voltage: float
    no_load_speed: float
    stall_torque: float
    stall_current: float | None
    gear_ratio: float
    side: str
    resistance: float | None = None
    no_load_current: float = 0.0
    rotor_inertia: float | None = None
    voltage_limit: float | None = None


@dataclass(frozen=True)
class MotorFit:
    """The ``[motor]`` table derived from a data sheet, and what the checks found.

    Attributes
    ----------
    motor : MotorParams
        The table (motor side, SI).
    ratio : float
        k_t / k_e (1 for an ideal motor).
    warnings : tuple of str
        Things a builder should look at (rotor inertia missing, k_t and k_e 15-50 % apart,
        a measured resistance far from V / I_s).
    wheel_stall_torque : float
        Stall torque at the wheel at the voltage limit, N m (``G k_t V / R``).
    wheel_no_load_speed : float
        No-load wheel speed relative to the body at the voltage limit, rad/s
        (``V / (G k_e)``).
    """

    motor: MotorParams
    ratio: float
    warnings: tuple[str, ...]
    wheel_stall_torque: float
    wheel_no_load_speed: float


def _figure(value: float | None, what: str, *, positive: bool = False,
            non_negative: bool = False) -> float:
    """A datasheet figure: the one number check (twipkit.validation), as a ParameterError."""
    return check_number(value, what, positive=positive, non_negative=non_negative,
                        error=ParameterError)


def _diagnose(ratio: float, gear: float) -> str:
    """The likely mistakes behind a k_t / k_e ratio far from 1 (k_t too large by the factor
    a mistake would make it)."""
    candidates = [
        (2 * math.pi / 60, "the no-load speed looks like rad/s given with an rpm suffix"),
        (60 / (2 * math.pi), "the no-load speed looks like rpm given as rad/s (add an rpm "
                             "suffix)"),
        (1 / 9.80665e-2, "the stall torque looks like kgf cm given as N m (add a kgcm "
                         "suffix)"),
        (1 / 7.0615518e-3, "the stall torque looks like oz in given as N m (add an ozin "
                           "suffix)"),
        (1e3, "the stall torque looks like mN m given as N m (add an mNm suffix)"),
        (1e-3, "the stall torque looks like N m given with an mNm suffix"),
    ]
    if gear != 1.0:
        candidates += [
            (gear, "the stall torque is quoted at the gearbox and the no-load speed at the "
                   "motor (or --side is wrong for one of them): give both on one side"),
            (1.0 / gear, "the no-load speed is quoted at the gearbox and the stall torque at "
                         "the motor (or --side is wrong for one of them): give both on one "
                         "side"),
        ]
    # every candidate within a factor 1.3 of the ratio (kgf cm and rpm are 7 % apart)
    found = [text for c, text in candidates if abs(math.log(ratio / c)) < math.log(1.3)]
    return "; or ".join(found) if found else "check the units and the side of every figure"


def motor_from_datasheet(sheet: MotorDatasheet) -> MotorFit:
    """Derive the ``[motor]`` table (module docstring for the relations and checks).

    Raises
    ------
    ParameterError
        A figure missing or out of range, or k_t and k_e more than a factor 2 apart (a unit
        or gearbox-side mistake, named in the message).
    """
    V = _figure(sheet.rated_voltage, "rated voltage (V)", positive=True)
    w0 = _figure(sheet.no_load_speed, "no-load speed (rad/s)", positive=True)
    Ts = _figure(sheet.stall_torque, "stall torque (N m)", positive=True)
    G = _figure(sheet.gear_ratio, "gear ratio", positive=True)
    I0 = _figure(sheet.no_load_current, "no-load current (A)", non_negative=True)
    if sheet.side not in ("gearbox", "motor"):
        raise ParameterError(f"side must be 'gearbox' or 'motor' (where the speed and torque "
                             f"are quoted); got {sheet.side!r}")
    warnings: list[str] = []
    Is = None if sheet.stall_current is None else _figure(sheet.stall_current,
                                                          "stall current (A)", positive=True)
    if sheet.resistance is not None:
        R = _figure(sheet.resistance, "resistance (ohm)", positive=True)
        if Is is not None and not 0.7 < (V / Is) / R < 1.4:
            warnings.append(f"the measured resistance {R:g} ohm and V / I_stall = "
                            f"{V / Is:g} ohm differ by more than 30 %; the measured one is "
                            "used (brush and wiring resistance add to a data sheet's)")
        if Is is None:
            Is = V / R
    elif Is is None:
        raise ParameterError("give the stall current (A) or a measured resistance (ohm): the "
                             "resistance cannot be found from speed and torque alone")
    else:
        R = V / Is
    if I0 >= Is:
        raise ParameterError(f"no-load current {I0:g} A must be below the stall current "
                             f"{Is:g} A")
    torque_motor = Ts / G if sheet.side == "gearbox" else Ts
    speed_motor = w0 * G if sheet.side == "gearbox" else w0
    kt = torque_motor / Is
    ke = (V - I0 * R) / speed_motor
    ratio = kt / ke
    if not RATIO_ERROR[0] <= ratio <= RATIO_ERROR[1]:
        raise ParameterError(
            f"torque constant {kt:.4g} N m/A (stall torque / stall current) and back-EMF "
            f"constant {ke:.4g} V s/rad (voltage / no-load speed) must agree in SI units for a "
            f"DC motor; they are a factor {ratio:.3g} apart: {_diagnose(ratio, G)}")
    if not RATIO_WARN[0] <= ratio <= RATIO_WARN[1]:
        warnings.append(f"k_t / k_e = {ratio:.3f}: more than 15 % from 1; friction and gearbox "
                        "losses lower the stall torque, but check the figures' units and side")
    if sheet.rotor_inertia is None:
        warnings.append("rotor_inertia is not on the data sheet you gave: it is written as 0; "
                        "take it from the motor's data sheet (g cm^2 x 1e-7 = kg m^2) or "
                        "identify it from a log (twip identify --free rotor_inertia)")
        J = 0.0
    else:
        J = _figure(sheet.rotor_inertia, "rotor inertia (kg m^2)", non_negative=True)
    limit = V if sheet.voltage_limit is None else _figure(sheet.voltage_limit,
                                                          "voltage limit (V)", positive=True)
    motor = MotorParams(gear_ratio=G, rotor_inertia=J, torque_constant=kt,
                        back_emf_constant=ke, resistance=R, voltage_limit=limit)
    return MotorFit(motor=motor, ratio=ratio, warnings=tuple(warnings),
                    wheel_stall_torque=G * kt * limit / R,
                    wheel_no_load_speed=limit / (G * ke))


def motor_toml(fit: MotorFit, *, source: str = "") -> str:
    """The ``[motor]`` table as TOML text, with comments giving the derived figures."""
    m = fit.motor
    lines = [f"# [motor] from a data sheet{' (' + source + ')' if source else ''}: "
             f"k_t / k_e = {fit.ratio:.3f}",
             f"# at the wheel, at {m.voltage_limit:g} V: stall torque "
             f"{fit.wheel_stall_torque:.4g} N m, no-load speed {fit.wheel_no_load_speed:.4g} "
             "rad/s",
             "[motor]",
             f"gear_ratio = {m.gear_ratio!r}",
             f"rotor_inertia = {m.rotor_inertia!r}   # kg m^2"
             + ("  NOT GIVEN: set it" if m.rotor_inertia == 0.0 else ""),
             f"torque_constant = {m.torque_constant:.6g}   # N m / A",
             f"back_emf_constant = {m.back_emf_constant:.6g}   # V s / rad",
             f"resistance = {m.resistance:.6g}   # ohm",
             f"voltage_limit = {m.voltage_limit!r}   # V"]
    return "\n".join(lines) + "\n"
