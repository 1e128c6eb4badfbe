"""The one assembly: a validated scenario to the engine's inputs.

:func:`assemble` turns a :class:`~twipkit.sim.scenario.Scenario` into
:class:`EngineInputs` -- the design model, the plant's parameter rows, the controller, the
sensors with their noise streams, the estimator, the actuator, the disturbances, the
reference and the initial state -- that :func:`twipkit.sim.engine.simulate` runs. ``twip
simulate`` (:func:`run_scenario`), sweeps (each batch of runs is a
scenario whose [variation] gives one value per run) and studies use it, so a worst case
written as a scenario file re-runs exactly.

The cheap, file-checking parts are built first, the controller design last: a bad sensor or
disturbance is reported before any design work. Resources are estimated before the run
(:func:`check_resources`): a run whose recording would not fit in memory, or whose tick
count is absurd, is refused with the estimate and the key to change.

Random streams (the noise-seeding contract, here once; twipkit.sim.sensors, "Random
streams"; the generator: twipkit.sim.engine.rng, Philox4x32-10):

* **One robot** (no batch in [variation]): every noisy sensor is keyed by the scenario
  ``seed``; the sensors' streams differ by the counter's stream word (accelerometer 0,
  gyro 1, tilt 2), so adding a sensor never changes another's noise.
* **A batch** (N robots): every robot has its own noise seed, an int: ``noise_seed[i]`` if
  [scenario] gives it (a list of N ints), else ``robot_noise_seeds(seed, N)[i]``, the first
  63 bits of ``SeedSequence(seed).spawn(N)[i]``. Robot i's sensors are keyed by
  ``noise_seed[i]``, exactly as a one-robot run with ``seed = noise_seed[i]``: robot i of a
  batch equals that run in its noise, whatever the batch.
* ``noise_seed`` also applies to one robot (an int, or a list of one).
* A sensor's own ``seed`` overrides its stream: an int is one key for the whole batch (robot
  i's counter then carries its index i in the batch); a list gives each robot's key.
"""

from __future__ import annotations

import json
import math
import os
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from twipkit.config.scenario import FOLLOW_RULES, VARIABLE_KEYS
from twipkit.errors import ConfigError, DesignError, ParameterError
from twipkit.model.plant import Plant
from twipkit.names import N_STATES
from twipkit.params import PARAM_NAMES
from twipkit.sim.result import SimResult
from twipkit.sim.scenario import (
    SENSOR_NAMES,
    Scenario,
    _load_design_robot,
    robot_noise_seeds,
    variation_robots,
)

__all__ = [
    "MAX_SUBSTEPS_PER_ROBOT",
    "MAX_SUBSTEPS_TOTAL",
    "MAX_TICKS",
    "EngineInputs",
    "assemble",
    "build_actuator",
    "build_controller",
    "build_disturbances",
    "build_estimator",
    "build_model",
    "build_plant_params",
    "build_sensors",
    "check_resources",
    "plant_rows",
    "reference_function",
    "run_scenario",
]

MAX_TICKS = 100_000_000
"""Most controller ticks one run may have (27 h of simulated time at 1 kHz): beyond, the run
would take days; refused up front."""
MAX_SUBSTEPS_TOTAL = 1_000_000_000_000
"""Most robot-substeps a run (or one batch) may integrate: about 9 hours at the compiled
engine's batched 3e7 robot-steps per second; refused up front."""
MAX_SUBSTEPS_PER_ROBOT = 10_000_000_000
"""Most integration substeps one robot may take (hours even alone on the engine)."""

_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}
_BODY_INERTIAS = ("inertia_pitch", "inertia_yaw", "inertia_roll")


# --------------------------------------------------------------------------- the model
def build_model(scenario: Scenario) -> Plant:
    """The design robot: the preset or file with [robot]'s mass/inertia scale and slope."""
    from twipkit.model import TwipModel, load_model

    loaded = _load_design_robot(scenario)
    tweaks = {k: scenario.robot[k] for k in ("mass_scale", "inertia_scale", "slope")
              if k in scenario.robot}
    if getattr(loaded, "body_mass", None) is None:
        return load_model(loaded)
    params = loaded
    if "mass_scale" in tweaks or "inertia_scale" in tweaks:
        params = params.scaled(body_mass=tweaks.get("mass_scale", 1.0),
                               body_inertia=tweaks.get("inertia_scale", 1.0))
    if "slope" in tweaks:
        params = replace(params, slope=tweaks["slope"])
    return TwipModel(params)


def plant_rows(base: np.ndarray, values: Mapping[str, Any], robots: int | None = None
               ) -> np.ndarray:
    """Per-robot plant parameter rows (``PARAM_NAMES`` order) from [variation] values.

    Parameters
    ----------
    base : numpy.ndarray (19,)
        The design robot's parameter vector.
    values : mapping
        [variation] keys (``mass_scale``, ``inertia_scale``, ``slope``, robot-file keys such
        as ``body.com_height``) to one value or one per robot (SI units).
    robots : int, optional
        Batch size (default: the longest per-robot list, or 1).

    Returns
    -------
    numpy.ndarray (robots, 19)

    Notes
    -----
    What follows a change (twipkit.config.scenario.FOLLOW_RULES): a robot-file
    ``body.mass`` carries the body inertias in proportion, ``wheel.mass`` the wheel
    inertias, ``wheel.radius`` the wheel inertias with its square, unless those are given
    too (or, for the body, ``inertia_scale``); ``mass_scale`` and ``inertia_scale`` are
    factors on the body mass alone and the three body inertias.
    """
    base = np.asarray(base, dtype=float)
    arrays = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in values.items()}
    lengths = {len(a) for a in arrays.values() if len(a) > 1}
    if len(lengths) > 1:
        raise ConfigError(f"[variation]: per-robot lists must all have the same length; got "
                          f"{sorted(lengths)}")
    n = robots if robots is not None else (lengths.pop() if lengths else 1)
    rows = np.tile(base, (n, 1))
    if "mass_scale" in arrays:
        rows[:, _INDEX["body_mass"]] *= arrays["mass_scale"]
    if "inertia_scale" in arrays:
        for name in _BODY_INERTIAS:
            rows[:, _INDEX[name]] *= arrays["inertia_scale"]
    if "slope" in arrays:
        rows[:, _INDEX["slope"]] = arrays["slope"]
    for key, name in VARIABLE_KEYS.items():
        if key in arrays:
            rows[:, _INDEX[name]] = arrays[key]
    for key, follows in FOLLOW_RULES.items():
        if key not in arrays:
            continue
        ratio = arrays[key] / base[_INDEX[VARIABLE_KEYS[key]]]
        for target, how in follows.items():
            if target in arrays or (target.startswith("body.inertia")
                                    and "inertia_scale" in arrays):
                continue
            j = _INDEX[VARIABLE_KEYS[target]]
            rows[:, j] = base[j] * (ratio if how == "mass" else ratio * ratio)
    return rows


def build_plant_params(scenario: Scenario, model: Plant) -> np.ndarray | None:
    """Per-robot plant parameter rows from [variation] (None: the design robot itself)."""
    var = {k: v for k, v in scenario.variation.items() if k != "robots"}
    if not var and "robots" not in scenario.variation:
        return None
    if getattr(model, "params", None) is None:
        raise ConfigError(f"{scenario.source}: [variation]: robot {model.name!r} is a "
                          "published linear model; [variation] needs a physical robot")
    return plant_rows(model.param_vector(), var, variation_robots(scenario))


# --------------------------------------------------------------------------- sensors ...
def build_sensors(scenario: Scenario) -> dict[str, Any]:
    """The fitted sensors, by name, with the streams of the module docstring."""
    from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor, WheelEncoders

    robots = variation_robots(scenario)
    roots = scenario.noise_seed
    if roots is None and robots is not None:
        roots = tuple(robot_noise_seeds(scenario.seed, robots))
    classes: dict[str, Callable[..., Any]] = {
        "accelerometer": Accelerometer, "gyro": Gyro, "tilt": TiltSensor,
        "encoders": WheelEncoders}
    out: dict[str, Any] = {}
    for name in SENSOR_NAMES:
        if name not in scenario.sensors:
            continue
        settings = dict(scenario.sensors[name])
        settings.setdefault("rate_hz", None)
        if name != "encoders" and "seed" not in settings:
            # keyed by the scenario's seed, or each robot's (the module docstring)
            settings["seed"] = scenario.seed if roots is None else [int(r) for r in roots]
        try:
            out[name] = classes[name](**settings)
        except ConfigError as exc:
            raise ConfigError(f"{scenario.source}: [sensors.{name}]: {exc}") from None
    return out


def build_actuator(scenario: Scenario, model: Plant) -> Any:
    """The actuator of [actuator] (None for none or ``kind = "ideal"``)."""
    from twipkit.sim.actuators import PWMMotorDriver, TorqueActuator

    settings = scenario.actuator
    if settings is None or settings["kind"] == "ideal":
        return None
    options = {k: v for k, v in settings.items() if k != "kind"}
    need = {"torque": "N m", "pwm": "V"}[settings["kind"]]
    if model.input_unit != need:
        raise ConfigError(f"{scenario.source}: [actuator] kind: {settings['kind']!r} drives "
                          f"robots whose input is {need!r}; robot {model.name!r} takes "
                          f"{model.input_unit!r} (use "
                          f"{'pwm' if model.input_unit == 'V' else 'torque'})")
    try:
        if settings["kind"] == "torque":
            return TorqueActuator(torque_limit=options.get("torque_limit"),
                                  time_constant=options.get("time_constant", 0.0))
        return PWMMotorDriver(**options)
    except ConfigError as exc:
        raise ConfigError(f"{scenario.source}: [actuator]: {exc}") from None


def build_disturbances(scenario: Scenario, model: Plant) -> list[Any]:
    """The [[disturbance]] list as :class:`~twipkit.sim.disturbances.ForceDisturbance`."""
    from twipkit.sim.disturbances import force_impulse, force_pulse, force_step

    com = getattr(getattr(model, "params", None), "com_height", None)
    out = []
    for i, dist in enumerate(scenario.disturbances):
        common = {"start": dist["start"], "on": dist.get("on", "body"),
                  "height": dist.get("height"), "com_height": com}
        try:
            if dist["kind"] == "step":
                out.append(force_step(force=dist["force"], **common))
            elif dist["kind"] == "pulse":
                out.append(force_pulse(force=dist["force"], duration=dist["duration"],
                                       **common))
            else:
                out.append(force_impulse(impulse=dist["impulse"], duration=dist["duration"],
                                         **common))
        except ConfigError as exc:
            raise ConfigError(f"{scenario.source}: [[disturbance]] {i + 1}: {exc}") from None
    return out


def reference_function(scenario: Scenario) -> Callable[[float], np.ndarray]:
    """``t -> (6,)``: the constant reference plus its ramps (a
    :class:`~twipkit.sim.compiled.RampReference`, which the compiled path evaluates itself),
    or, with a [course], the path follower that makes the references."""
    from twipkit.sim.compiled import RampReference

    if scenario.course is not None:
        from twipkit.sim.course import CourseFollower

        return CourseFollower(scenario.course)

    return RampReference(scenario.reference.copy(), scenario.reference_rate.copy())


# --------------------------------------------------------------------------- designs
def build_controller(scenario: Scenario, model: Plant, *, where: str | None = None) -> Any:
    """The [controller] designed on ``model`` (errors name ``where``'s [controller])."""
    from twipkit.control.factory import build_controller as factory_build

    config = {**scenario.controller["options"], "kind": scenario.controller["kind"]}
    label = where or f"{scenario.source}: [controller]"
    try:
        return factory_build(model, config, scenario.dt)
    except (ConfigError, DesignError, ParameterError) as exc:
        text = str(exc).removeprefix(f"controller {config['kind']}: ")   # said once
        raise type(exc)(f"{label} kind = {config['kind']!r}: {text}") from None


def build_estimator(scenario: Scenario, model: Plant, sensors: Mapping[str, Any]) -> Any:
    """The [estimator] (None for kind ``none``), reading the fitted sensors' keys."""
    from twipkit.control.factory import build_estimator as factory_build

    if scenario.estimator["kind"] == "none":
        return None
    config = {**scenario.estimator["options"], "kind": scenario.estimator["kind"]}
    keys = tuple(k for sensor in sensors.values() for k in sensor.keys)
    label = f"{scenario.source}: [estimator] kind = {config['kind']!r}"
    try:
        estimator = factory_build(model, config, scenario.dt, keys)
    except (ConfigError, DesignError, ParameterError) as exc:
        text = str(exc).removeprefix(f"estimator {config['kind']}: ")
        raise type(exc)(f"{label}: {text}") from None
    missing = [k for k in getattr(estimator, "required_measurements", ()) if k not in keys]
    if missing:
        tables = sorted({f"[sensors.{_SENSOR_OF.get(k.split('_')[0], k)}]" for k in missing})
        raise ConfigError(f"{label}: reads {', '.join(missing)}, which no fitted sensor gives "
                          f"(add {', '.join(tables)}, or choose options that read the "
                          f"sensors fitted: {', '.join(keys) or 'none'})")
    return estimator


_SENSOR_OF = {"accel": "accelerometer", "gyro": "gyro", "tilt": "tilt", "wheel": "encoders"}
"""The sensor table whose readings a measurement key is (``accel_forward`` ...)."""


_local = threading.local()      # per thread: design models and controllers (they hold state)
_CACHE_SIZE = 64
"""Design models (and controllers) kept per thread: the most recently used, so a notebook
looping over thousands of designs does not keep them all."""


def _cached(kind: str, key: Any, build: Callable[[], Any]) -> Any:
    cache = _local.__dict__.setdefault(kind, OrderedDict())
    text = json.dumps(key, sort_keys=True, default=str)
    if text in cache:
        cache.move_to_end(text)
    else:
        cache[text] = build()
        if len(cache) > _CACHE_SIZE:
            cache.popitem(last=False)
    return cache[text]


# --------------------------------------------------------------------------- resources
def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8 * 2**30


def check_resources(scenario: Scenario, *, robots: int = 1, channels: int = 16,
                    where: str | None = None) -> dict[str, float]:
    """Refuse a run that would take absurdly long or not fit in memory, before any work.

    Parameters
    ----------
    robots : int
        Robots simulated together (a batch).
    channels : int
        Values recorded per robot and sample (states, commands, readings, estimate).
    where : str, optional
        The file to blame (default the scenario's).

    Returns
    -------
    dict
        ``ticks``, ``substeps``, ``robot_substeps``, ``recording_bytes``.
    """
    where = where or scenario.source
    rate = scenario.controller["rate_hz"]
    ticks = math.ceil(scenario.duration * rate - 1e-9)
    if ticks > MAX_TICKS:
        raise ConfigError(f"{where}: [scenario] duration: {scenario.duration:.6g} s at "
                          f"{rate:g} Hz is {ticks:.3g} controller ticks; the most a run may "
                          f"have is {MAX_TICKS:.0e} (shorten duration or lower "
                          "[controller] rate_hz)")
    dt = 1.0 / rate
    substeps = scenario.substeps or max(1, math.ceil(dt / 1e-3 - 1e-9))
    per_robot = float(ticks) * substeps
    if per_robot > MAX_SUBSTEPS_PER_ROBOT:
        key = "substeps" if scenario.substeps else "duration"
        raise ConfigError(f"{where}: [scenario] {key}: {ticks:.3g} ticks x {substeps:.3g} "
                          f"substeps = {per_robot:.3g} integration steps per robot; the most "
                          f"a run may take is {MAX_SUBSTEPS_PER_ROBOT:.0e} (lower [scenario] "
                          f"{key})")
    total = per_robot * robots
    if total > MAX_SUBSTEPS_TOTAL:
        key = "substeps" if scenario.substeps else "duration"
        raise ConfigError(f"{where}: [scenario] {key}: {ticks:.3g} ticks x {substeps:.3g} "
                          f"substeps x {robots} robots = {total:.3g} integration steps, about "
                          f"{total / 3e7 / 3600:.3g} h at 3e7 steps/s; the most a run may take "
                          f"is {MAX_SUBSTEPS_TOTAL:.0e} steps (lower [scenario] substeps or "
                          "duration)")
    samples = ticks // scenario.record_every + 2
    nbytes = float(samples) * robots * channels * 8
    limit = _physical_memory() / 2
    if nbytes > limit:
        raise ConfigError(f"{where}: [scenario] record_every: recording {samples:.3g} samples "
                          f"x {robots} robots x {channels} channels needs "
                          f"{nbytes / 2**30:.3g} GiB; this machine has "
                          f"{2 * limit / 2**30:.3g} GiB (raise record_every to at least "
                          f"{math.ceil(scenario.record_every * nbytes / limit)}, or shorten "
                          "duration)")
    return {"ticks": ticks, "substeps": substeps, "robot_substeps": total,
            "recording_bytes": nbytes}


# --------------------------------------------------------------------------- assembly
@dataclass(frozen=True, eq=False)
class EngineInputs:
    """Everything :func:`twipkit.sim.engine.simulate` needs for one scenario.

    Attributes
    ----------
    model : TwipModel or LinearPlant
        The design robot (also the plant, with ``params`` rows if any).
    controller : Controller
    x0 : numpy.ndarray (6,) or (N, 6)
    params : numpy.ndarray (N, 19) or None
        Per-robot plant parameters ([variation]); None: the design robot.
    sensors : dict of str to Sensor
    estimator, actuator : object or None
    disturbances : list of ForceDisturbance
    reference : callable
    duration : float
        s.
    substeps, delay_ticks, record_every : int or None
    fall_limit : float
        rad.
    description : dict
        Recorded with the result.
    """

    model: Plant
    controller: Any
    x0: np.ndarray
    params: np.ndarray | None
    sensors: dict[str, Any]
    estimator: Any
    actuator: Any
    disturbances: list[Any]
    reference: Any
    duration: float
    substeps: int | None
    delay_ticks: int
    record_every: int
    fall_limit: float
    description: dict[str, Any] = field(default_factory=dict)

    def engine_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`twipkit.sim.engine.simulate` (besides model,
        controller)."""
        from twipkit.sim.sensors import SensorSuite

        return {"duration": self.duration, "x0": self.x0, "reference": self.reference,
                "substeps": self.substeps, "delay_ticks": self.delay_ticks,
                "actuator": self.actuator,
                "sensors": SensorSuite(list(self.sensors.values())) if self.sensors else None,
                "estimator": self.estimator, "disturbances": self.disturbances,
                "params": self.params, "fall_limit": self.fall_limit,
                "record_every": self.record_every, "description": self.description}

    def simulate(self, progress: Callable[[int, int], None] | None = None) -> Any:
        """Run it on the engine; returns a :class:`~twipkit.sim.result.SimResult`."""
        from twipkit.sim.engine import simulate

        return simulate(self.model, self.controller, progress=progress,
                        **self.engine_kwargs())


def assemble(scenario: Scenario, *, cache: bool = False, controller_where: str | None = None,
             describe: bool = True, laws: Callable[..., Any] | None = None) -> EngineInputs:
    """The engine's inputs for a validated scenario (module docstring).

    Parameters
    ----------
    scenario : Scenario
        From :func:`twipkit.sim.scenario.load_scenario` (or a sweep's batch of runs).
    cache : bool
        Reuse this thread's design model and controller for the same robot, controller
        (with its rate) and estimator (sweeps: every batch of a controller uses one design;
        :func:`run_scenario` of a preset robot). A robot file is read when first used: a
        cached design does not see the file change on disk.
    controller_where : str, optional
        What a design error blames (a sweep's ``[[controller]] 2``); default the scenario's
        [controller].
    describe : bool
        Record the scenario's description with the result.
    laws : callable ``(model, controller, estimator) -> (controller, estimator)``, optional
        Replaces the built controller and estimator (an exported firmware library in the
        loop: :func:`twipkit.export.sil.run_with_firmware`).
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"assemble needs a Scenario (load_scenario(path)); got "
                          f"{type(scenario).__name__}")
    robots = variation_robots(scenario)
    x0 = np.asarray(scenario.initial, dtype=float)
    if x0.ndim == 2 and robots is None:
        robots = x0.shape[0]
    # states, estimate, commands, XY, up to 3 readings per sensor: checked before anything
    # is built (a million robots' noise streams take time to make)
    channels = 2 * N_STATES + 8 + 3 * len(scenario.sensors)
    check_resources(scenario, robots=robots or 1, channels=channels)
    sensors = build_sensors(scenario)
    if cache:
        model = _cached("models", scenario.robot, lambda: build_model(scenario))
    else:
        model = build_model(scenario)
    params = build_plant_params(scenario, model)
    actuator = build_actuator(scenario, model)
    disturbances = build_disturbances(scenario, model)
    estimator = build_estimator(scenario, model, sensors)   # cheap: before the design
    if cache:
        # everything the design reads: the robot, [controller] (with its rate) and the
        # estimator (an observer design, what the controller is fed)
        controller = _cached("controllers", [scenario.robot, scenario.controller,
                                             scenario.estimator],
                             lambda: build_controller(scenario, model, where=controller_where))
    else:
        controller = build_controller(scenario, model, where=controller_where)
    if laws is not None:
        controller, estimator = laws(model, controller, estimator)
    return EngineInputs(
        model=model, controller=controller, x0=x0, params=params, sensors=sensors,
        estimator=estimator, actuator=actuator, disturbances=disturbances,
        reference=reference_function(scenario), duration=scenario.duration,
        substeps=scenario.substeps, delay_ticks=scenario.delay_ticks,
        record_every=scenario.record_every, fall_limit=scenario.fall_limit,
        description={"scenario": scenario.to_dict()} if describe else {})


def run_scenario(scenario: Scenario, progress: Callable[[int, int], None] | None = None,
                 laws: Callable[..., Any] | None = None) -> SimResult:
    """Build everything a scenario names and simulate it (``twipkit.run_scenario``).

    The engine's inputs come from :func:`assemble` (model, plant parameters, controller,
    sensors with their noise streams, estimator, actuator, disturbances, reference, initial
    state); the run is :func:`twipkit.sim.engine.simulate`. For a preset robot the design
    model and controller are kept per thread (the 64 most recently used) and reused by the
    next run of the same robot, controller and estimator, so a repeated run does not
    redesign; the result is the same, bit for bit.

    Parameters
    ----------
    scenario : Scenario
        From :func:`twipkit.sim.scenario.load_scenario`.
    progress : callable ``(ticks_done, ticks_total) -> None``, optional
        Progress callback (see :func:`twipkit.sim.engine.simulate`).
    laws : callable ``(model, controller, estimator) -> (controller, estimator)``, optional
        Replaces the built controller and estimator (:func:`assemble`).

    Returns
    -------
    SimResult
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"run_scenario needs a Scenario (load_scenario(path)); got "
                          f"{type(scenario).__name__}")
    # a preset's design model and controller are the same on every run of the same file:
    # designed once per thread (about a millisecond, a sixth of a 20 s run at 1 kHz); never
    # with ``laws``, which may take the controller apart
    cache = laws is None and "preset" in scenario.robot
    return assemble(scenario, laws=laws, cache=cache).simulate(progress=progress)
