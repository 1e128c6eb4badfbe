"""An excitation experiment for identification, and the accuracy it is expected to give.

The experiment (``twip identify --plan``):

1. **balancing with excitation**: a safe balancing controller (twipkit's LQR at the
   recommended rate, :func:`twipkit.identify.assess.default_controller`) keeps the robot up
   while a multisine is added to its wheel commands: a common-mode part (both wheels: pitch
   and forward motion) and a differential part (yaw), each a sum of sines at log-spaced
   frequencies from 0.2 Hz to a fifth of the loop rate with Schroeder phases (Schroeder
   1970, IEEE Trans. Information Theory 16: a low crest factor, so the most excitation for
   a given peak command). The amplitude is scaled so that the simulated tilt stays within
   :data:`TILT_BUDGET` of upright: rich excitation, no fall;
2. **free-wheel spin-down** (friction): robot held with its wheels off the ground, both
   wheels driven at half the voltage limit for 2 s, then the motor terminals opened and
   the encoders logged for 3 s. ``twip identify --spin-down`` fits it with its own model
   (the wheel alone, :mod:`twipkit.identify.spindown`): each wheel's inertia, viscous and
   Coulomb friction.

It is written as ``experiment.toml`` (the balancing scenario, runnable with ``twip
simulate``, plus the excitation table), ``firmware_excitation.h`` (the same as C constants
for the robot's firmware) and ``simulated.csv`` + ``.toml`` (the experiment run in the
engine, in the robot log format, with the sensor noise of the plan).

The **expected accuracy** is the Cramer-Rao bound of the fit on that simulated log: the
Fisher information ``J^T J / sigma^2`` from the fit's own sensitivities
(:mod:`twipkit.identify.fit`: the same segments, one batch run), inverted, with the
segments' initial states marginalised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import N_INPUTS, N_STATES
from twipkit.params import RobotParams

__all__ = ["TILT_BUDGET", "Experiment", "multisine", "plan_experiment", "simulate_experiment",
           "write_plan"]

TILT_BUDGET = math.radians(4.0)
"""Largest tilt the excitation may cause in the simulated experiment, rad."""
F_LOW = 0.2          # Hz, lowest excitation frequency
N_LINES = 12         # sines per channel


def multisine(t: np.ndarray, freqs: np.ndarray, phases: np.ndarray, amplitude: float
              ) -> np.ndarray:
    """``amplitude / sqrt(n) * sum_k sin(2 pi f_k t + phase_k)``: unit rms per sine
    count (rms ``amplitude / sqrt(2)``)."""
    t = np.asarray(t, dtype=float)[..., None]
    return amplitude / math.sqrt(len(freqs)) * np.sum(np.sin(2 * np.pi * freqs * t + phases),
                                                      axis=-1)


def _schroeder(n: int) -> np.ndarray:
    k = np.arange(1, n + 1)
    return -np.pi * k * (k - 1) / n


@dataclass(frozen=True)
class Experiment:
    """A planned experiment and its predicted accuracy (module docstring).

    Attributes
    ----------
    robot : RobotParams
    spin_down : dict
        The spin-down's settings (``command``, ``drive_s``, ``coast_s``) and its expected
        accuracy (``predicted``: the spin-down fit's standard errors on the simulated
        spin-down, by parameter); empty for a torque-input robot.
    spin_log : RobotLog or None
        The spin-down simulated.
    rate_hz : float
        Control and logging rate, Hz.
    duration : float
        Balancing-with-excitation part, s.
    freqs : dict of str to numpy.ndarray
        ``common`` and ``differential`` frequencies, Hz.
    phases : dict of str to numpy.ndarray
        rad.
    amplitude : dict of str to float
        Peak-ish amplitude per channel, robot input unit (V or N m).
    controller : dict
        The balancing controller (kind, rate_hz, options).
    sensors : dict
        Sensor settings of the simulated log (scenario ``[sensors]`` form).
    free : tuple of str
    predicted_std : dict of str to float
        Expected standard error per parameter, SI.
    poorly_determined : dict of str to str
        Parameters this experiment is not expected to determine, with why.
    max_tilt : float
        Largest tilt in the simulated experiment, rad.
    log : RobotLog
        The simulated experiment.
    """

    robot: RobotParams
    rate_hz: float
    duration: float
    freqs: dict[str, np.ndarray]
    phases: dict[str, np.ndarray]
    amplitude: dict[str, float]
    controller: dict[str, Any]
    sensors: dict[str, dict[str, Any]]
    free: tuple[str, ...]
    predicted_std: dict[str, float]
    poorly_determined: dict[str, str]
    max_tilt: float
    log: Any = field(repr=False)
    spin_down: dict[str, Any] = field(default_factory=dict)
    spin_log: Any = field(default=None, repr=False)

    def excitation(self, t: np.ndarray) -> np.ndarray:
        """The command added at times ``t`` (s): (..., 2) left, right."""
        c = multisine(t, self.freqs["common"], self.phases["common"], self.amplitude["common"])
        d = multisine(t, self.freqs["differential"], self.phases["differential"],
                      self.amplitude["differential"])
        return np.stack([c - d, c + d], axis=-1)

    def summary(self) -> str:
        """A few lines for the terminal."""
        unit = self.robot.input_unit
        lines = [f"excitation: multisine, {len(self.freqs['common'])} lines "
                 f"{self.freqs['common'][0]:.2g}-{self.freqs['common'][-1]:.3g} Hz, common "
                 f"{self.amplitude['common']:.3g} {unit}, differential "
                 f"{self.amplitude['differential']:.3g} {unit}, on {self.controller['kind']} "
                 f"at {self.rate_hz:g} Hz for {self.duration:g} s (simulated tilt within "
                 f"{math.degrees(self.max_tilt):.2f} deg)",
                 "expected accuracy (Cramer-Rao bound of the fit on the simulated log):"]
        for name in self.free:
            from twipkit.identify.fit import _value

            v = _value(self.robot, name)
            rel = f" ({self.predicted_std[name] / abs(v):.2%})" if v else ""
            flag = "  POORLY DETERMINED" if name in self.poorly_determined else ""
            lines.append(f"  {name}: +/- {self.predicted_std[name]:.3g}{rel}{flag}")
        if self.spin_down:
            sd = self.spin_down
            p = sd["predicted"]
            lines.append(f"spin-down (wheels off the ground): {sd['command']:.3g} "
                         f"{unit} for {sd['drive_s']:g} s, then terminals open for "
                         f"{sd['coast_s']:g} s; expected accuracy per wheel: inertia +/- "
                         f"{p['inertia']:.2g} kg m^2, viscous friction +/- {p['viscous']:.2g} "
                         f"N m s/rad, Coulomb +/- {p['coulomb']:.2g} N m")
        return "\n".join(lines)


def default_free(robot: RobotParams) -> tuple[str, ...]:
    """The parameters planned for when none are named.

    Not the yaw inertia: with voltage inputs, freeing mass, both body inertias and the
    torque constant together leaves only the (fixed) wheel and rotor inertias to set the
    overall mass scale, and the experiment cannot separate them (the plan says so if you
    name them all).
    """
    names = ["mass", "com_height", "inertia_pitch"]
    if robot.motor is not None:
        names += ["torque_constant", "back_emf_constant"]
    return tuple([*names, "gyro_pitch_bias"])


def default_sensors(rate_hz: float, robot: RobotParams) -> dict[str, dict[str, Any]]:
    """An MPU-6050-class IMU and 1024-count encoders (their data-sheet noise levels)."""
    return {
        # MPU-6050: gyro 0.005 deg/s/sqrt(Hz), accelerometer 400 ug/sqrt(Hz)
        "gyro": {"rate_hz": rate_hz, "noise_density": math.radians(0.005), "seed": 11},
        "accelerometer": {"rate_hz": rate_hz, "mount_height": robot.com_height,
                          "noise_density": 400e-6 * 9.81, "seed": 12},
        "encoders": {"rate_hz": rate_hz, "counts_per_rev": 1024},
    }


def _sensor_objects(settings: dict[str, dict[str, Any]]) -> list[Any]:
    from twipkit.sim.sensors import Accelerometer, Gyro, WheelEncoders

    kinds = {"gyro": Gyro, "accelerometer": Accelerometer, "encoders": WheelEncoders}
    return [kinds[name](**opts) for name, opts in settings.items()]


def simulate_experiment(robot: RobotParams, *, controller: dict[str, Any],
                        excitation: Any, duration: float, sensors: dict[str, dict[str, Any]],
                        x0: Any = None) -> tuple[Any, np.ndarray]:
    """Run the balancing-with-excitation experiment in the engine (tick by tick through
    :class:`~twipkit.sim.engine.Stepper`: the controller's command plus the excitation).

    Returns
    -------
    (RobotLog, numpy.ndarray (T, 6))
        The log (readings, commands = what the firmware sends: controller + excitation,
        clipped to the limit) and the true states.
    """
    from twipkit.control.factory import build_controller
    from twipkit.identify.log import RobotLog
    from twipkit.model import load_model
    from twipkit.sim.engine import Stepper

    model = load_model(robot)
    dt = 1.0 / float(controller["rate_hz"])
    ctrl = build_controller(model, {"kind": controller["kind"], **controller["options"]}, dt)
    limit = robot.motor.voltage_limit if robot.motor is not None else math.inf
    stepper = Stepper(model, ctrl, x0=np.zeros(N_STATES) if x0 is None else x0,
                      sensors=_sensor_objects(sensors))
    n = round(duration / dt) + 1
    t = np.arange(n) * dt
    states = np.empty((n, N_STATES))
    commands = np.empty((n, N_INPUTS))
    keys = None
    readings: dict[str, np.ndarray] = {}
    exc = excitation(t)
    for k in range(n):
        x = stepper.state
        states[k] = x[0]
        r = stepper.readings
        if keys is None:
            keys = tuple(r)
            readings = {key: np.empty(n) for key in keys}
        for key in keys:
            readings[key][k] = r[key][0]
        # the controller's command at this tick (it sees the true state), plus the
        # excitation the firmware adds
        u = stepper.command() + exc[k]
        u = np.clip(u, -limit, limit)
        commands[k] = u[0]
        if k < n - 1:
            stepper.advance(u)
        if stepper.status[0] != "ok":
            raise ConfigError(f"the planned experiment makes robot {robot.name!r} fall at "
                              f"t = {t[k]:.2f} s; lower the excitation or give a safer "
                              "controller")
    enc = {}
    if "encoders" in sensors:
        enc = {"encoders": {"counts_per_rev": sensors["encoders"]["counts_per_rev"],
                            "rate_hz": sensors["encoders"].get("rate_hz")}}
    acc = {}
    if "accelerometer" in sensors:
        acc = {"accelerometer": {"mount_height": sensors["accelerometer"]["mount_height"],
                                 "rate_hz": sensors["accelerometer"].get("rate_hz")}}
    gyro = {"gyro": {"rate_hz": sensors["gyro"].get("rate_hz")}} if "gyro" in sensors else {}
    tables = {k: {kk: vv for kk, vv in v.items() if vv is not None}
              for k, v in {**enc, **acc, **gyro}.items()}
    log = RobotLog(path=Path("simulated.csv"), t=t, commands=commands,
                   command_unit="voltage" if robot.motor is not None else "torque",
                   battery_voltage=None, readings=readings, sensors=tables,
                   robot=robot.name, notes="simulated by twip identify --plan")
    return log, states


def plan_experiment(robot: RobotParams, *, duration: float = 30.0,
                    free: tuple[str, ...] | None = None, rate_hz: float | None = None,
                    sensors: dict[str, dict[str, Any]] | None = None) -> Experiment:
    """Design the excitation and predict the accuracy it gives (module docstring).

    Parameters
    ----------
    robot : RobotParams
        The robot as best known (its values are the prediction's truth).
    duration : float
        s of balancing with excitation (>= 5).
    free : tuple of str, optional
        Parameters to plan for; default :func:`default_free`.
    rate_hz : float, optional
        Control and logging rate; default the recommended loop rate rounded up to 50 Hz.
    sensors : dict, optional
        Sensor settings (scenario form); default :func:`default_sensors`.
    """
    from twipkit.identify.assess import default_controller
    from twipkit.identify.figures import loop_rate, unstable_pole
    from twipkit.identify.fit import fit_log, parse_free
    from twipkit.model import load_model

    if not (isinstance(duration, (int, float)) and duration >= 5.0):
        raise ConfigError(f"--duration must be at least 5 s; got {duration!r}")
    free = parse_free(free or default_free(robot), robot=robot)
    model = load_model(robot)
    p = unstable_pole(model)
    if rate_hz is None:
        rate_hz = 50.0 * math.ceil(float(loop_rate(p)["recommended_hz"]) / 50.0)
    controller = default_controller(model, rate_hz)
    sensors = sensors or default_sensors(rate_hz, robot)
    f_high = min(rate_hz / 5.0, 8.0)
    freqs = {"common": np.geomspace(F_LOW, f_high, N_LINES),
             "differential": np.geomspace(F_LOW, f_high / 2, N_LINES // 2)}
    phases = {"common": _schroeder(N_LINES), "differential": _schroeder(N_LINES // 2)}
    limit = robot.motor.voltage_limit if robot.motor is not None else \
        robot.body_mass * robot.gravity * robot.com_height   # N m: gravity torque at 90 deg
    amp = {"common": 0.1 * limit, "differential": 0.05 * limit}

    def run(a: dict[str, float]) -> tuple[Any, np.ndarray]:
        def exc(t: np.ndarray) -> np.ndarray:
            c = multisine(t, freqs["common"], phases["common"], a["common"])
            d = multisine(t, freqs["differential"], phases["differential"], a["differential"])
            return np.stack([c - d, c + d], axis=-1)

        return simulate_experiment(robot, controller=controller, excitation=exc,
                                   duration=duration, sensors=sensors)

    # a short trial run sets the amplitude for the tilt budget (linear in the amplitude)
    trial_log, trial_states = simulate_experiment(
        robot, controller=controller, duration=min(duration, 10.0), sensors=sensors,
        excitation=lambda t: np.stack([multisine(t, freqs["common"], phases["common"],
                                                 amp["common"])] * 2, axis=-1))
    del trial_log
    peak = float(np.max(np.abs(trial_states[:, 4])))
    scale = min(1.0, 0.8 * TILT_BUDGET / max(peak, 1e-9)) if peak > 0 else 1.0
    amp = {k: v * scale for k, v in amp.items()}
    log, states = run(amp)
    max_tilt = float(np.max(np.abs(states[:, 4])))
    fit = fit_log(log, robot, free, holdout=0.0, max_nfev=1,
                  truth_states=states)
    spin: dict[str, Any] = {}
    spin_log = None
    if robot.motor is not None:
        from twipkit.identify.spindown import fit_spin_down, simulate_spin_down

        spin = {"command": 0.5 * robot.motor.voltage_limit, "drive_s": 2.0, "coast_s": 3.0}
        counts = int(sensors.get("encoders", {}).get("counts_per_rev", 1024))
        spin_log = simulate_spin_down(robot, command=spin["command"], drive_s=2.0,
                                      coast_s=3.0, rate_hz=rate_hz, counts_per_rev=counts)
        spin["predicted"] = fit_spin_down(spin_log, robot).wheels["wheel_left"]["std"]
    return Experiment(robot=robot, rate_hz=rate_hz, duration=duration, freqs=freqs,
                      phases=phases, amplitude=amp, controller=controller, sensors=sensors,
                      free=free, predicted_std=fit.std, poorly_determined=fit.poorly_determined,
                      max_tilt=max_tilt, log=log, spin_down=spin, spin_log=spin_log)


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value))


def _c_float(value: float) -> str:
    """A C float literal (always with a decimal point or exponent)."""
    text = f"{value:.7g}"
    if not any(ch in text for ch in ".e"):
        text += ".0"
    return text + "f"


def write_plan(exp: Experiment, folder: Path) -> list[Path]:
    """Write ``experiment.toml``, ``firmware_excitation.h``, ``simulated.csv``/``.toml``,
    ``robot.toml`` and ``plan.md`` into ``folder``."""
    from twipkit.identify.log import write_log_arrays
    from twipkit.identify.report import robot_toml

    folder = Path(folder)
    unit = exp.robot.input_unit
    lines = ["# twip identify --plan: balance with the controller below while the",
             "# [excitation] multisine is ADDED to the wheel commands; log at the control",
             "# rate in the robot log format (docs/robot-log.md), then run",
             "#   twip identify run.csv --robot robot.toml --free "
             + ",".join(exp.free) + " --out fit/",
             "[scenario]", f'name = "{exp.robot.name}-identification"',
             f"duration = {exp.duration!r}", "seed = 1", "", "[robot]",
             'file = "robot.toml"', "", "[controller]", f'kind = "{exp.controller["kind"]}"',
             f"rate_hz = {exp.rate_hz!r}", "[controller.options]"]
    lines += [f"{k} = {_toml(v)}" for k, v in exp.controller["options"].items()]
    for name, opts in exp.sensors.items():
        lines += ["", f"[sensors.{name}]"] + [f"{k} = {_toml(v)}" for k, v in opts.items()]
    lines += ["", "[initial]", "phi = 0.0", "",
              f"# the excitation (not read by twip simulate): command += "
              f"a / sqrt(n) * sum sin(2 pi f t + phase), {unit}; left = common - "
              "differential, right = common + differential",
              "# [excitation]"]
    for ch in ("common", "differential"):
        lines += [f"# {ch}_amplitude = {exp.amplitude[ch]!r}",
                  f"# {ch}_freqs_hz = {_toml(np.round(exp.freqs[ch], 6))}",
                  f"# {ch}_phases_rad = {_toml(np.round(exp.phases[ch], 6))}"]
    if exp.spin_down:
        lines += ["# spin_down = { volts = "
                  f"{exp.spin_down['command']!r}, drive_s = 2.0, coast_s = 3.0 }}   # wheels "
                  "off the ground, then terminals open (log 0 as the command while open)"]
    paths = [folder / "experiment.toml", folder / "firmware_excitation.h",
             folder / "robot.toml", folder / "plan.md"]
    paths[0].write_text("\n".join(lines) + "\n", encoding="utf-8")
    h = ["/* Excitation for twip identify (generated by twip identify --plan). Add",
         "   excitation(t) to the balancing controller's wheel commands, in the robot's",
         f"   input unit ({unit}); log every loop at TWIP_EXC_RATE_HZ. */",
         "#ifndef TWIP_EXCITATION_H", "#define TWIP_EXCITATION_H",
         f"#define TWIP_EXC_RATE_HZ {_c_float(exp.rate_hz)}",
         f"#define TWIP_EXC_DURATION_S {_c_float(exp.duration)}"]
    for ch in ("common", "differential"):
        n = len(exp.freqs[ch])
        up = ch.upper()
        h += [f"#define TWIP_EXC_{up}_N {n}",
              f"#define TWIP_EXC_{up}_AMPLITUDE {_c_float(exp.amplitude[ch] / math.sqrt(n))}"
              "  /* per sine */",
              f"static const float twip_exc_{ch}_freq_hz[{n}] = {{"
              + ", ".join(_c_float(f) for f in exp.freqs[ch]) + "};",
              f"static const float twip_exc_{ch}_phase_rad[{n}] = {{"
              + ", ".join(_c_float(p) for p in exp.phases[ch]) + "};"]
    if exp.robot.motor is not None:
        h += [f"#define TWIP_SPINDOWN_VOLTS {_c_float(0.5 * exp.robot.motor.voltage_limit)}",
              "#define TWIP_SPINDOWN_DRIVE_S 2.0f", "#define TWIP_SPINDOWN_COAST_S 3.0f"]
    h += ["#endif", ""]
    paths[1].write_text("\n".join(h), encoding="utf-8")
    paths[2].write_text(robot_toml(exp.robot, header="the robot the plan was made for"),
                        encoding="utf-8")
    md = ["# Identification experiment", "", "```", exp.summary(), "```", "",
          "Files: `experiment.toml` (balancing scenario; the excitation in its comments), "
          "`firmware_excitation.h` (the same for firmware), `simulated.csv` (the experiment "
          "simulated, robot log format).", "",
          "Spin-down for friction: hold the robot with its wheels off the ground, drive both "
          "wheels at half the voltage limit for 2 s, open the motor terminals (the driver's "
          "outputs off: no braking) and log the encoders for 3 s, writing 0 as the command "
          "while they are open. Fit it with `twip identify spin.csv --robot robot.toml "
          "--spin-down --out friction/`: each wheel's inertia J (wheel plus rotor through "
          "the gearbox), viscous friction b and Coulomb friction c in J w' = tau - b w - c "
          "sign(w). `spin_down_simulated.csv` is that experiment as the robot file predicts "
          "it." if exp.spin_down else "A torque-input robot has no motor model to plan a "
          "spin-down with.", ""]
    paths[3].write_text("\n".join(md), encoding="utf-8")
    paths += write_log_arrays(exp.log, folder / "simulated.csv")
    if exp.spin_log is not None:
        paths += write_log_arrays(exp.spin_log, folder / "spin_down_simulated.csv")
    return paths
