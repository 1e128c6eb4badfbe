"""Scenario files: one TOML file that says everything a simulation needs.

The schema is declared once in :mod:`twipkit.config.scenario` (every key's unit, meaning,
default and bounds: docs/reference/scenario.md); :func:`load_scenario` validates a file with
it, checks what needs the robot (encoder geometry, the actuator against the robot's input,
[variation] keys against the robot), and returns a :class:`Scenario`. Errors are
:class:`~twipkit.errors.ConfigError` naming the file and the key as written
(``[sensors.gyro] noise_std``), before any work.
:func:`twipkit.config.assembly.run_scenario` (``twipkit.run_scenario``) builds the engine's
inputs with the one assembly and simulates: the simulator runs what it is given.

Random streams (the sensors' contract: twipkit.sim.sensors, "Random streams"):

* **One robot** (no batch in [variation]): every noisy sensor is keyed by the scenario
  ``seed`` (Philox4x32-10, :mod:`twipkit.sim.engine.rng`); the sensors' streams differ by
  the stream word of the generator's counter (accelerometer 0, gyro 1, tilt 2), so adding
  a sensor never changes another's noise.
* **A batch** ([variation] with ``robots`` or any per-robot list, N robots): every robot has
  its own noise seed, an int: ``noise_seed[i]`` if [scenario] gives ``noise_seed`` (a list
  of N ints), else ``robot_noise_seeds(seed, N)[i]``, the first 63 bits of
  ``SeedSequence(seed).spawn(N)[i]``. Robot i's sensors are then keyed by ``noise_seed[i]``
  exactly as a one-robot run's are by its seed. So robot i of a batch equals, in its noise,
  the one-robot run of the same file with ``seed = noise_seed[i]`` (and no [variation]
  batch), whatever else is in the batch.
* ``noise_seed`` also applies to one robot (an int, or a list of one): its sensors are then
  keyed by it instead of ``seed``.
* A sensor's own ``seed`` overrides its stream: an int is one key for the whole batch (robot
  i's counter then carries its index i, :class:`~twipkit.sim.sensors.Sensor`); a list gives
  each robot's key directly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.config.scenario import CONTROLLER_KINDS, ESTIMATOR_KINDS, ScenarioFile
from twipkit.errors import ConfigError, ParameterError
from twipkit.io import read_toml
from twipkit.names import N_STATES, STATE_NAMES

__all__ = ["CONTROLLER_KINDS", "ESTIMATOR_KINDS", "SENSOR_NAMES", "Scenario", "load_scenario",
           "robot_noise_seeds", "scenario_from_dict", "variation_robots"]

SENSOR_NAMES: tuple[str, ...] = ("accelerometer", "gyro", "tilt", "encoders")
"""Sensor tables, in the order their random streams are spawned from the scenario seed."""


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
    from twipkit.config.messages import validate

    doc = validate(ScenarioFile, data, where, ConfigError)
    sc = doc.scenario
    robot = doc.robot.model_dump(exclude_none=True)
    if "file" in robot:
        file = Path(robot["file"])
        if not file.is_absolute() and base_dir is not None:
            file = Path(base_dir) / file
        robot["file"] = str(file)
    controller = doc.controller.config()
    estimator = doc.estimator.config()
    sensors = {name: getattr(doc.sensors, name).model_dump(exclude_unset=True)
               for name in SENSOR_NAMES if getattr(doc.sensors, name) is not None}
    actuator = None if doc.actuator is None else doc.actuator.model_dump(exclude_unset=True)
    initial = np.array([getattr(doc.initial, k) for k in STATE_NAMES], dtype=float)
    reference = np.array([getattr(doc.reference, k) for k in STATE_NAMES], dtype=float)
    reference_rate = np.array([getattr(doc.reference, f"{k}_rate") for k in STATE_NAMES],
                              dtype=float)
    disturbances = []
    for dist in doc.disturbance:
        table = dist.model_dump(exclude_unset=True)
        table["on"] = dist.on
        disturbances.append(table)
    variation = doc.variation.flat()
    if doc.variation.robots is not None:
        variation["robots"] = doc.variation.robots
    robots = _batch(variation) or 1
    noise_seed = sc.noise_seed
    if noise_seed is not None:
        noise_seed = tuple(noise_seed) if isinstance(noise_seed, list) else (noise_seed,)
        _check_robot_count(len(noise_seed), robots, where, "[scenario] noise_seed")
    for name, settings in sensors.items():
        for key, value in settings.items():
            if isinstance(value, list) and key not in ("bias",):
                _check_robot_count(len(value), robots, where, f"[sensors.{name}] {key}")
    for i, dist in enumerate(disturbances):
        for key in ("force", "impulse"):
            if isinstance(dist.get(key), list):
                _check_robot_count(len(dist[key]), robots, where,
                                   f"[[disturbance]] {i + 1} {key}")

    course = None
    if doc.course is not None:
        from twipkit.sim.course import Course

        c = doc.course
        try:        # the cross-field checks (distinct points, one speed per leg) are its
            course = Course(c.waypoints, c.speed, loop=c.loop, lookahead=c.lookahead,
                            reach_radius=c.reach_radius, where="\0course")
        except ConfigError as exc:
            raise ConfigError(str(exc).replace("\0course.", f"{where}: [course] ")) from None
    scenario = Scenario(
        course=course, name=sc.name, duration=sc.duration, seed=sc.seed, robot=robot,
        controller=controller, estimator=estimator, sensors=sensors, actuator=actuator,
        initial=initial, reference=reference, reference_rate=reference_rate,
        disturbances=tuple(disturbances), variation=variation,
        substeps=sc.substeps, delay_ticks=sc.delay_ticks, record_every=sc.record_every,
        fall_limit=sc.fall_limit, description=sc.description, source=where,
        noise_seed=noise_seed)
    _check_against_robot(scenario)
    return scenario


def _batch(variation: Mapping[str, Any]) -> int | None:
    """The number of robots a [variation] table makes, None if it makes no batch (no
    ``robots`` and no per-robot list)."""
    if "robots" in variation:
        return int(variation["robots"])
    lengths = [len(v) for v in variation.values() if isinstance(v, list)]
    return max(lengths) if lengths else None


def _check_robot_count(given: int, robots: int, where: str, key: str) -> None:
    if given != robots:
        raise ConfigError(f"{where}: {key}: expected one value per robot ({robots}, the "
                          f"[variation] batch); got {given}")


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


def _load_design_robot(scenario: Scenario) -> Any:
    """The [robot] preset or file as loaded (RobotParams or a published LinearModel)."""
    from twipkit.model import load_robot

    source = scenario.robot.get("preset", scenario.robot.get("file"))
    key = "preset" if "preset" in scenario.robot else "file"
    try:
        return load_robot(source)
    except ParameterError as exc:
        text = str(exc)
        if key == "file" and not text.startswith(str(source)):
            text = f"[robot] file: {text}"
        raise ConfigError(f"{scenario.source}: {text}" if key == "preset" or
                          not text.startswith(str(source)) else text) from None


def _check_against_robot(scenario: Scenario) -> None:
    """What the file says against the robot it names, when it is loaded (before any work).

    * [sensors.encoders] geometry: the encoders turn the plant's x and psi into wheel angles
      with its wheel radius and half track: a physical robot's own, or, for a published
      linear model (none), the table's ``wheel_radius`` and ``half_track``. Exactly one
      source must exist.
    * [actuator]: ``torque`` drives robots whose inputs are torques, ``pwm`` motor robots.
    * [robot] scales and [variation] need a physical robot; motor keys a motor robot.
    """
    where = scenario.source
    loaded = _load_design_robot(scenario)
    source = scenario.robot.get("preset", scenario.robot.get("file"))
    physical = getattr(loaded, "wheel_radius", None) is not None
    encoders = scenario.sensors.get("encoders")
    if encoders is not None:
        given = [k for k in ("wheel_radius", "half_track") if k in encoders]
        if physical and given:
            raise ConfigError(f"{where}: [sensors.encoders] {given[0]}: robot {source!r} has "
                              f"its own wheel radius and half track; wheel_radius and "
                              f"half_track are only for a published linear model. Remove them")
        if not physical and len(given) < 2:
            missing = [k for k in ("wheel_radius", "half_track") if k not in encoders]
            raise ConfigError(f"{where}: [sensors.encoders] on robot {source!r}, a published "
                              f"linear model without physical parameters, needs wheel_radius "
                              f"and half_track (m); missing {', '.join(missing)}")
    actuator = scenario.actuator
    if actuator is not None and actuator["kind"] != "ideal":
        unit = "V" if getattr(loaded, "motor", None) is not None or getattr(
            loaded, "input_unit", "N m") == "V" else "N m"
        need = {"torque": "N m", "pwm": "V"}[actuator["kind"]]
        if unit != need:
            raise ConfigError(f"{where}: [actuator] kind: {actuator['kind']!r} drives robots "
                              f"whose input is {need!r}; robot {source!r} takes {unit!r} (use "
                              f"{'pwm' if unit == 'V' else 'torque'})")
    tweaks = [k for k in ("mass_scale", "inertia_scale", "slope") if k in scenario.robot]
    if not physical and tweaks:
        raise ConfigError(f"{where}: [robot] {tweaks[0]}: {source!r} is a published linear "
                          "model; scaling it needs a physical robot")
    varied = [k for k in scenario.variation if k != "robots"]
    if varied and not physical:
        raise ConfigError(f"{where}: [variation] {varied[0]}: robot {source!r} is a published "
                          "linear model; [variation] needs a physical robot")
    motor_keys = [k for k in varied if k.startswith("motor.")]
    if motor_keys and physical and loaded.motor is None:
        raise ConfigError(f"{where}: [variation.motor] {motor_keys[0].split('.')[1]}: robot "
                          f"{source!r} has no [motor]; its inputs are torques")
