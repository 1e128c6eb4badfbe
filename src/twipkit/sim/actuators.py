"""Actuators: what stands between a controller's command and the plant's input.

Two kinds, one per input unit (DESIGN.md conventions):

* :class:`TorqueActuator` (torque-input robots, N m): a symmetric torque limit and an optional
  first-order lag (a current loop / motor driver)::

      tau_target = clip(u_request, -torque_limit, +torque_limit)
      T tau' = tau_target - tau

* :class:`PWMMotorDriver` (robots with DC motors, V): an H-bridge driven by a PWM duty that
  the firmware computes from the voltage it *requests* and the battery's *nominal* voltage,
  while the motor sees the battery's *actual*, sagging, voltage::

      duty      = quantise(clip(u_request / V_nominal, -1, 1), pwm_bits)
      V_batt    = V_nominal - R_internal * i_batt        (i_batt of the previous substep)
      u_applied = duty * V_batt, and 0 where |duty * V_batt| < deadzone

  This is why the Arduino adaptive-PD robot shows a "high dependence on the voltage of the battery":
  the
  same duty gives less voltage, hence less torque, as the battery sags or runs down
  (``battery_voltage`` below the nominal one models a partly discharged battery).

The classes describe the law (validated settings); the law itself runs compiled in the engine
(:mod:`twipkit.sim.engine`), per robot: at every controller tick the request is latched (a
PWM driver turns it into its duty), and once per RK4 substep of ``h`` s the actuator gives
the input held constant over that substep (zero-order hold at the substep level), so the
plant integration stays a fixed-step RK4 with a constant input.
``twipkit.sim.engine.ActuatorSteps(actuator, model, batch=N, h=h)`` runs that compiled law
on requests and states of one's own (``set_request``, ``apply``, ``duty``).
Back-EMF and the motor's electrical equation are part of the plant (the generated voltage
model), not of the actuator.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.model.plant import Plant
from twipkit.validation import check_number

__all__ = ["Actuator", "IdealActuator", "PWMMotorDriver", "TorqueActuator"]





class Actuator:
    """Base class: maps the (N, 2) command request to the (N, 2) plant input.

    Attributes
    ----------
    input_unit : str or None
        ``"N m"`` or ``"V"``: the robot input unit this actuator drives; None for any.
    kind : str
        Short name.
    """

    input_unit: str | None = None
    kind: str = "ideal"

    def __init__(self) -> None:
        self.batch = 0

    def reset(self, batch: int, *, model: Plant | None = None,
              params: np.ndarray | None = None
              ) -> None:
        """Check the actuator fits ``model``'s input unit, for ``batch`` robots.

        Parameters
        ----------
        batch : int
            Number of robots.
        model : TwipModel or LinearPlant, optional
            The plant (a motor driver needs its armature current).
        params : numpy.ndarray (N, 19), optional
            Per-robot parameter rows of the plant (None: the model's own).
        """
        if self.input_unit is not None and model is not None and \
                model.input_unit != self.input_unit:
            raise ConfigError(f"{type(self).__name__} drives robots whose input is "
                              f"{self.input_unit!r}; robot {model.name!r} takes "
                              f"{model.input_unit!r}")
        self.batch = int(batch)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {"kind": self.kind}


class IdealActuator(Actuator):
    """The plant gets exactly the command requested (no limit, no lag)."""


class TorqueActuator(Actuator):
    """Wheel-torque drive of a torque-input robot: limit and optional first-order lag.

    Parameters
    ----------
    torque_limit : float or None
        Largest torque magnitude per wheel, N m (> 0); None for no limit.
    time_constant : float
        First-order lag time constant T, s (>= 0; 0 = no lag).

    Notes
    -----
    The lag is integrated exactly for a target held over each substep; the input over a
    substep is the lag output *averaged* over it (``tau_target + (tau0 - tau_target) T/h
    (1 - exp(-h/T))``), which is the constant input that transfers the same impulse, so the
    RK4 substep needs no extra state.
    """

    input_unit = "N m"
    kind = "torque"

    def __init__(self, *, torque_limit: float | None, time_constant: float = 0.0) -> None:
        super().__init__()
        self.torque_limit = None if torque_limit is None else check_number(
            torque_limit, "actuator torque_limit (N m)", positive=True)
        self.time_constant = check_number(time_constant, "actuator time_constant (s)",
                                     non_negative=True)

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {"kind": self.kind, "torque_limit": self.torque_limit,
                "time_constant": self.time_constant}


class PWMMotorDriver(Actuator):
    """PWM H-bridge on a battery driving a robot's two DC motors (voltage-input robots).

    Parameters
    ----------
    nominal_voltage : float
        Battery voltage the firmware assumes when turning a voltage request into a duty, V.
    battery_voltage : float, optional
        Actual open-circuit battery voltage, V (default: the nominal one). Lower values model
        a discharged battery.
    internal_resistance : float
        Battery internal resistance, ohm (>= 0; 0 = no sag).
    pwm_bits : int or None
        PWM resolution: the duty is rounded to a multiple of 1 / (2**pwm_bits - 1) (8 bits:
        255 steps per direction, an Arduino ``analogWrite``); None for a continuous duty.
    deadzone : float
        Applied voltages below this magnitude give no drive, V (>= 0): driver dead time and
        the motor's breakaway voltage.
    decay : {"brake", "coast"}
        What the bridge does in the off part of each PWM period. ``"brake"`` (drive-brake,
        locked anti-phase, slow decay): the motor is shorted, so it sees the average voltage
        ``duty * V_batt`` and its back-EMF brakes it at any duty. ``"coast"`` (sign-magnitude
        with fast decay): every switch opens and, with the armature inductance neglected, the
        current stops at once, so the motor only conducts during the on-time: its average
        current is ``|duty| (sign(duty) V_batt - e) / R`` (plus the freewheel diodes' current
        back into the battery when ``|e| > V_batt``). At small duties it then barely brakes:
        the drive behaves far more like a torque source, which is how many hobby robots with
        high-ratio gear motors balance on a tilt PD alone. The plant receives the equivalent
        terminal voltage ``e + R i_avg``.

    Notes
    -----
    Battery sag uses the battery current of the *previous* substep (the current is a function
    of the applied voltage, so using the present one would need an implicit solve):
    ``i_batt = sum_k duty_k * i_k`` over both motors, with ``i_k`` the armature current from
    :meth:`TwipModel.motor_current` at the substep's starting state and the voltage applied
    in the previous substep. The duty is ``round_half_away(clip(V_request / V_nominal, -1,
    1) * levels) / levels`` (a firmware's ``(int)(duty * 255 + 0.5)``); the battery starts
    at its open-circuit voltage. That is the average supply current of an ideal H-bridge
    (``V_batt i_batt = sum V_k i_k``); it equals the total motor current at full duty and
    goes negative (charging) when a motor brakes regeneratively.
    """

    input_unit = "V"
    kind = "pwm"

    def __init__(self, *, nominal_voltage: float, battery_voltage: float | None = None,
                 internal_resistance: float = 0.0, pwm_bits: int | None = 8,
                 deadzone: float = 0.0, decay: str = "brake") -> None:
        super().__init__()
        self.nominal_voltage = check_number(nominal_voltage, "actuator nominal_voltage (V)",
                                       positive=True)
        self.battery_voltage = self.nominal_voltage if battery_voltage is None else check_number(
            battery_voltage, "actuator battery_voltage (V)", positive=True)
        self.internal_resistance = check_number(internal_resistance,
                                           "actuator internal_resistance (ohm)",
                                           non_negative=True)
        if pwm_bits is not None and (isinstance(pwm_bits, bool) or not isinstance(
                pwm_bits, (int, np.integer)) or not 1 <= pwm_bits <= 32):
            raise ConfigError(f"actuator pwm_bits must be an integer from 1 to 32 (or None "
                              f"for a continuous duty); got {pwm_bits!r}")
        self.pwm_bits = None if pwm_bits is None else int(pwm_bits)
        self.deadzone = check_number(deadzone, "actuator deadzone (V)", non_negative=True)
        if decay not in ("brake", "coast"):
            raise ConfigError(f"actuator decay must be 'brake' or 'coast'; got {decay!r}")
        self.decay = decay

    @property
    def levels(self) -> int | None:
        """Duty steps per direction (``2**pwm_bits - 1``), None for a continuous duty."""
        return None if self.pwm_bits is None else 2 ** self.pwm_bits - 1

    def reset(self, batch: int, *, model: Plant | None = None,
              params: np.ndarray | None = None
              ) -> None:
        """Check the model (a voltage-input robot, whose motor current the law needs)."""
        super().reset(batch, model=model, params=params)
        if model is None:
            raise ConfigError("PWMMotorDriver.reset needs the model (for the motor current)")

    def describe(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {"kind": self.kind, "nominal_voltage": self.nominal_voltage,
                "battery_voltage": self.battery_voltage,
                "internal_resistance": self.internal_resistance, "pwm_bits": self.pwm_bits,
                "deadzone": self.deadzone, "decay": self.decay}
