"""PID family of the Arduino adaptive-PD paper: discrete PID, two-level adaptive PD, outer speed
loop, yaw loop.

The Arduino adaptive-PD paper (two-level adaptive PD on an Arduino UNO) balances its robot with the
discrete PID of
its equations 3-6::

    e(k)     = r(k) - y(k)                      (3)
    e_i(k+1) = e_i(k) + dt * e(k)               (4)
    e_d(k+1) = (e(k) - e(k-1)) / dt             (5)
    u(k)     = kp e(k) + ki e_i(k) + kd e_d(k)  (6)

switches (kp, kd) between two sets "for two ranges of reference angles" (its two-level adaptive
PD), and drives with an outer speed loop whose error passes an "error limit block" (a
saturation, Fig. 17) and becomes the reference angle of the balancing loop. A yaw loop (not in
the paper) lets the family steer.

Block diagram of :class:`PIDBalanceController` (one robot; every array is batch-first, (N,))::

    v_ref --(+)--[sat +/-error_limit]--[speed PID]--[clip tilt_limit]--+
    v -----(-)                                                         |
    phi_ref (reference's own tilt entry, the paper's "offset") -------(+)--> phi_r
    phi_r --(+)--[x angle_per_rad]--[balance PID (eq. 3-6), gains switched]--> u_b --[x -1]--+
    phi ----(-)                                                                              |
    psi_ref, psi_dot_ref vs psi, psi_dot --[PD]--> u_y                                       |
    left  = clip(-u_b - u_y) * command_per_output  <----------------------------------------+
    right = clip(-u_b + u_y) * command_per_output

Sign
----
The balance loop's error follows eq. 3, ``e = phi_r - phi``. A positive wheel command drives the
wheels forward, which pitches the body backward (DESIGN.md), so a robot leaning forward
(``phi > 0``, ``e < 0``) must get a *positive* command: the wheel command is ``-u_b``. With
positive gains, leaning forward drives forward and catches the robot. The speed loop raises the
tilt reference when the robot is slower than asked (``v_ref > v``): leaning further forward is
how a balancing robot accelerates forward. A positive yaw error (turn left, counter-clockwise)
adds to the right wheel and subtracts from the left.

Units
-----
:class:`ControllerUnits` says in which units the gains are written. ``ControllerUnits.si()`` (torque
robots, or voltage robots with SI gains): angle errors in rad, output in the robot's input unit (N m
or V). ``ControllerUnits.arduino_pwm(battery_voltage=...)`` (the Arduino adaptive-PD paper): angle
errors in degrees, output in counts of an 8-bit ``analogWrite`` (+/-255), turned into the voltage
request the contract asks for with ``volts_per_count = battery_voltage / 255``. Time is always
seconds (eq. 4-5's dt). The speed loop is always SI: speed error in m/s in, tilt reference in rad
out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from twipkit.control.base import BuiltinController
from twipkit.errors import ConfigError
from twipkit.names import ADAPTIVE_PD_SETS, STATE_INDEX
from twipkit.validation import check_number

__all__ = [
    "ADAPTIVE_PD_KINDS",
    "ControllerUnits",
    "DiscretePID",
    "PIDBalanceController",
    "PIDGains",
    "SpeedLoop",
    "TwoLevelSchedule",
    "YawLoop",
    "adaptive_pd_controller",
    "adaptive_pd_gains",
]

Indexing = Literal["paper", "immediate"]
AntiWindup = Literal["conditional", "none"]
SwitchSignal = Literal["reference", "error"]
DerivativeSource = Literal["difference", "rate"]

_V = STATE_INDEX["v"]
_PSI, _PSI_DOT = STATE_INDEX["psi"], STATE_INDEX["psi_dot"]
_PHI, _PHI_DOT = STATE_INDEX["phi"], STATE_INDEX["phi_dot"]


def _choice(value: str, allowed: tuple[str, ...], what: str) -> str:
    if value not in allowed:
        raise ConfigError(f"{what} must be one of {list(allowed)}; got {value!r}")
    return value


# ---------------------------------------------------------------------------- gains and units
@dataclass(frozen=True)
class PIDGains:
    """Gains of one discrete PID (the Arduino adaptive-PD paper, eq. 6).

    Attributes
    ----------
    kp : float
        Proportional gain, output unit per error unit.
    ki : float
        Integral gain, output unit per (error unit s).
    kd : float
        Derivative gain, output unit per (error unit / s); eq. 5 divides by dt.
    note : str
        Where the numbers come from: a paper's figure, or "chosen (not published): why".
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    note: str = ""

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            object.__setattr__(self, name, check_number(getattr(self, name), f"PID gain {name}"))

    @property
    def kind(self) -> str:
        """``"P"``, ``"PI"``, ``"PD"`` or ``"PID"`` from which gains are nonzero."""
        return "P" + ("I" if self.ki else "") + ("D" if self.kd else "")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready gains."""
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "note": self.note}


@dataclass(frozen=True)
class ControllerUnits:
    """The units a PID's gains are written in, and how its output becomes the robot's command.

    Attributes
    ----------
    name : str
        ``"si"`` or ``"arduino_pwm"`` (or a user's name).
    angle_per_rad : float
        Controller angle units per radian: 1 (rad) or 180/pi (degrees). Angle errors (tilt,
        yaw) are multiplied by it before the gains act.
    command_per_output : float
        Robot command units (N m or V) per controller output unit: 1 for SI gains,
        ``volts_per_count`` for PWM counts.
    output_limit : float or None
        Saturation of each wheel's output and of the balance PID, in controller output units
        (255 counts for an 8-bit ``analogWrite``); None for no limit.
    angle_unit, output_unit : str
        Names of the units, for descriptions.
    """

    name: str
    angle_per_rad: float
    command_per_output: float
    output_limit: float | None
    angle_unit: str
    output_unit: str

    def __post_init__(self) -> None:
        check_number(self.angle_per_rad, "ControllerUnits.angle_per_rad", positive=True)
        check_number(self.command_per_output, "ControllerUnits.command_per_output", positive=True)
        if self.output_limit is not None:
            check_number(self.output_limit, "ControllerUnits.output_limit", positive=True)

    @classmethod
    def si(cls, *, output_limit: float | None = None, output_unit: str = "N m") -> ControllerUnits:
        """SI gains: errors in rad, output directly in the robot's input unit.

        Parameters
        ----------
        output_limit : float, optional
            Saturation in the robot's input unit (N m or V); None for none.
        output_unit : str
            ``"N m"`` (torque robot) or ``"V"`` (motor robot).
        """
        return cls(name="si", angle_per_rad=1.0, command_per_output=1.0,
                   output_limit=output_limit, angle_unit="rad", output_unit=output_unit)

    @classmethod
    def arduino_pwm(cls, *, battery_voltage: float, max_count: int = 255,
                    degrees: bool = True) -> ControllerUnits:
        """The Arduino adaptive-PD robot's firmware units: degrees in, 8-bit PWM counts out.

        Parameters
        ----------
        battery_voltage : float
            Nominal motor battery voltage, V (12 V for the Arduino adaptive-PD paper).
            ``volts_per_count = battery_voltage / max_count``: full duty requests the full nominal
            voltage.
        max_count : int
            Largest ``analogWrite`` value (255 on an Arduino UNO); also the output limit.
        degrees : bool
            Angle errors in degrees (the Arduino adaptive-PD paper works in degrees); False for
            radians.
        """
        volts = check_number(battery_voltage, "battery_voltage (V)", positive=True)
        counts = check_number(max_count, "max_count", positive=True)
        return cls(name="arduino_pwm", angle_per_rad=(180.0 / math.pi) if degrees else 1.0,
                   command_per_output=volts / counts, output_limit=counts,
                   angle_unit="deg" if degrees else "rad", output_unit="PWM counts")

    @property
    def volts_per_count(self) -> float:
        """Alias of ``command_per_output`` (V per count for PWM units)."""
        return self.command_per_output

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"name": self.name, "angle_per_rad": self.angle_per_rad,
                "command_per_output": self.command_per_output,
                "output_limit": self.output_limit, "angle_unit": self.angle_unit,
                "output_unit": self.output_unit}


# ---------------------------------------------------------------------------- discrete PID
class DiscretePID:
    """A discrete PID's settings: the Arduino adaptive-PD paper, eq. 3-6, with output
    saturation and anti-windup. A description: the law runs compiled in the engine (the
    balance and speed PIDs of :class:`PIDBalanceController`), and the C export writes it out.

    Parameters
    ----------
    gains : PIDGains
        The gains (the adaptive PD switches between two sets: :class:`TwoLevelSchedule`).
    dt : float
        Sample period, s (eq. 4-5's dt).
    output_limit : float, optional
        Symmetric saturation ``|u| <= output_limit``, output units; None for none.
    indexing : {"paper", "immediate"}
        ``"paper"`` (default) reads eq. 6 literally: ``u(k)`` uses ``e_i(k)`` and ``e_d(k)``,
        which eq. 4-5 computed at the previous tick, so the integral excludes the newest
        error and the derivative is one tick old: ``e_d(k) = (e(k-1) - e(k-2)) / dt``.
        ``"immediate"`` uses the values computed this tick, ``e_i(k+1)`` and ``e_d(k+1)``
        (the common firmware form; one tick less phase lag).
    anti_windup : {"conditional", "none"}
        ``"conditional"`` (default): conditional integration (clamping). The integrator
        holds its value on a tick where the unsaturated output exceeds the limit *and*
        integrating would push it further out (``ki * e * u_unsat > 0``); it integrates again
        as soon as the error changes sign or the output leaves saturation. ``"none"``: plain
        eq. 4.

    Notes
    -----
    The law's state per robot: e_i (error unit s), the stored e_d (error unit / s) and
    e(k-1). On a robot's first tick there is no e(k-1); it is taken equal to e(k), so eq. 5
    gives 0 (no derivative kick from the initial error).
    """

    def __init__(self, *, gains: PIDGains, dt: float, output_limit: float | None = None,
                 indexing: Indexing = "paper", anti_windup: AntiWindup = "conditional") -> None:
        if not isinstance(gains, PIDGains):
            raise ConfigError(f"gains must be a PIDGains; got {type(gains).__name__}")
        self.gains = gains
        self.dt = check_number(dt, "PID sample period dt (s)", positive=True)
        self.output_limit = (None if output_limit is None
                             else check_number(output_limit, "PID output_limit", positive=True))
        self.indexing = _choice(indexing, ("paper", "immediate"), "PID indexing")
        self.anti_windup = _choice(anti_windup, ("conditional", "none"), "PID anti_windup")


# ---------------------------------------------------------------------------- adaptive PD
@dataclass(frozen=True)
class TwoLevelSchedule:
    """Two-level adaptive PD (the Arduino adaptive-PD paper): two gain sets chosen by the size of a
    switching signal.

    The Arduino adaptive-PD paper switches (kp, kd) "for two ranges of reference angles". While
    balancing in place the reference angle is constantly 0 and that rule never switches;
    ``signal="error"`` switches on |tilt error| instead, which is what changes while balancing.

    Hysteresis: a robot on the ``near`` set moves to ``far`` when the signal exceeds
    ``enter_far``; it returns to ``near`` only when the signal falls to ``exit_far`` or below.
    A signal moving inside (exit_far, enter_far] never switches, so the gains cannot chatter.

    Attributes
    ----------
    near : PIDGains
        Gains while the signal is small (near upright / small reference angle).
    far : PIDGains
        Gains while the signal is large (after a push, or a large reference angle).
    enter_far : float
        Threshold to switch near -> far, rad.
    exit_far : float
        Threshold to switch far -> near, rad; ``0 <= exit_far < enter_far``.
    signal : {"error", "reference"}
        ``"error"``: |phi_r - phi|; ``"reference"`` (the paper's words): |phi_r|, the tilt
        reference including the speed loop's output.
    note : str
        Where the numbers come from.
    """

    near: PIDGains
    far: PIDGains
    enter_far: float
    exit_far: float
    signal: SwitchSignal = "error"
    note: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.near, PIDGains) or not isinstance(self.far, PIDGains):
            raise ConfigError("TwoLevelSchedule.near and .far must be PIDGains; got "
                              f"{type(self.near).__name__} and {type(self.far).__name__}")
        enter = check_number(self.enter_far, "TwoLevelSchedule.enter_far (rad)")
        leave = check_number(self.exit_far, "TwoLevelSchedule.exit_far (rad)")
        if not 0 <= leave < enter:
            raise ConfigError("the adaptive PD's hysteresis needs 0 <= exit_far < enter_far "
                              f"(rad); got exit_far={leave!r}, enter_far={enter!r}")
        object.__setattr__(self, "enter_far", enter)
        object.__setattr__(self, "exit_far", leave)
        _choice(self.signal, ("error", "reference"), "TwoLevelSchedule.signal")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"near": self.near.to_dict(), "far": self.far.to_dict(),
                "enter_far": self.enter_far, "exit_far": self.exit_far,
                "signal": self.signal, "note": self.note}


# ---------------------------------------------------------------------------- outer loops
@dataclass(frozen=True)
class SpeedLoop:
    """Outer speed loop of the Arduino adaptive-PD paper (Fig. 17): saturated speed error -> tilt
    reference.

    ``phi_r = phi_ref + clip(PID(clip(v_ref - v, +/-error_limit)), +/-tilt_limit)``; the PID
    is eq. 3-6 on the speed error (SI units throughout).

    Attributes
    ----------
    kp : float
        rad of tilt reference per m/s of speed error (positive: too slow -> lean forward).
    ki : float
        rad per m (of integrated speed error); 0 for a P speed loop.
    error_limit : float
        The "error limit block": the speed error is clipped to +/-error_limit, m/s.
    tilt_limit : float or None
        Clip of the loop's output, rad (also the integrator's anti-windup limit).
    """

    kp: float
    error_limit: float
    ki: float = 0.0
    tilt_limit: float | None = None

    def __post_init__(self) -> None:
        check_number(self.kp, "SpeedLoop.kp (rad per m/s)")
        check_number(self.ki, "SpeedLoop.ki (rad per m)")
        check_number(self.error_limit, "SpeedLoop.error_limit (m/s)", positive=True)
        if self.tilt_limit is not None:
            check_number(self.tilt_limit, "SpeedLoop.tilt_limit (rad)", positive=True)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"kp": self.kp, "ki": self.ki, "error_limit": self.error_limit,
                "tilt_limit": self.tilt_limit}


@dataclass(frozen=True)
class YawLoop:
    """PD yaw loop: ``u_y = kp (psi_ref - psi) + kd (psi_dot_ref - psi_dot)``, angles scaled.

    Added differentially: ``right += u_y``, ``left -= u_y`` (positive yaw turns left).

    Attributes
    ----------
    kp : float
        Output unit per angle unit of yaw error (counts/deg for PWM units, N m/rad or V/rad
        for SI units).
    kd : float
        Output unit per (angle unit / s) of yaw-rate error.
    """

    kp: float
    kd: float = 0.0

    def __post_init__(self) -> None:
        check_number(self.kp, "YawLoop.kp")
        check_number(self.kd, "YawLoop.kd")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"kp": self.kp, "kd": self.kd}


# ---------------------------------------------------------------------------- the controller
class PIDBalanceController(BuiltinController):
    """The Arduino adaptive-PD robot's balancing controller: tilt PID or adaptive PD, speed loop,
    yaw loop.

    The module docstring has the block diagram, the signs and the units. The law runs compiled
    in the engine (:class:`~twipkit.control.base.BuiltinController`; step it on observations
    of one's own with :class:`twipkit.sim.engine.ControllerSteps`).

    Parameters
    ----------
    dt : float
        Sample period, s. Everything is discrete already (eq. 3-6); nothing is discretised.
    balance : PIDGains or TwoLevelSchedule
        Gains of the tilt loop (fixed, or the two-level adaptive PD).
    units : ControllerUnits
        Units of the balance and yaw gains and the output saturation.
    speed_loop : SpeedLoop, optional
        Outer speed loop; without it the reference's ``v`` is ignored and the reference's
        ``phi`` alone sets the tilt reference (the paper's "offset in the reference angle").
    yaw_loop : YawLoop, optional
        Yaw loop; without it both wheels get the same command.
    derivative : {"difference", "rate"}
        ``"difference"`` (default): eq. 5's finite difference of the tilt error.
        ``"rate"``: the error rate ``phi_dot_ref - phi_dot`` from the observation (a gyro).
    indexing : {"paper", "immediate"}
        See :class:`DiscretePID` (applies to the balance and speed PIDs).
    anti_windup : {"conditional", "none"}
        See :class:`DiscretePID` (applies to the balance and speed PIDs); default
        ``"conditional"``.

    Notes
    -----
    The observation is a state estimate (N, 6) in ``STATE_NAMES`` order; this controller reads
    ``v``, ``psi``, ``psi_dot``, ``phi`` and ``phi_dot`` (the last only with
    ``derivative="rate"``).
    """

    kind = "pid"

    def __init__(self, *, dt: float, balance: PIDGains | TwoLevelSchedule,
                 units: ControllerUnits, speed_loop: SpeedLoop | None = None,
                 yaw_loop: YawLoop | None = None, derivative: DerivativeSource = "difference",
                 indexing: Indexing = "paper", anti_windup: AntiWindup = "conditional"
                 ) -> None:
        super().__init__(dt=dt)
        if not isinstance(balance, (PIDGains, TwoLevelSchedule)):
            raise ConfigError("balance must be PIDGains or a TwoLevelSchedule; got "
                              f"{type(balance).__name__}")
        if not isinstance(units, ControllerUnits):
            raise ConfigError(f"units must be a ControllerUnits; got {type(units).__name__}")
        if speed_loop is not None and not isinstance(speed_loop, SpeedLoop):
            raise ConfigError(f"speed_loop must be a SpeedLoop or None; got "
                              f"{type(speed_loop).__name__}")
        if yaw_loop is not None and not isinstance(yaw_loop, YawLoop):
            raise ConfigError(f"yaw_loop must be a YawLoop or None; got "
                              f"{type(yaw_loop).__name__}")
        self.balance = balance
        self.units = units
        self.speed_loop = speed_loop
        self.yaw_loop = yaw_loop
        self.derivative = _choice(derivative, ("difference", "rate"), "derivative")
        self.indexing = _choice(indexing, ("paper", "immediate"), "indexing")
        self.anti_windup = _choice(anti_windup, ("conditional", "none"), "anti_windup")
        # the two PIDs as descriptions (validated settings; the C export writes them out)
        default = balance.near if isinstance(balance, TwoLevelSchedule) else balance
        self._balance_pid = DiscretePID(gains=default, dt=self.dt,
                                        output_limit=units.output_limit, indexing=indexing,
                                        anti_windup=anti_windup)
        self._speed_pid = None
        if speed_loop is not None:
            self._speed_pid = DiscretePID(gains=PIDGains(kp=speed_loop.kp, ki=speed_loop.ki),
                                          dt=self.dt, output_limit=speed_loop.tilt_limit,
                                          indexing=indexing, anti_windup=anti_windup)
        self.reset(1)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the gains, loops and units."""
        out = super().describe()
        out.update({
            "balance": self.balance.to_dict(),
            "units": self.units.to_dict(),
            "speed_loop": None if self.speed_loop is None else self.speed_loop.to_dict(),
            "yaw_loop": None if self.yaw_loop is None else self.yaw_loop.to_dict(),
            "derivative": self.derivative,
            "indexing": self.indexing,
            "anti_windup": self.anti_windup,
        })
        return out


# ------------------------------------------------------- gain sets of the Arduino adaptive-PD robot
ADAPTIVE_PD_KINDS: tuple[str, ...] = ADAPTIVE_PD_SETS   # declared once (twipkit.names)
"""Kinds :func:`adaptive_pd_gains` knows. Only ``PD_7_20`` and ``PD_4_40`` are published values."""

_DEG = math.pi / 180.0


def adaptive_pd_gains(kind: str, *, loop_period: float | None = None,
                      signal: SwitchSignal = "error") -> PIDGains | TwoLevelSchedule:
    """Balance-loop gains of the Arduino adaptive-PD robot's controllers, in its PWM units.

    Units: error in degrees, output in 8-bit PWM counts (use with
    ``ControllerUnits.arduino_pwm``): kp counts/deg, ki counts/(deg s), kd counts/(deg/s).

    Published (the Arduino adaptive-PD paper, Figs. 13 and 14): ``"PD_7_20"`` (kp = 7, kd = 20) and
    ``"PD_4_40"`` (kp = 4, kd = 40). The paper gives NO values for P alone, PI, PID or either
    adaptive set; the values below are twipkit's choices, each with its reason in its ``note``:

    * ``"P"``: kp = 7, the larger published kp (the paper says kp was "reduced to a minimum
      level" when D was added, so its P may have run higher). 7 is kept because it pairs with
      :func:`adaptive_pd_controller`'s default speed loop (see there).
    * ``"PI"``: kp = 7, ki = 5. P's kp plus a modest integral; the paper's PI "does not
      balance" (no damping), and this is there to reproduce that row of its Table 1.
    * ``"PID"``: kp = 7, ki = 2, kd = 20: the published PD_7_20 with a small integral
      (Table 1: "overshoot increases").
    * ``"adaptive_untuned"``: the two published PD sets paired by us: near = PD_4_40 (soft,
      reduced overshoot), far = PD_7_20 (stiffer, resists pushes); far above 3 deg, back
      below 1.5 deg. The 1.5 deg hysteresis band is several times the tilt noise left by the
      complementary filter at a = 0.8.
    * ``"adaptive_tuned"``: near kp = 5, kd = 30; far kp = 9, kd = 25; far above 2 deg, back
      below 1 deg: a stiffer far set for push recovery, a near set between the two published
      ones. Illustrative, not tuned against a model here.

    Parameters
    ----------
    kind : str
        One of :data:`ADAPTIVE_PD_KINDS`.
    loop_period : float, optional
        Eq. 5 divides by dt, and read that way the printed kd (20 or 40 counts per deg/s) is
        very large. If the firmware omitted the division (kd multiplying the per-loop change
        e(k) - e(k-1), common in Arduino code), give its loop period in s: kd is converted to
        eq. 5's units as ``kd * loop_period``. Default None: kd as printed, per eq. 5.
    signal : {"error", "reference"}
        Switching signal of the adaptive kinds (see :class:`TwoLevelSchedule`); the paper's
        words are "reference angles", the default is |tilt error|.

    Returns
    -------
    PIDGains or TwoLevelSchedule

    Examples
    --------
    >>> from twipkit import adaptive_pd_gains
    >>> g = adaptive_pd_gains("PD_7_20")          # Fig. 13: counts/deg, counts/(deg/s)
    >>> g.kp, g.ki, g.kd
    (7.0, 0.0, 20.0)
    """
    _choice(kind, ADAPTIVE_PD_KINDS, "Arduino adaptive-PD controller kind")
    scale = 1.0 if loop_period is None else check_number(loop_period, "loop_period (s)",
                                                         positive=True)
    how = "" if loop_period is None else f"; kd read per loop and scaled by {scale:g} s"

    def gains(kp: float, ki: float, kd: float, note: str) -> PIDGains:
        return PIDGains(kp=kp, ki=ki, kd=kd * scale, note=note + how)

    published = "published: the Arduino adaptive-PD paper, Fig. {}, counts/deg and counts/(deg/s)"
    chosen = "chosen (not published): "
    if kind == "PD_7_20":
        return gains(7.0, 0.0, 20.0, published.format(13))
    if kind == "PD_4_40":
        return gains(4.0, 0.0, 40.0, published.format(14))
    if kind == "P":
        return gains(7.0, 0.0, 0.0, chosen + "the larger published kp; the paper gives no "
                     "P value")
    if kind == "PI":
        return gains(7.0, 5.0, 0.0, chosen + "P's kp plus a modest integral; the paper's "
                     "PI does not balance")
    if kind == "PID":
        return gains(7.0, 2.0, 20.0, chosen + "published PD kp=7, kd=20 plus a small integral")
    _choice(signal, ("error", "reference"), "adaptive switching signal")
    if kind == "adaptive_untuned":
        return TwoLevelSchedule(
            near=gains(4.0, 0.0, 40.0, published.format(14)),
            far=gains(7.0, 0.0, 20.0, published.format(13)),
            enter_far=3.0 * _DEG, exit_far=1.5 * _DEG, signal=signal,
            note=chosen + "the two published PD sets paired, thresholds 3 / 1.5 deg")
    return TwoLevelSchedule(
        near=gains(5.0, 0.0, 30.0, chosen + "between the published PD sets"),
        far=gains(9.0, 0.0, 25.0, chosen + "stiffer for push recovery"),
        enter_far=2.0 * _DEG, exit_far=1.0 * _DEG, signal=signal,
        note=chosen + "illustrative tuned sets, thresholds 2 / 1 deg")


def adaptive_pd_controller(*, dt: float, battery_voltage: float, kind: str,
                           speed_loop: SpeedLoop | None = None, yaw_loop: YawLoop | None = None,
                           loop_period: float | None = None, signal: SwitchSignal = "error",
                           indexing: Indexing = "paper") -> PIDBalanceController:
    """The Arduino adaptive-PD robot's controller in its firmware units (degrees in, 8-bit PWM
    counts out).

    Parameters
    ----------
    dt : float
        Controller sample period, s.
    battery_voltage : float
        Nominal motor battery voltage, V (the Arduino adaptive-PD paper: 12 V); sets
        ``volts_per_count``.
    kind : str
        Balance-loop gains, one of :data:`ADAPTIVE_PD_KINDS` (see :func:`adaptive_pd_gains`).
    speed_loop : SpeedLoop, optional
        Default: ``SpeedLoop(kp=1.8, error_limit=0.1, tilt_limit=0.2)`` (rad per m/s, m/s,
        rad) -- chosen, not published. Why 1.8: on the ``arduino_pd`` preset's upright Jacobian
        linearisation (strong back-EMF through the 46:1 gear: the motor is speed-source-like),
        tilt feedback alone leaves an unstable real pole and the speed loop is what closes it,
        by feeding back ``kp * speed_gain`` counts per m/s that cancel the back-EMF's
        ``Ke * gear / radius`` volts per m/s and a little more. With kind ``"P"`` (kp = 7
        counts/deg) at dt = 10 ms, speed gains from about 1.55 to 1.9 rad per m/s balance it,
        1.8 with the most margin (tests/test_pid.py). The stable speed gain scales roughly as
        1 / kp, so it has to be re-chosen for other balance gains
        (:mod:`twipkit.studies.adaptive_pd` chooses it per controller).
    yaw_loop : YawLoop, optional
        Default: ``YawLoop(kp=2.0, kd=0.2)`` (counts/deg, counts/(deg/s)) -- chosen.
    loop_period, signal : see :func:`adaptive_pd_gains`.
    indexing : see :class:`DiscretePID`.
    """
    return PIDBalanceController(
        dt=dt,
        balance=adaptive_pd_gains(kind, loop_period=loop_period, signal=signal),
        units=ControllerUnits.arduino_pwm(battery_voltage=battery_voltage),
        speed_loop=speed_loop if speed_loop is not None else SpeedLoop(
            kp=1.8, error_limit=0.1, tilt_limit=0.2),
        yaw_loop=yaw_loop if yaw_loop is not None else YawLoop(kp=2.0, kd=0.2),
        indexing=indexing,
    )
