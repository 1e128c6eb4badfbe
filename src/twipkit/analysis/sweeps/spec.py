"""A sweep resolved: the sweep file validated (:mod:`twipkit.config.sweep`) and every draw,
grid axis and override turned into SI values against the key it varies.

Draw keys (:attr:`SweepSpec.draws`), sorted: ``parameters.<robot-file key>`` (e.g.
``parameters.body.com_height``; the flat names of the first format map to them, and
``parameters.mass_scale`` / ``parameters.inertia_scale`` are the factors of the legacy
``body_mass``/``inertia``), ``sensors.<sensor>.<key>``, ``timing.delay_ticks``,
``initial.<state>``, ``disturbance.<i>.force|impulse``, ``actuator.<key>`` (the base
scenario's actuator settings; runs with different settings are simulated as separate
batches). Grid keys (:attr:`SweepSpec.grid`):
``parameters.<robot-file key>`` or ``initial.<state>``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.config.fields import given, parse_angle
from twipkit.config.messages import validate
from twipkit.config.scenario import VARIABLE_KEYS
from twipkit.config.sweep import _LEGACY, SweepFile
from twipkit.errors import ConfigError
from twipkit.io import read_toml
from twipkit.names import STATE_NAMES
from twipkit.sim.scenario import Scenario, scenario_from_dict

__all__ = ["FORMAT_VERSION", "Distribution", "GridSpec", "RoaSpec", "SweepSpec", "load_sweep",
           "sweep_from_dict"]

FORMAT_VERSION = 3
"""Bumped when the chunk layout or the meaning of a column changes (part of the hash).
2: each run's noise is its one-robot scenario's (the sensors' per-robot streams).
3: runs are assembled as scenarios (twipkit.config.assembly); plant.<param> columns hold
every parameter; robot-file keys and grids."""

_ACTUATOR_KEYS: dict[str, tuple[str, bool | None]] = {
    "torque_limit": ("torque", True), "time_constant": ("torque", False),
    "nominal_voltage": ("pwm", True), "battery_voltage": ("pwm", True),
    "internal_resistance": ("pwm", False), "deadzone": ("pwm", False),
    "pwm_bits": ("pwm", True)}
"""[actuator] keys a sweep can draw: the actuator kind each belongs to, and its support
(True: > 0, False: >= 0)."""

_ANGULAR = {"psi", "psi_dot", "phi", "phi_dot"}
_RATES = {"psi_dot", "phi_dot"}

# robot-file key -> (support: True > 0 / False >= 0 / None any, angle)
_SUPPORT: dict[str, tuple[bool | None, bool]] = {
    "robot.gravity": (True, False), "body.mass": (True, False),
    "body.com_height": (True, False), "body.inertia_pitch": (True, False),
    "body.inertia_yaw": (True, False), "body.inertia_roll": (True, False),
    "wheel.mass": (True, False), "wheel.radius": (True, False),
    "wheel.half_track": (True, False), "wheel.inertia_spin": (True, False),
    "wheel.inertia_diameter": (True, False), "motor.gear_ratio": (True, False),
    "motor.rotor_inertia": (False, False), "motor.torque_constant": (False, False),
    "motor.back_emf_constant": (False, False), "motor.resistance": (True, False),
    "friction.body_wheel": (False, False), "friction.wheel_ground": (False, False),
    "ground.slope": (None, True),
}


# =========================================================================== distributions
@dataclass(frozen=True)
class Distribution:
    """One scalar distribution, in its key's unit or as a factor.

    Attributes
    ----------
    kind : str
        ``"constant"``, ``"uniform"``, ``"normal"``, ``"lognormal"`` or ``"integers"``.
    a, b : float
        constant: value, -; uniform and integers: low, high; normal: mean, std;
        lognormal: median, sigma (of the logarithm).
    low, high : float
        Truncation of a normal (-inf, inf for none).
    scale : bool
        The values are factors on the base value.
    same_as : str or None
        Key of another scale draw whose factor this one reuses (no draw of its own).
    """

    kind: str
    a: float = 0.0
    b: float = 0.0
    low: float = -math.inf
    high: float = math.inf
    scale: bool = False
    same_as: str | None = None

    def support(self) -> tuple[float, float]:
        """Smallest and largest value the distribution can give."""
        if self.kind == "constant":
            return self.a, self.a
        if self.kind in ("uniform", "integers"):
            return self.a, self.b
        if self.kind == "normal":
            return self.low, self.high
        return 0.0, math.inf  # lognormal: (0, inf)

    def sample(self, rng: np.random.Generator) -> float:
        """One value (consumes the generator only for a random kind)."""
        if self.kind == "constant":
            return self.a
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "integers":
            return float(rng.integers(int(self.a), int(self.b) + 1))
        if self.kind == "lognormal":
            return float(self.a * math.exp(self.b * rng.standard_normal()))
        if math.isinf(self.low) and math.isinf(self.high):
            return float(rng.normal(self.a, self.b))
        from scipy.special import ndtr, ndtri

        lo = ndtr((self.low - self.a) / self.b)
        hi = ndtr((self.high - self.a) / self.b)
        value = self.a + self.b * float(ndtri(rng.uniform(lo, hi)))
        return min(max(value, self.low), self.high)   # rounding at the truncation points

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        if self.same_as is not None:
            return {"same_as": self.same_as}
        names = {"constant": ("value", None), "uniform": ("low", "high"),
                 "integers": ("low", "high"), "normal": ("mean", "std"),
                 "lognormal": ("median", "sigma")}[self.kind]
        out: dict[str, Any] = {"dist": self.kind, names[0]: self.a}
        if names[1] is not None:
            out[names[1]] = self.b
        if self.kind == "normal":
            if not math.isinf(self.low):
                out["low"] = self.low
            if not math.isinf(self.high):
                out["high"] = self.high
        out["scale"] = self.scale
        return out


_DIST_KEYS = {"constant": ("value",), "uniform": ("low", "high"), "integers": ("low", "high"),
              "normal": ("mean", "std"), "lognormal": ("median", "sigma")}


def _value(raw: Any, where: str, *, angle: bool = False, rate: bool = False) -> float:
    """A finite number, or, for an angle (rate), a ``"30deg"`` (``"5deg/s"``) string."""
    if isinstance(raw, str) and angle:
        number = parse_angle(raw, rate=rate)
        if number is not None:
            return number
    elif isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw):
        return float(raw)
    what = ('an angular rate (rad/s, or "5deg/s")' if rate else
            'an angle (rad, or "30deg")' if angle else "a finite number")
    raise ConfigError(f"{where}: expected {what}; got {given(raw)}")


def _int(raw: Any, where: str, minimum: int = 0) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < minimum:
        raise ConfigError(f"{where}: expected an integer >= {minimum}; got {given(raw)}")
    return raw


def _distribution(raw: Any, where: str, *, angle: bool = False, rate: bool = False,
                  integer: bool = False, scale_allowed: bool = True,
                  support: bool | None = None, limit: float | None = None) -> Distribution:
    """The values of one distribution (its form is the schema's) for a key."""
    if not isinstance(raw, dict):
        raw = {"dist": "constant", "value": raw}
    if "same_as" in raw:
        return Distribution("constant", 1.0, scale=True, same_as=raw["same_as"])
    kind = raw["dist"]
    scale = raw.get("scale", False)
    if scale and not scale_allowed:
        raise ConfigError(f"{where}: scale = true is not allowed here (give values in the "
                          "key's unit)")
    as_angle = angle and not scale
    if integer and kind not in ("integers", "constant"):
        raise ConfigError(f'{where}: an integer quantity needs dist = "integers" or a '
                          f"constant; got dist = {kind!r}")
    if kind == "integers" and not integer:
        raise ConfigError(f'{where}: dist = "integers" is for whole-tick quantities '
                          "(delay_ticks, pwm_bits)")
    names = _DIST_KEYS[kind]
    if integer:
        a = float(_int(raw[names[0]], f"{where} {names[0]}"))
        b = float(_int(raw[names[-1]], f"{where} {names[-1]}")) if len(names) > 1 else a
    else:
        # sigma of a lognormal is dimensionless; std of an angle is an angle
        a = _value(raw[names[0]], f"{where} {names[0]}", angle=as_angle, rate=rate)
        b = (_value(raw[names[1]], f"{where} {names[1]}",
                    angle=as_angle and kind != "lognormal", rate=rate)
             if len(names) > 1 else 0.0)
    low = (_value(raw["low"], f"{where} low", angle=as_angle, rate=rate)
           if "low" in raw and kind == "normal" else -math.inf)
    high = (_value(raw["high"], f"{where} high", angle=as_angle, rate=rate)
            if "high" in raw and kind == "normal" else math.inf)
    if kind in ("uniform", "integers") and not a <= b:
        raise ConfigError(f"{where}: needs low <= high; got low = {a:.6g}, high = {b:.6g}")
    if kind == "normal":
        if b <= 0:
            raise ConfigError(f"{where} std: expected a number > 0; got {b:.6g}")
        if not low < high:
            raise ConfigError(f"{where}: needs low < high; got low = {low}, high = {high}")
    if kind == "lognormal" and (a <= 0 or b < 0):
        raise ConfigError(f"{where}: a lognormal needs median > 0 and sigma >= 0; got "
                          f"median = {a:.6g}, sigma = {b:.6g}")
    dist = Distribution(kind, a, b, low, high, scale=scale)
    lo, hi = dist.support()
    if scale and lo <= 0:
        raise ConfigError(f"{where}: scale factors must be positive; the distribution "
                          f"reaches {lo:.6g} (give a positive low)")
    if not scale and support is True and lo <= 0:
        raise ConfigError(f"{where}: the value must be positive; the distribution reaches "
                          f"{lo:.6g} (give a positive low)")
    if not scale and support is False and lo < 0:
        raise ConfigError(f"{where}: the value must not be negative; the distribution "
                          f"reaches {lo:.6g} (give low >= 0)")
    if limit is not None and not scale and not (-limit < lo and hi < limit):
        raise ConfigError(f"{where}: values must lie in (-{limit:.6g}, {limit:.6g}); the "
                          f"distribution spans [{lo:.6g}, {hi:.6g}]")
    return dist


# =========================================================================== grid and roa
@dataclass(frozen=True)
class GridSpec:
    """Grid axes: one or two keys and their values (SI), the runs' cycle.

    Attributes
    ----------
    keys : tuple of str
        ``parameters.<robot-file key>`` or ``initial.<state>``.
    values : tuple of numpy.ndarray
        Each axis's values.
    """

    keys: tuple[str, ...]
    values: tuple[np.ndarray, ...]

    @property
    def points(self) -> int:
        """Grid points (the product of the axes' lengths)."""
        return int(np.prod([v.size for v in self.values]))

    def point(self, runs: np.ndarray) -> dict[str, np.ndarray]:
        """Each key's value for runs (run i takes point i mod :attr:`points`; the first key
        varies slowest)."""
        index = np.asarray(runs) % self.points
        shape = tuple(v.size for v in self.values)
        coords = np.unravel_index(index, shape)
        return {k: v[c] for k, v, c in zip(self.keys, self.values, coords)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {k: v.tolist() for k, v in zip(self.keys, self.values)}


@dataclass(frozen=True)
class RoaSpec:
    """A region-of-attraction grid over (phi_0, phi_dot_0).

    Attributes
    ----------
    phi, phi_dot : numpy.ndarray
        Grid values, rad and rad/s.
    plants : str
        ``"nominal"`` (the base scenario's plant) or ``"sampled"`` (sample j: run j's draws).
    samples : int
        Runs per grid point.
    duration : float
        s.
    """

    phi: np.ndarray
    phi_dot: np.ndarray
    plants: str
    samples: int
    duration: float

    @property
    def items(self) -> int:
        """Runs per controller."""
        return self.phi.size * self.phi_dot.size * self.samples

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"phi": self.phi.tolist(), "phi_dot": self.phi_dot.tolist(),
                "plants": self.plants, "samples": self.samples, "duration": self.duration}


# =========================================================================== the spec
@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep; build with :func:`load_sweep`.

    Attributes
    ----------
    name, description : str
    source : str
        The sweep file.
    base : Scenario
        The base scenario with the sweep's duration/record_every overrides.
    base_data : dict
        The base scenario's TOML document (for writing worst cases).
    base_dir : Path
        Folder of the base scenario (its robot file is relative to it).
    runs, seed, chunk_size, worst_cases : int
    worst_metric : str
    controllers : tuple of dict
        ``name``, ``table`` (the scenario [controller] table), ``scenario`` (the base
        scenario with that controller) and ``where`` (the sweep's ``[[controller]] i``).
    draws : dict of str to Distribution
        Draw key (module docstring) to its distribution, sorted by key.
    disturbances : tuple of dict
        The sweep's own [[disturbance]] tables (magnitude placeholders None where drawn).
    disturbance_mode : str
        ``"add"`` (to the base scenario's) or ``"replace"``.
    grid : GridSpec or None
    roa : RoaSpec or None
    overrides : dict
        [sweep] duration / record_every.
    """

    name: str
    description: str
    source: str
    base: Scenario
    base_data: dict[str, Any]
    base_dir: Path
    runs: int
    seed: int
    chunk_size: int
    worst_cases: int
    worst_metric: str
    controllers: tuple[dict[str, Any], ...]
    draws: dict[str, Distribution]
    disturbances: tuple[dict[str, Any], ...] = ()
    disturbance_mode: str = "add"
    grid: GridSpec | None = None
    roa: RoaSpec | None = None
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def controller_names(self) -> tuple[str, ...]:
        """Controller labels, in the file's order."""
        return tuple(c["name"] for c in self.controllers)

    def describe(self) -> dict[str, Any]:
        """What determines every run's result (what the hash covers), JSON-ready."""
        from twipkit.sim.output import _jsonable

        base = self.base.to_dict()
        for key in ("source", "name", "description"):
            base.pop(key, None)
        robot = dict(base["robot"])
        if "file" in robot:   # the file's content matters, not where it lies
            robot["file"] = hashlib.sha256(Path(robot["file"]).read_bytes()).hexdigest()
        base["robot"] = robot
        import twipkit

        return _jsonable({
            "format": FORMAT_VERSION, "twipkit": twipkit.__version__, "seed": self.seed,
            "base": base, "controllers": [{"name": c["name"], **c["table"]}
                                          for c in self.controllers],
            "draws": {k: d.to_dict() for k, d in self.draws.items()},
            "disturbances": list(self.disturbances), "disturbance_mode": self.disturbance_mode,
            "grid": None if self.grid is None else self.grid.to_dict()})

    @property
    def hash(self) -> str:
        """SHA-256 of :meth:`describe` (chunk size and reporting excluded)."""
        text = json.dumps(self.describe(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def roa_hash(self) -> str:
        """Hash of the region-of-attraction runs (the sweep's plus the grid)."""
        text = json.dumps({"sweep": self.hash, "roa": self.roa.to_dict()
                           if self.roa else None}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary of the whole spec."""
        return {"name": self.name, "description": self.description, "source": self.source,
                "scenario": str(self.base.source), "runs": self.runs, "seed": self.seed,
                "chunk_size": self.chunk_size, "worst_cases": self.worst_cases,
                "worst_metric": self.worst_metric, "overrides": self.overrides,
                "controllers": [{"name": c["name"], **c["table"]} for c in self.controllers],
                "draws": {k: d.to_dict() for k, d in self.draws.items()},
                "disturbances": list(self.disturbances),
                "disturbance_mode": self.disturbance_mode,
                "grid": None if self.grid is None else self.grid.to_dict(),
                "roa": None if self.roa is None else self.roa.to_dict(),
                "hash": self.hash}


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep TOML file (and its base scenario).

    Raises
    ------
    ConfigError
        Missing or unreadable file, invalid TOML, or a schema violation; the message names
        the file that holds the problem and the key.
    """
    path = Path(path)
    data = read_toml(path, what="sweep file")
    return sweep_from_dict(data, where=str(path), base_dir=path.parent)


def _design_params(scenario: Scenario) -> Any:
    """The design robot's RobotParams (None for a published linear model)."""
    from twipkit.config.assembly import build_model

    return getattr(build_model(scenario), "params", None)


def sweep_from_dict(data: Mapping[str, Any], *, where: str = "<dict>",
                    base_dir: str | Path | None = None) -> SweepSpec:
    """Validate a parsed sweep document; see :func:`load_sweep`.

    Parameters
    ----------
    data : mapping
        The document.
    where : str
        Its source, for error messages.
    base_dir : path, optional
        Folder the ``[sweep] scenario`` path is relative to (the sweep file's).
    """
    doc = validate(SweepFile, data, where, ConfigError)
    sw = doc.sweep

    # ---- base scenario: its own file's errors name that file
    scen_path = Path(sw.scenario)
    if not scen_path.is_absolute() and base_dir is not None:
        scen_path = Path(base_dir) / scen_path
    try:
        base_data = read_toml(scen_path, what="scenario file")
    except ConfigError as exc:
        raise ConfigError(f"{where}: [sweep] scenario: {exc}") from None
    overrides: dict[str, Any] = {}
    if sw.duration is not None:
        overrides["duration"] = sw.duration
    if sw.record_every is not None:
        overrides["record_every"] = sw.record_every
    base_data = copy.deepcopy(base_data)
    base = scenario_from_dict(base_data, where=str(scen_path), base_dir=scen_path.parent)
    base = replace(base, **overrides)
    if "robots" in base.variation or any(isinstance(v, list) for v in base.variation.values()):
        raise ConfigError(f"{scen_path}: [variation]: a sweep's base scenario gives one value "
                          "per key (the sweep samples one plant per run)")
    if base.noise_seed is not None:
        raise ConfigError(f"{scen_path}: [scenario] noise_seed: each run's noise seed of a "
                          "sweep comes from [sweep] seed; remove it from the base scenario")
    for name, settings in base.sensors.items():
        for key, value in settings.items():
            if isinstance(value, list) and key != "bias":
                raise ConfigError(f"{scen_path}: [sensors.{name}] {key}: a sweep's base "
                                  "scenario gives one value (sample it in the sweep)")
    for i, dist in enumerate(base.disturbances):
        for key in ("force", "impulse"):
            if isinstance(dist.get(key), list):
                raise ConfigError(f"{scen_path}: [[disturbance]] {i + 1} {key}: a sweep's "
                                  "base scenario gives one value (sample it in the sweep)")

    # ---- controllers: a [[controller]]'s errors name the sweep file
    controllers = []
    for i, ctrl in enumerate(doc.controller):
        config = {k: v for k, v in ctrl.config().items() if k != "name"}
        table = {k: v for k, v in config.items() if not (k == "options" and not v)}
        name = ctrl.name or ctrl.kind
        label = f"{where}: [[controller]] {i + 1}"
        if any(c["name"] == name for c in controllers):
            raise ConfigError(f"{label} name: two controllers are named {name!r}; give each "
                              "a unique name")
        scen = replace(base, controller=config)
        controllers.append({"name": name, "table": table, "scenario": scen, "where": label})

    # ---- draws
    draws: dict[str, Distribution] = {}
    robot = _design_params(base)
    params = doc.parameters.model_dump(exclude_none=True) if doc.parameters else {}
    if params and robot is None:
        raise ConfigError(f"{where}: [parameters]: the base scenario's robot is a published "
                          "linear model; [parameters] needs a physical robot")
    for name, raw in params.items():
        if isinstance(raw, dict) and name in ("robot", "body", "wheel", "motor", "friction",
                                              "ground"):
            for key, sub in raw.items():
                full = f"{name}.{key}"
                draws[f"parameters.{full}"] = _robot_draw(full, sub, f"{where}: [parameters."
                                                                     f"{name}] {key}", robot)
            continue
        w = f"{where}: [parameters] {name}"
        if name == "body_mass":
            dist = _distribution(raw, w, support=True)
            draws["parameters.body_mass"] = dist
        elif name == "inertia":
            dist = _distribution(raw, w, support=True)
            if not (dist.scale or dist.same_as):
                raise ConfigError(f"{w}: inertia (all three body inertias) takes scale "
                                  "factors only (scale = true or same_as)")
            draws["parameters.inertia"] = dist
        else:
            full = _LEGACY[name]
            draws[f"parameters.{full}"] = _robot_draw(full, raw, w, robot)
    if "parameters.inertia" in draws and any(
            k.startswith("parameters.body.inertia") for k in draws):
        raise ConfigError(f"{where}: [parameters] inertia scales all three inertias; do not "
                          "also give inertia_pitch, inertia_yaw or inertia_roll")
    if "parameters.body_mass" in draws and "parameters.body.mass" in draws:
        raise ConfigError(f"{where}: [parameters] body_mass: give body_mass or "
                          "[parameters.body] mass, not both")
    sensors = doc.sensors.model_dump(exclude_none=True) if doc.sensors else {}
    for sensor, settings in sensors.items():
        if sensor not in base.sensors:
            raise ConfigError(f"{where}: [sensors.{sensor}]: the base scenario fits no "
                              f"{sensor} (add [sensors.{sensor}] to it)")
        if len(settings) > 1:
            raise ConfigError(f"{where}: [sensors.{sensor}]: give one of "
                              f"{', '.join(settings)}")
        for key, raw in settings.items():
            w = f"{where}: [sensors.{sensor}] {key}"
            other = {"noise_std": "noise_density", "noise_density": "noise_std"}.get(key)
            if other and other in base.sensors[sensor]:
                raise ConfigError(f"{w}: the base scenario gives {sensor} {other}; sample "
                                  "that instead")
            angular = sensor in ("gyro", "tilt") and key != "noise_density"
            dist = _distribution(raw, w, support=False, angle=angular,
                                 rate=sensor == "gyro")
            if dist.scale and key not in base.sensors[sensor]:
                raise ConfigError(f"{w}: scale = true needs a base value; the base scenario "
                                  f"gives no {sensor} {key}")
            draws[f"sensors.{sensor}.{key}"] = dist
    actuator = doc.actuator.model_dump(exclude_none=True) if doc.actuator else {}
    for key, raw in actuator.items():
        w = f"{where}: [actuator] {key}"
        kind = (base.actuator or {}).get("kind", "ideal")
        if kind != _ACTUATOR_KEYS[key][0]:
            raise ConfigError(f"{w}: a setting of [actuator] kind = "
                              f"{_ACTUATOR_KEYS[key][0]!r}; the base scenario's actuator is "
                              f"{'kind = ' + repr(kind) if base.actuator else 'none (ideal)'}")
        dist = _distribution(raw, w, integer=key == "pwm_bits", support=_ACTUATOR_KEYS[key][1],
                             scale_allowed=key != "pwm_bits")
        if dist.scale and base.actuator.get(key) is None:
            raise ConfigError(f"{w}: scale = true needs a base value; the base scenario's "
                              f"[actuator] gives no {key}")
        if key == "pwm_bits":
            lo, hi = dist.support()
            if lo < 1 or hi > 32:
                raise ConfigError(f"{w}: PWM bits must lie in 1..32; the distribution spans "
                                  f"{lo:.0f}..{hi:.0f}")
        draws[f"actuator.{key}"] = dist
    if doc.timing is not None and doc.timing.delay_ticks is not None:
        draws["timing.delay_ticks"] = _distribution(
            doc.timing.delay_ticks, f"{where}: [timing] delay_ticks", integer=True,
            scale_allowed=False, support=False)
    initial = doc.initial.model_dump(exclude_none=True) if doc.initial else {}
    for key, raw in initial.items():
        draws[f"initial.{key}"] = _distribution(raw, f"{where}: [initial] {key}",
                                                angle=key in _ANGULAR, rate=key in _RATES,
                                                scale_allowed=False)
    disturbances = []
    for i, raw in enumerate(doc.disturbance):
        plain = dict(raw)
        for key in ("force", "impulse"):
            if key in plain and isinstance(plain[key], dict):
                from twipkit.config.sweep import _check_distribution

                try:
                    _check_distribution(plain[key])
                except Exception as exc:   # a PydanticCustomError: its one-line message
                    message = getattr(exc, "context", {}) or {}
                    raise ConfigError(f"{where}: [[disturbance]] {i + 1} {key}: "
                                      f"{message.get('message', exc)}") from None
                draws[f"disturbance.{i}.{key}"] = _distribution(
                    plain[key], f"{where}: [[disturbance]] {i + 1} {key}", scale_allowed=False)
                plain[key] = 1.0     # placeholder for validation
        checked = _check_disturbance(plain, where, i)
        disturbances.append({k: v for k, v in checked.items()
                             if f"disturbance.{i}.{k}" not in draws} | {
            k: None for k in ("force", "impulse") if f"disturbance.{i}.{k}" in draws})
    for key, dist in draws.items():
        if dist.same_as is not None:
            target = f"parameters.{dist.same_as}"
            if not key.startswith("parameters.") or target not in draws or \
                    draws[target].same_as is not None or not draws[target].scale:
                raise ConfigError(f"{where}: [parameters] {key.split('.', 1)[1]} same_as: "
                                  "must name another [parameters] key drawn with scale = "
                                  f"true; got {dist.same_as!r}")
    draws = dict(sorted(draws.items()))

    grid = _grid(doc, where, robot, draws)
    runs = sw.runs
    if grid is not None:
        if runs is None:
            runs = grid.points
        elif runs % grid.points:
            raise ConfigError(f"{where}: [sweep] runs: with [grid] a multiple of its "
                              f"{grid.points} points; got {runs}")
    elif runs is None:
        raise ConfigError(f"{where}: [sweep] runs: required, missing (or give a [grid])")

    roa = None
    if doc.roa is not None:
        roa = _roa(doc.roa, where, overrides.get("duration", base.duration))
        if roa.plants == "sampled" and roa.samples > runs:
            raise ConfigError(f"{where}: [roa] samples: {roa.samples} uses runs "
                              f"0..samples-1; the sweep has only {runs} runs")
    return SweepSpec(name=sw.name, description=sw.description, source=where, base=base,
                     base_data=base_data, base_dir=scen_path.parent, runs=runs,
                     seed=sw.seed, chunk_size=sw.chunk_size, worst_cases=sw.worst_cases,
                     worst_metric=sw.worst_metric, controllers=tuple(controllers),
                     draws=draws, disturbances=tuple(disturbances),
                     disturbance_mode=sw.disturbances or "add", grid=grid, roa=roa,
                     overrides=overrides)


def _robot_draw(full: str, raw: Any, where: str, robot: Any) -> Distribution:
    """A draw of a robot-file key, checked against the key's bounds and the robot."""
    if full.startswith("motor.") and robot is not None and robot.motor is None:
        raise ConfigError(f"{where}: robot {robot.name!r} has no [motor] (its inputs are "
                          "torques)")
    support, angle = _SUPPORT[full]
    return _distribution(raw, where, angle=angle, support=support,
                         scale_allowed=full != "ground.slope",
                         limit=math.pi / 2 if full == "ground.slope" else None)


def _check_disturbance(table: dict[str, Any], where: str, i: int) -> dict[str, Any]:
    """A sweep [[disturbance]] checked with the scenario's schema, blamed on the sweep."""
    from pydantic import TypeAdapter, ValidationError

    from twipkit.config.messages import one_line
    from twipkit.config.scenario import ScenarioFile

    probe = {"scenario": {"name": "probe", "duration": 1.0, "seed": 0},
             "robot": {"preset": "muhammad2013"},
             "controller": {"kind": "conventional", "rate_hz": 1000.0},
             "disturbance": [*([{}] * 0), table]}
    try:
        ScenarioFile.model_validate(probe)
    except ValidationError as exc:
        text = one_line(exc, ScenarioFile, where)
        raise ConfigError(text.replace("[[disturbance]] 1", f"[[disturbance]] {i + 1}")
                          ) from None
    del TypeAdapter
    out = dict(table)
    out.setdefault("on", "body")
    return out


def _grid(doc: Any, where: str, robot: Any, draws: Mapping[str, Distribution]
          ) -> GridSpec | None:
    if doc.grid is None:
        return None
    axes: list[tuple[str, np.ndarray]] = []
    for section, table in doc.grid.model_dump(exclude_none=True).items():
        for key, axis in table.items():
            if section == "initial":
                full = f"initial.{key}"
                angle, rate, support, limit = key in _ANGULAR, key in _RATES, None, None
            else:
                full = f"parameters.{section}.{key}"
                if section == "motor" and robot is not None and robot.motor is None:
                    raise ConfigError(f"{where}: [grid.motor] {key}: robot {robot.name!r} has "
                                      "no [motor]")
                if robot is None:
                    raise ConfigError(f"{where}: [grid.{section}] {key}: the base scenario's "
                                      "robot is a published linear model")
                support, angle = _SUPPORT[f"{section}.{key}"]
                rate = False
                limit = math.pi / 2 if key == "slope" else None
            w = f"{where}: [grid.{section}] {key}"
            if full in draws or (full == "parameters.body.mass" and
                                 "parameters.body_mass" in draws):
                raise ConfigError(f"{w}: also drawn at random; a key is either on the grid or "
                                  "drawn")
            if axis.get("values") is not None:
                values = np.array([_value(v, f"{w} values", angle=angle, rate=rate)
                                   for v in axis["values"]])
            else:
                lo = _value(axis["low"], f"{w} low", angle=angle, rate=rate)
                hi = _value(axis["high"], f"{w} high", angle=angle, rate=rate)
                if axis["points"] > 1 and not lo < hi:
                    raise ConfigError(f"{w}: needs low < high; got {lo:.6g}, {hi:.6g}")
                values = np.linspace(lo, hi, axis["points"])
            if support is True and np.any(values <= 0):
                raise ConfigError(f"{w}: values must be positive; got {values.min():.6g}")
            if support is False and np.any(values < 0):
                raise ConfigError(f"{w}: values must not be negative; got {values.min():.6g}")
            if limit is not None and np.any(np.abs(values) >= limit):
                raise ConfigError(f"{w}: values must lie in (-{limit:.6g}, {limit:.6g})")
            axes.append((full, values))
    if not axes:
        return None
    if len(axes) > 2:
        raise ConfigError(f"{where}: [grid]: one or two keys; got {len(axes)} "
                          f"({', '.join(k for k, _ in axes)})")
    return GridSpec(tuple(k for k, _ in axes), tuple(v for _, v in axes))


def _roa(roa: Any, where: str, duration: float) -> RoaSpec:
    axes = {}
    for key in ("phi", "phi_dot"):
        axis = getattr(roa, key)
        w = f"{where}: [roa] {key}"
        lo = _value(axis.low, f"{w} low", angle=True, rate=key == "phi_dot")
        hi = _value(axis.high, f"{w} high", angle=True, rate=key == "phi_dot")
        if axis.points > 1 and not lo < hi:
            raise ConfigError(f"{w}: needs low < high; got {lo:.6g}, {hi:.6g}")
        axes[key] = np.linspace(lo, hi, axis.points)
    if roa.plants == "nominal" and roa.samples != 1:
        raise ConfigError(f'{where}: [roa] samples: > 1 needs plants = "sampled" (the nominal '
                          "plant is the same every time)")
    return RoaSpec(axes["phi"], axes["phi_dot"], roa.plants, roa.samples,
                   roa.duration if roa.duration is not None else duration)


_ = (STATE_NAMES, VARIABLE_KEYS)
