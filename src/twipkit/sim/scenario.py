"""Scenario files: one TOML file that says everything a simulation needs.

Schema (every table but [scenario], [robot] and [controller] optional; unknown keys, missing
required keys and wrong types are :class:`~twipkit.errors.ConfigError` naming the file and
the key). Angles and angular rates are numbers in rad (rad/s) or strings with a ``deg``
(``deg/s``) suffix: ``phi = "30deg"``. Documented with an example in examples/README.md::

    [scenario]   name (str), duration (s), seed (int >= 0); optional description (str),
                 substeps (int), delay_ticks (int), fall_limit (angle), record_every (int),
                 noise_seed (int, or a list of ints: one per robot; below)
    [robot]      preset (str) or file (path, relative to the scenario); optional
                 mass_scale, inertia_scale (factors), slope (angle): the robot itself, which
                 the controller is designed for
    [controller] kind (str), rate_hz (Hz); optional [controller.options] (table, passed to
                 twipkit.control.factory.build_controller)
    [estimator]  kind = "none" | "complementary" | "kalman" | "observer"; optional
                 [estimator.options]; runs at the controller's rate
    [sensors.accelerometer]  mount_height (m); rate_hz, noise_std | noise_density (m/s^2,
                 m/s^2/sqrt(Hz)), bias (m/s^2, one or [forward, up]), range (m/s^2), seed
                 (int, or a list: one per robot)
    [sensors.gyro]  rate_hz, noise_std | noise_density (rad/s, rad/s/sqrt(Hz)), bias (rate,
                 one or [pitch, yaw]), bias_random_walk (rad/s/sqrt(s)), range (rate),
                 bandwidth_hz (Hz, first order), resolution (rate, rms noise as the tilt
                 sensor's), seed (int or list)
    [sensors.tilt]  resolution (angle, rms); rate_hz, bandwidth_hz (Hz), range (angle), seed
                 (int or list)
    [sensors.encoders]  counts_per_rev (int); rate_hz; wheel_radius, half_track (m): both
                 required for a robot without physical parameters (a published linear
                 model), not allowed for a physical one (checked when the file is loaded)
    [actuator]   kind = "ideal" | "torque" | "pwm"; torque: torque_limit (N m),
                 time_constant (s); pwm: nominal_voltage (V); battery_voltage (V),
                 internal_resistance (ohm), pwm_bits (int), deadzone (V),
                 decay ("brake" | "coast": what the bridge does between PWM pulses)
    [initial]    state values by name (x, v, psi, psi_dot, phi, phi_dot); others 0
    [reference]  constant values by state name and/or ramps ``<state>_rate``:
                 ``x_rate = 5.0`` means x_ref(t) = x + 5 t (Muhammad et al. (2013)'s tracking)
    [[disturbance]]  kind = "step" | "pulse" | "impulse"; start (s); on = "body" | "left" |
                 "right" | "wheels" (default body); height (m above the axle, body only);
                 step/pulse: force (N, or one per robot); pulse/impulse: duration (s);
                 impulse: impulse (N s, or one per robot)
    [variation]  the plant differs from the design robot: mass_scale, inertia_scale, slope
                 (one value or one per robot), robots (int: batch size)
    [course]     a course to drive (twipkit.sim.course): waypoints ([[X, Y], ...], m, at
                 least two), speed (m/s, one or one per leg); optional loop (bool),
                 lookahead (m, pure pursuit's, default 0.5), reach_radius (m, default
                 0.25). Replaces [reference]: a path follower makes the v and psi references

Random streams (the sensors' contract: twipkit.sim.sensors, "Random streams"):

* **One robot** (no batch in [variation]): the scenario ``seed`` is expanded with
  :class:`numpy.random.SeedSequence` and spawned into one child per sensor in the fixed
  order accelerometer, gyro, tilt, encoders (:data:`SENSOR_NAMES`), so adding a sensor never
  changes another's noise: sensor k's stream is ``SeedSequence(seed).spawn(4)[k]``.
* **A batch** ([variation] with ``robots`` or any per-robot list, N robots): every robot has
  its own noise seed, an int: ``noise_seed[i]`` if [scenario] gives ``noise_seed`` (a list
  of N ints), else ``robot_noise_seeds(seed, N)[i]``, the first 63 bits of
  ``SeedSequence(seed).spawn(N)[i]``. Robot i's sensor k then draws from
  ``SeedSequence(noise_seed[i]).spawn(4)[k]`` -- the same per-sensor spawning, from the
  robot's seed -- and consumes it as a one-robot run does. So robot i of a batch equals, in
  its noise, the one-robot run of the same file with ``seed = noise_seed[i]`` (and no
  [variation] batch), whatever else is in the batch.
* ``noise_seed`` also applies to one robot (an int, or a list of one): its streams are then
  spawned from it instead of ``seed``.
* A sensor's own ``seed`` overrides its stream: an int is one stream for the whole batch
  (robots then share it, as :class:`~twipkit.sim.sensors.Sensor` documents); a list gives
  that sensor's stream of each robot directly (``default_rng(seed[i])``, not spawned).
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass

from twipkit.errors import ConfigError, DesignError, ParameterError
from twipkit.io import read_toml
from twipkit.model.plant import Plant
from twipkit.names import N_STATES, STATE_INDEX, STATE_NAMES
from twipkit.sim.actuators import Actuator, PWMMotorDriver, TorqueActuator
from twipkit.sim.disturbances import (
    ForceDisturbance,
    force_impulse,
    force_pulse,
    force_step,
    varied_params,
)
from twipkit.sim.result import SimResult
from twipkit.sim.sensors import Accelerometer, Gyro, Sensor, SensorSuite, TiltSensor, WheelEncoders

__all__ = ["CONTROLLER_KINDS", "ESTIMATOR_KINDS", "SENSOR_NAMES", "Scenario", "build_actuator",
           "build_disturbances", "build_model", "build_plant_params", "build_sensors",
           "load_scenario", "reference_function", "robot_noise_seeds", "run_scenario",
           "scenario_from_dict", "variation_robots"]

from twipkit.control.factory import CONTROLLER_KINDS, ESTIMATOR_KINDS

SENSOR_NAMES: tuple[str, ...] = ("accelerometer", "gyro", "tilt", "encoders")
"""Sensor tables, in the order their random streams are spawned from the scenario seed."""

_ANGULAR = {"psi", "psi_dot", "phi", "phi_dot"}

# key -> (type tag, required). Type tags: "str", "int", "number", "angle", "pair", "table",
# "number_or_list", "angle_or_list", "int_or_list"
_Schema = dict[str, tuple[str, bool]]
_SCENARIO: _Schema = {"name": ("str", True), "duration": ("number", True),
                      "seed": ("int", True), "description": ("str", False),
                      "substeps": ("int", False), "delay_ticks": ("int", False),
                      "fall_limit": ("angle", False), "record_every": ("int", False),
                      "noise_seed": ("int_or_list", False)}
_ROBOT: _Schema = {"preset": ("str", False), "file": ("str", False),
                   "mass_scale": ("number", False), "inertia_scale": ("number", False),
                   "slope": ("angle", False)}
_CONTROLLER: _Schema = {"kind": ("str", True), "rate_hz": ("number", True),
                        "options": ("table", False)}
_ESTIMATOR: _Schema = {"kind": ("str", True), "options": ("table", False)}
_SENSORS: dict[str, _Schema] = {
    "accelerometer": {"rate_hz": ("number", False), "mount_height": ("number", True),
                      "noise_std": ("number", False), "noise_density": ("number", False),
                      "bias": ("pair", False), "range": ("number", False),
                      "seed": ("int_or_list", False)},
    "gyro": {"rate_hz": ("number", False), "noise_std": ("angle", False),
             "noise_density": ("number", False), "bias": ("angle_pair", False),
             "bias_random_walk": ("number", False), "range": ("angle", False),
             "bandwidth_hz": ("number", False), "resolution": ("angle", False),
             "seed": ("int_or_list", False)},
    "tilt": {"rate_hz": ("number", False), "resolution": ("angle", True),
             "bandwidth_hz": ("number", False), "range": ("angle", False),
             "seed": ("int_or_list", False)},
    "encoders": {"rate_hz": ("number", False), "counts_per_rev": ("int", True),
                 "wheel_radius": ("number", False), "half_track": ("number", False)},
}
_ACTUATOR: dict[str, _Schema] = {
    "ideal": {"kind": ("str", True)},
    "torque": {"kind": ("str", True), "torque_limit": ("number", False),
               "time_constant": ("number", False)},
    "pwm": {"kind": ("str", True), "nominal_voltage": ("number", True),
            "battery_voltage": ("number", False), "internal_resistance": ("number", False),
            "pwm_bits": ("int", False), "deadzone": ("number", False),
            "decay": ("str", False)},
}
_DISTURBANCE: dict[str, _Schema] = {
    "step": {"kind": ("str", True), "start": ("number", True), "on": ("str", False),
             "height": ("number", False), "force": ("number_or_list", True)},
    "pulse": {"kind": ("str", True), "start": ("number", True), "on": ("str", False),
              "height": ("number", False), "force": ("number_or_list", True),
              "duration": ("number", True)},
    "impulse": {"kind": ("str", True), "start": ("number", True), "on": ("str", False),
                "height": ("number", False), "impulse": ("number_or_list", True),
                "duration": ("number", True)},
}
_VARIATION: _Schema = {"mass_scale": ("number_or_list", False),
                       "inertia_scale": ("number_or_list", False),
                       "slope": ("angle_or_list", False), "robots": ("int", False)}
_TOP = ("scenario", "robot", "controller", "estimator", "sensors", "actuator", "initial",
        "reference", "disturbance", "variation", "course")
_COURSE_KEYS = ("waypoints", "speed", "loop", "lookahead", "reach_radius")

_ANGLE_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"
                       r"(deg|deg/s|rad|rad/s)\s*$")


# --------------------------------------------------------------------------- value checks
def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _angle(value: Any, where: str) -> float:
    """A number (rad or rad/s) or a string with a deg, deg/s, rad or rad/s suffix."""
    if _is_number(value):
        number = float(value)
    elif isinstance(value, str) and (match := _ANGLE_RE.match(value)):
        number = float(match.group(1))
        if match.group(2).startswith("deg"):
            number = math.radians(number)
    else:
        raise ConfigError(f"{where} must be a number (rad) or a string like \"30deg\"; got "
                          f"{value!r}")
    if not math.isfinite(number):
        raise ConfigError(f"{where} must be finite; got {value!r}")
    return number


def _value(tag: str, value: Any, where: str) -> Any:
    if tag == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string; got {value!r}")
        return value
    if tag == "int":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ConfigError(f"{where} must be a non-negative integer; got {value!r}")
        return value
    if tag == "number":
        if not _is_number(value) or not math.isfinite(value):
            raise ConfigError(f"{where} must be a finite number; got {value!r}")
        return float(value)
    if tag == "angle":
        return _angle(value, where)
    if tag == "table":
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table; got {value!r}")
        return dict(value)
    if tag in ("pair", "angle_pair"):
        item = "angle" if tag == "angle_pair" else "number"
        if isinstance(value, list):
            if len(value) != 2:
                raise ConfigError(f"{where} must be one value or a list of two; got {value!r}")
            return [_value(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return _value(item, value, where)
    if tag == "int_or_list":
        if isinstance(value, list):
            if not value:
                raise ConfigError(f"{where} must be an integer or a non-empty list of "
                                  f"integers (one per robot); got []")
            return [_value("int", v, f"{where}[{i}]") for i, v in enumerate(value)]
        return _value("int", value, where)
    if tag in ("number_or_list", "angle_or_list"):
        item = "angle" if tag == "angle_or_list" else "number"
        if isinstance(value, list):
            if not value:
                raise ConfigError(f"{where} must be a value or a non-empty list; got []")
            return [_value(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return _value(item, value, where)
    raise AssertionError(tag)  # pragma: no cover - programming error


def _table(data: Any, schema: _Schema, where: str, name: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: [{name}] must be a table; got {data!r}")
    for key in data:
        if key not in schema:
            raise ConfigError(f"{where}: unknown key {name}.{key}; expected one of "
                              f"{', '.join(schema)}")
    out: dict[str, Any] = {}
    for key, (tag, required) in schema.items():
        if key in data:
            out[key] = _value(tag, data[key], f"{where}: {name}.{key}")
        elif required:
            raise ConfigError(f"{where}: missing key {name}.{key}")
    return out


# --------------------------------------------------------------------------- the scenario
@dataclass(frozen=True, eq=False)   # arrays inside: compare fields explicitly
class Scenario:
    """A validated scenario (see the module docstring for the schema).

    Attributes
    ----------
    name : str
    duration : float
        s.
    seed : int
        Root of every random stream.
    noise_seed : tuple of int or None
        Each robot's noise seed, if [scenario] names them (module docstring).
    robot : dict
        ``preset`` or ``file`` (resolved path), ``mass_scale``, ``inertia_scale``, ``slope``.
    controller : dict
        ``kind``, ``rate_hz`` (Hz), ``options`` (dict).
    estimator : dict
        ``kind``, ``options``.
    sensors : dict of str to dict
        Settings per fitted sensor (angles in rad).
    actuator : dict or None
        Settings (``kind`` first).
    initial : numpy.ndarray (6,)
        Initial state, SI units.
    reference : numpy.ndarray (6,)
        Constant part of the reference.
    reference_rate : numpy.ndarray (6,)
        Ramp rate of the reference, state unit per s.
    disturbances : tuple of dict
        Validated ``[[disturbance]]`` tables.
    variation : dict
        Validated ``[variation]`` table.
    substeps, delay_ticks, record_every : int or None
    fall_limit : float
        rad.
    description : str
    source : str
        File the scenario came from (``"<dict>"`` if built from a dict).
    """

    name: str
    duration: float
    seed: int
    robot: dict[str, Any]
    controller: dict[str, Any]
    estimator: dict[str, Any] = field(default_factory=lambda: {"kind": "none", "options": {}})
    sensors: dict[str, dict[str, Any]] = field(default_factory=dict)
    actuator: dict[str, Any] | None = None
    initial: np.ndarray = field(default_factory=lambda: np.zeros(N_STATES))
    reference: np.ndarray = field(default_factory=lambda: np.zeros(N_STATES))
    reference_rate: np.ndarray = field(default_factory=lambda: np.zeros(N_STATES))
    disturbances: tuple[dict[str, Any], ...] = ()
    variation: dict[str, Any] = field(default_factory=dict)
    substeps: int | None = None
    delay_ticks: int = 0
    record_every: int = 1
    fall_limit: float = math.radians(80.0)
    description: str = ""
    source: str = "<dict>"
    noise_seed: tuple[int, ...] | None = None
    course: Any = None

    @property
    def dt(self) -> float:
        """Controller period, s."""
        return 1.0 / self.controller["rate_hz"]

    def with_duration(self, duration: float) -> Scenario:
        """A copy with another duration (s), e.g. a shortened test run."""
        return replace(self, duration=float(duration))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "name": self.name, "source": self.source, "duration": self.duration,
            "seed": self.seed, "noise_seed": None if self.noise_seed is None else list(
                self.noise_seed), "description": self.description, "robot": self.robot,
            "controller": self.controller, "estimator": self.estimator,
            "sensors": self.sensors, "actuator": self.actuator,
            "initial": dict(zip(STATE_NAMES, self.initial.tolist())),
            "reference": dict(zip(STATE_NAMES, self.reference.tolist())),
            "reference_rate": dict(zip(STATE_NAMES, self.reference_rate.tolist())),
            "disturbances": list(self.disturbances), "variation": self.variation,
            "substeps": self.substeps, "delay_ticks": self.delay_ticks,
            "record_every": self.record_every, "fall_limit": self.fall_limit,
            **({"course": self.course.to_dict()} if self.course is not None else {}),
        }


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ConfigError
        Missing or unreadable file, invalid TOML, or a schema violation; the message names
        the file and the key.
    """
    path = Path(path)
    data = read_toml(path, what="scenario file")
    return scenario_from_dict(data, where=str(path), base_dir=path.parent)


def scenario_from_dict(data: Mapping[str, Any], *, where: str = "<dict>",
                       base_dir: str | Path | None = None) -> Scenario:
    """Validate a parsed scenario document (the TOML's dict); see :func:`load_scenario`.

    Parameters
    ----------
    data : mapping
        The document.
    where : str
        Name of its source, for error messages.
    base_dir : path, optional
        Directory a ``robot.file`` is relative to (the scenario's folder).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: a scenario is a table of sections; got {data!r}")
    for key in data:
        if key not in _TOP:
            raise ConfigError(f"{where}: unknown section [{key}]; expected "
                              f"{', '.join('[' + s + ']' for s in _TOP)}")
    for key in ("scenario", "robot", "controller"):
        if key not in data:
            raise ConfigError(f"{where}: missing section [{key}]")

    sc = _table(data["scenario"], _SCENARIO, where, "scenario")
    if sc["duration"] <= 0:
        raise ConfigError(f"{where}: scenario.duration must be positive seconds; got "
                          f"{sc['duration']}")
    for key in ("substeps", "record_every"):
        if key in sc and sc[key] < 1:
            raise ConfigError(f"{where}: scenario.{key} must be a positive integer; got "
                              f"{sc[key]}")
    if "fall_limit" in sc and not 0 < sc["fall_limit"] <= math.pi:
        raise ConfigError(f"{where}: scenario.fall_limit must be in (0, 180deg]; got "
                          f"{sc['fall_limit']} rad")

    robot = _table(data["robot"], _ROBOT, where, "robot")
    if ("preset" in robot) == ("file" in robot):
        raise ConfigError(f"{where}: [robot] needs exactly one of robot.preset or robot.file; "
                          f"got {sorted(k for k in ('preset', 'file') if k in robot) or 'none'}")
    if "file" in robot:
        file = Path(robot["file"])
        if not file.is_absolute() and base_dir is not None:
            file = Path(base_dir) / file
        robot["file"] = str(file)
    for key in ("mass_scale", "inertia_scale"):
        if key in robot and robot[key] <= 0:
            raise ConfigError(f"{where}: robot.{key} must be a positive factor; got "
                              f"{robot[key]}")

    controller = _table(data["controller"], _CONTROLLER, where, "controller")
    if controller["kind"] not in CONTROLLER_KINDS:
        raise ConfigError(f"{where}: controller.kind must be one of {list(CONTROLLER_KINDS)}; "
                          f"got {controller['kind']!r}")
    if controller["rate_hz"] <= 0:
        raise ConfigError(f"{where}: controller.rate_hz must be positive; got "
                          f"{controller['rate_hz']}")
    controller.setdefault("options", {})

    estimator = {"kind": "none", "options": {}}
    if "estimator" in data:
        estimator = _table(data["estimator"], _ESTIMATOR, where, "estimator")
        if estimator["kind"] not in ESTIMATOR_KINDS:
            raise ConfigError(f"{where}: estimator.kind must be one of "
                              f"{list(ESTIMATOR_KINDS)}; got {estimator['kind']!r}")
        estimator.setdefault("options", {})

    sensors: dict[str, dict[str, Any]] = {}
    if "sensors" in data:
        table = data["sensors"]
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [sensors] must hold tables like [sensors.gyro]")
        for name, settings in table.items():
            if name not in _SENSORS:
                raise ConfigError(f"{where}: unknown sensor [sensors.{name}]; expected one of "
                                  f"{', '.join(SENSOR_NAMES)}")
            sensors[name] = _table(settings, _SENSORS[name], where, f"sensors.{name}")
    if "encoders" in sensors:
        _check_encoder_geometry(sensors["encoders"], robot, where)
    if estimator["kind"] != "none" and not sensors:
        raise ConfigError(f"{where}: estimator.kind = {estimator['kind']!r} needs sensors; add "
                          f"[sensors.*] tables or set estimator.kind = \"none\"")

    actuator = None
    if "actuator" in data:
        raw = data["actuator"]
        kind = raw.get("kind") if isinstance(raw, dict) else None
        if kind not in _ACTUATOR:
            raise ConfigError(f"{where}: actuator.kind must be one of {list(_ACTUATOR)}; got "
                              f"{kind!r}")
        actuator = _table(raw, _ACTUATOR[kind], where, "actuator")

    initial = np.zeros(N_STATES)
    if "initial" in data:
        initial = _states(data["initial"], where, "initial", rates=False)[0]
    reference = np.zeros(N_STATES)
    reference_rate = np.zeros(N_STATES)
    if "reference" in data:
        reference, reference_rate = _states(data["reference"], where, "reference", rates=True)

    disturbances = []
    raw_list = data.get("disturbance", [])
    if not isinstance(raw_list, list):
        raise ConfigError(f"{where}: disturbances are an array of tables, [[disturbance]]")
    for i, raw in enumerate(raw_list):
        name = f"disturbance[{i}]"
        kind = raw.get("kind") if isinstance(raw, dict) else None
        if kind not in _DISTURBANCE:
            raise ConfigError(f"{where}: {name}.kind must be one of {list(_DISTURBANCE)}; got "
                              f"{kind!r}")
        dist = _table(raw, _DISTURBANCE[kind], where, name)
        on = dist.setdefault("on", "body")
        if on not in ("body", "left", "right", "wheels"):
            raise ConfigError(f"{where}: {name}.on must be body, left, right or wheels; got "
                              f"{on!r}")
        if "height" in dist and on != "body":
            raise ConfigError(f"{where}: {name}.height applies to on = \"body\" only; got on "
                              f"= {on!r}")
        disturbances.append(dist)

    variation = {}
    if "variation" in data:
        variation = _table(data["variation"], _VARIATION, where, "variation")
    robots = _batch(variation) or 1
    noise_seed = sc.get("noise_seed")
    if noise_seed is not None:
        noise_seed = tuple(noise_seed) if isinstance(noise_seed, list) else (noise_seed,)
        _check_robot_count(len(noise_seed), robots, where, "scenario.noise_seed")
    for name, settings in sensors.items():
        if isinstance(settings.get("seed"), list):
            _check_robot_count(len(settings["seed"]), robots, where, f"sensors.{name}.seed")

    course = _course(data["course"], where) if "course" in data else None
    if course is not None and "reference" in data:
        raise ConfigError(f"{where}: [course] makes the references (a path follower); remove "
                          f"[reference] or [course]")

    return Scenario(
        course=course,
        name=sc["name"], duration=sc["duration"], seed=sc["seed"], robot=robot,
        controller=controller, estimator=estimator, sensors=sensors, actuator=actuator,
        initial=initial, reference=reference, reference_rate=reference_rate,
        disturbances=tuple(disturbances), variation=variation,
        substeps=sc.get("substeps"), delay_ticks=sc.get("delay_ticks", 0),
        record_every=sc.get("record_every", 1),
        fall_limit=sc.get("fall_limit", math.radians(80.0)),
        description=sc.get("description", ""), source=where, noise_seed=noise_seed)


def _course(data: Any, where: str) -> Any:
    """The [course] table as a :class:`~twipkit.sim.course.Course` (validated there)."""
    from twipkit.sim.course import Course

    if not isinstance(data, dict):
        raise ConfigError(f"{where}: [course] must be a table; got {data!r}")
    for key in data:
        if key not in _COURSE_KEYS:
            raise ConfigError(f"{where}: unknown key course.{key}; expected one of "
                              f"{', '.join(_COURSE_KEYS)}")
    for key in ("waypoints", "speed"):
        if key not in data:
            raise ConfigError(f"{where}: missing key course.{key}")
    if "loop" in data and not isinstance(data["loop"], bool):
        raise ConfigError(f"{where}: course.loop must be true or false; got {data['loop']!r}")
    options = {k: data[k] for k in ("lookahead", "reach_radius") if k in data}
    return Course(data["waypoints"], data["speed"], loop=data.get("loop", False),
                  where=f"{where}: course", **options)


def _batch(variation: Mapping[str, Any]) -> int | None:
    """The number of robots a [variation] table makes, None if it makes no batch (no
    ``robots`` and no per-robot list)."""
    if "robots" in variation:
        return int(variation["robots"])
    lengths = [len(v) for v in variation.values() if isinstance(v, list)]
    return max(lengths) if lengths else None


def _check_robot_count(given: int, robots: int, where: str, key: str) -> None:
    if given != robots:
        raise ConfigError(f"{where}: {key} must give one seed per robot ({robots}); got "
                          f"{given}")


def variation_robots(scenario: Scenario) -> int | None:
    """The batch size of the scenario's [variation] (``robots`` or the per-robot lists'
    length), or None if it simulates one robot without a batch (module docstring)."""
    return _batch(scenario.variation)


def robot_noise_seeds(seed: int, robots: int) -> list[int]:
    """Each robot's noise seed in a [variation] batch without ``noise_seed``.

    Robot i's is the first 63 bits of ``SeedSequence(seed).spawn(robots)[i]`` (built
    directly as ``SeedSequence(seed, spawn_key=(i,))``), an int a scenario file can hold:
    the one-robot run with ``seed`` set to it has robot i's noise.

    Parameters
    ----------
    seed : int
        The scenario seed (>= 0).
    robots : int
        Batch size (>= 1).
    """
    return [int(np.random.SeedSequence(seed, spawn_key=(i,)).generate_state(1, np.uint64)[0]
                >> np.uint64(1)) for i in range(robots)]


def _check_encoder_geometry(encoders: dict[str, Any], robot: dict[str, Any], where: str
                            ) -> None:
    """[sensors.encoders] geometry against the robot, when the file is loaded.

    The encoders turn the plant's x and psi into wheel angles with its wheel radius and half
    track: a physical robot's own, or, for a published linear model (none), the table's
    ``wheel_radius`` and ``half_track``. Exactly one source must exist.
    """
    from twipkit.params import load_robot

    given = [k for k in ("wheel_radius", "half_track") if k in encoders]
    for key in given:
        if encoders[key] <= 0:
            raise ConfigError(f"{where}: sensors.encoders.{key} must be positive metres; got "
                              f"{encoders[key]}")
    source = robot.get("preset", robot.get("file"))
    try:
        loaded = load_robot(source)
    except ParameterError as exc:
        raise ConfigError(f"{where}: robot: {exc}") from None
    physical = getattr(loaded, "wheel_radius", None) is not None
    if physical and given:
        raise ConfigError(f"{where}: sensors.encoders.{given[0]}: robot {source!r} has its own "
                          f"wheel radius and half track; wheel_radius and half_track are only "
                          f"for a published linear model. Remove them")
    if not physical and len(given) < 2:
        missing = [k for k in ("wheel_radius", "half_track") if k not in encoders]
        raise ConfigError(f"{where}: [sensors.encoders] on robot {source!r}, a published "
                          f"linear model without physical parameters, needs wheel_radius and "
                          f"half_track (m); missing {', '.join(missing)}")


def _states(data: Any, where: str, name: str, *, rates: bool) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: [{name}] must be a table of state values")
    values = np.zeros(N_STATES)
    ramps = np.zeros(N_STATES)
    allowed = list(STATE_NAMES) + ([f"{s}_rate" for s in STATE_NAMES] if rates else [])
    for key, raw in data.items():
        if key not in allowed:
            raise ConfigError(f"{where}: unknown key {name}.{key}; expected one of "
                              f"{', '.join(allowed)}")
        state = key[:-5] if key.endswith("_rate") and key not in STATE_INDEX else key
        tag = "angle" if state in _ANGULAR else "number"
        value = _value(tag, raw, f"{where}: {name}.{key}")
        if key == state:
            values[STATE_INDEX[state]] = value
        else:
            ramps[STATE_INDEX[state]] = value
    return values, ramps


# --------------------------------------------------------------------------- building
def build_model(scenario: Scenario) -> Plant:
    """The design robot: the preset or file with [robot]'s mass/inertia scale and slope."""
    from twipkit.model import TwipModel, load_model
    from twipkit.params import load_robot

    source = scenario.robot.get("preset", scenario.robot.get("file"))
    where = f"{scenario.source}: robot"
    try:
        loaded = load_robot(source)
    except ParameterError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    tweaks = {k: scenario.robot[k] for k in ("mass_scale", "inertia_scale", "slope")
              if k in scenario.robot}
    if getattr(loaded, "body_mass", None) is None:
        if tweaks:
            raise ConfigError(f"{where}: {source!r} is a published linear model; "
                              f"{', '.join('robot.' + k for k in tweaks)} need a physical "
                              "robot")
        return load_model(loaded)
    params = loaded
    if "mass_scale" in tweaks or "inertia_scale" in tweaks:
        params = params.scaled(body_mass=tweaks.get("mass_scale", 1.0),
                               body_inertia=tweaks.get("inertia_scale", 1.0))
    if "slope" in tweaks:
        try:
            params = replace(params, slope=tweaks["slope"])
        except ParameterError as exc:
            raise ConfigError(f"{where}.slope: {exc}") from None
    return TwipModel(params)


def build_plant_params(scenario: Scenario, model: Plant) -> np.ndarray | None:
    """Per-robot plant parameter rows from [variation] (None: the design robot itself)."""
    var = scenario.variation
    if not var:
        return None
    where = f"{scenario.source}: variation"
    if getattr(model, "params", None) is None:
        raise ConfigError(f"{where}: robot {model.name!r} is a published linear model; "
                          "[variation] needs a physical robot")
    try:
        return varied_params(model.param_vector(), mass_scale=var.get("mass_scale", 1.0),
                             inertia_scale=var.get("inertia_scale", 1.0),
                             slope=var.get("slope"), batch=var.get("robots"))
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def build_sensors(scenario: Scenario) -> dict[str, Sensor]:
    """The fitted sensors, by name, each seeded from the scenario seed: one stream per
    sensor for one robot, one per sensor and robot for a [variation] batch or with
    [scenario] ``noise_seed`` (module docstring)."""
    robots = variation_robots(scenario)
    roots = scenario.noise_seed
    if roots is None and robots is not None:
        roots = tuple(robot_noise_seeds(scenario.seed, robots))
    classes: dict[str, Callable[..., Sensor]] = {
        "accelerometer": Accelerometer, "gyro": Gyro, "tilt": TiltSensor,
        "encoders": WheelEncoders}
    out: dict[str, Sensor] = {}
    for k, name in enumerate(SENSOR_NAMES):
        if name not in scenario.sensors:
            continue
        settings = dict(scenario.sensors[name])
        settings.setdefault("rate_hz", None)
        if name != "encoders" and "seed" not in settings:
            # child k of the scenario's seed, or of each robot's: SeedSequence(s).spawn(4)[k]
            if roots is None:
                settings["seed"] = np.random.SeedSequence(scenario.seed, spawn_key=(k,))
            else:
                settings["seed"] = [np.random.SeedSequence(r, spawn_key=(k,)) for r in roots]
        try:
            out[name] = classes[name](**settings)
        except ConfigError as exc:
            raise ConfigError(f"{scenario.source}: [sensors.{name}]: {exc}") from None
    return out


def build_actuator(scenario: Scenario, model: Plant) -> Actuator | None:
    """The actuator of [actuator] (None for none or ``kind = "ideal"``)."""
    settings = scenario.actuator
    if settings is None or settings["kind"] == "ideal":
        return None
    where = f"{scenario.source}: actuator.kind"
    options = {k: v for k, v in settings.items() if k != "kind"}
    need = {"torque": "N m", "pwm": "V"}[settings["kind"]]
    if model.input_unit != need:
        raise ConfigError(f"{where} = {settings['kind']!r} drives robots whose input is "
                          f"{need!r}; robot {model.name!r} takes {model.input_unit!r} (use "
                          f"{'pwm' if model.input_unit == 'V' else 'torque'})")
    try:
        if settings["kind"] == "torque":
            return TorqueActuator(torque_limit=options.get("torque_limit"),
                                  time_constant=options.get("time_constant", 0.0))
        return PWMMotorDriver(**options)
    except ConfigError as exc:
        raise ConfigError(f"{scenario.source}: [actuator]: {exc}") from None


def build_disturbances(scenario: Scenario, model: Plant) -> list[ForceDisturbance]:
    """The [[disturbance]] list as :class:`ForceDisturbance` objects."""
    com = getattr(getattr(model, "params", None), "com_height", None)
    out = []
    for i, dist in enumerate(scenario.disturbances):
        common = {"start": dist["start"], "on": dist["on"], "height": dist.get("height"),
                  "com_height": com}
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
            raise ConfigError(f"{scenario.source}: disturbance[{i}]: {exc}") from None
    return out


def reference_function(scenario: Scenario) -> Callable[[float], np.ndarray]:
    """``t -> (6,)``: the constant reference plus its ramps (a
    :class:`~twipkit.sim.compiled.RampReference`, which the compiled path evaluates itself)."""
    from twipkit.sim.compiled import RampReference

    return RampReference(scenario.reference.copy(), scenario.reference_rate.copy())


def _factory() -> Any:
    try:
        from twipkit.control import factory
    except ImportError as exc:
        raise ConfigError(f"controllers cannot be built from a scenario yet: "
                          f"twipkit.control.factory is missing ({exc})") from None
    return factory


def run_scenario(scenario: Scenario, progress: Callable[[int, int], None] | None = None, *,
                 laws: Callable[[Any, Any, Any], tuple[Any, Any]] | None = None) -> SimResult:
    """Build everything a scenario names and simulate it.

    The controller comes from ``twipkit.control.factory.build_controller(model,
    {"kind": ..., **options}, dt)`` and the estimator from
    ``build_estimator(model, {"kind": ..., **options}, dt, sensors)`` with ``sensors`` the
    measurement keys the fitted sensors provide; ``options`` are the scenario's
    ``[controller.options]`` / ``[estimator.options]`` tables.

    Parameters
    ----------
    scenario : Scenario
        From :func:`load_scenario`.
    progress : callable ``(ticks_done, ticks_total) -> None``, optional
        Progress callback (see :func:`twipkit.sim.engine.simulate`).
    laws : callable ``(model, controller, estimator) -> (controller, estimator)``, optional
        Replaces the built controller and estimator (an exported firmware library in the
        loop: :func:`twipkit.export.sil.run_with_firmware`).
    """
    from twipkit.sim.engine import simulate

    if not isinstance(scenario, Scenario):
        raise ConfigError(f"run_scenario needs a Scenario (load_scenario(path)); got "
                          f"{type(scenario).__name__}")
    model = build_model(scenario)
    dt = scenario.dt
    sensors = build_sensors(scenario)
    factory = _factory()
    config = {**scenario.controller["options"], "kind": scenario.controller["kind"]}
    try:
        controller = factory.build_controller(model, config, dt)
    except (ConfigError, DesignError, ParameterError) as exc:
        raise type(exc)(f"{scenario.source}: [controller] kind = {config['kind']!r}: {exc}"
                        ) from None
    estimator = None
    if scenario.estimator["kind"] != "none":
        est_config = {**scenario.estimator["options"], "kind": scenario.estimator["kind"]}
        keys = tuple(k for sensor in sensors.values() for k in sensor.keys)
        try:
            estimator = factory.build_estimator(model, est_config, dt, keys)
        except (ConfigError, DesignError, ParameterError) as exc:
            raise type(exc)(f"{scenario.source}: [estimator] kind = {est_config['kind']!r}: "
                            f"{exc}") from None
    if laws is not None:
        controller, estimator = laws(model, controller, estimator)
    params = build_plant_params(scenario, model)
    if scenario.course is not None:
        from twipkit.sim.course import CourseFollower

        reference: Any = CourseFollower(scenario.course)
    else:
        reference = reference_function(scenario)
    return simulate(
        model, controller, duration=scenario.duration, x0=scenario.initial,
        reference=reference, substeps=scenario.substeps,
        delay_ticks=scenario.delay_ticks, actuator=build_actuator(scenario, model),
        sensors=SensorSuite(list(sensors.values())) if sensors else None,
        estimator=estimator, disturbances=build_disturbances(scenario, model),
        params=params, fall_limit=scenario.fall_limit, record_every=scenario.record_every,
        progress=progress, description={"scenario": scenario.to_dict()})
