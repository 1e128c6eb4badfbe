"""Monte Carlo robustness sweeps and regions of attraction, resumable and distributable.

A *sweep file* (TOML) names a base scenario, one or more controllers and distributions over
what is uncertain; :func:`run_sweep` simulates every run (batched on the engine, in chunks),
writes each finished chunk at once, and reports success rates, metric distributions, the
worst cases as re-runnable scenario files, plots and a region of attraction.

Schema (unknown keys, missing required keys and wrong types are
:class:`~twipkit.errors.ConfigError` naming the file and the key; angles and rates accept
``"30deg"`` / ``"5deg/s"`` strings as in scenarios)::

    [sweep]        name (str), scenario (path to the base scenario, relative to this file),
                   runs (int >= 1), seed (int >= 0); optional description (str),
                   chunk_size (int, runs per chunk, default 256), duration (s) and
                   record_every (ticks): override the base scenario's,
                   worst_cases (int per controller, default 5), worst_metric (a metric
                   column, default "phi.iae": ranks the runs that did not fall)
    [[controller]] one or more: a scenario's [controller] table (kind, rate_hz,
                   [controller.options]) plus an optional unique name (default: kind)
    [parameters]   plant parameters, each a distribution (below); the controller is always
                   designed on the base scenario's [robot]:
                   body_mass (kg), inertia (the three body inertias together; scale only),
                   inertia_pitch, inertia_yaw, inertia_roll (kg m^2), com_height (m),
                   wheel_mass (kg), friction_body_wheel, friction_wheel_ground (N m s/rad),
                   gear_ratio (-), rotor_inertia (kg m^2), torque_constant (N m/A),
                   back_emf_constant (V s/rad), resistance (ohm) (motor robots only),
                   slope (angle)
    [sensors.<name>]  sampled sensor settings of a sensor the base scenario fits:
                   accelerometer.noise_std (m/s^2) | noise_density (m/s^2/sqrt(Hz)),
                   gyro.noise_std (rad/s) | noise_density (rad/s/sqrt(Hz)),
                   tilt.resolution (rad)
    [timing]       delay_ticks (computation delay, whole ticks: integers or constant)
    [initial]      state name -> distribution (replaces the base scenario's value)
    [[disturbance]]  added to the base scenario's: a scenario [[disturbance]] table whose
                   force (N) or impulse (N s) may be a distribution (start and duration fixed)
    [roa]          region of attraction over (phi_0, phi_dot_0): phi and phi_dot tables
                   {low, high, points}; optional plants = "nominal" (default: the base
                   scenario as it is, none of the sweep's draws or disturbances) |
                   "sampled" (sample j uses run j's draws), samples
                   (int, runs per grid point; default 1), duration (s)

A distribution is a table ``{dist = ..., ...}`` or a bare number (a constant)::

    {dist = "uniform", low, high}
    {dist = "normal", mean, std}           optional low, high: truncated (inverse CDF)
    {dist = "lognormal", median, sigma}    value = median exp(sigma z), z ~ N(0, 1)
    {dist = "integers", low, high}         inclusive (delay_ticks)
    {dist = "constant", value}
    {same_as = "body_mass"}                the same factor as another scale draw

Numbers are in the key's SI unit, or, with ``scale = true``, factors on the design robot's
(or base scenario's) value. A distribution whose support leaves the physical range (a
normal mass without a positive ``low``) is an error, never clipped.

Randomness: run ``i`` draws from ``SeedSequence(seed).spawn(runs)[i]`` (built directly as
``SeedSequence(seed, spawn_key=(i,))``): its first child samples the distributions (one
draw per key, keys in sorted order), its second gives the run's scenario seed, from which
the sensors' streams come exactly as in a one-robot scenario with that seed (each robot of
a batch has its own streams: twipkit.sim.sensors, "Random streams"). Nothing depends on
chunk order or size, on the number of workers, or on which controller runs; every
controller sees the same plants and noise (common random numbers).

Output folder (``DIR``)::

    spec.json                the resolved sweep and its hash (what a resumed run must match)
    chunks/runs-A-B.parquet  one row per (run, controller) for runs A <= i < B: run,
                             controller, run_seed, draw.<key>, plant.<param>, status,
                             end_time, fall_time (s), command_peak, command_rms,
                             <phi|v|psi>.<metric> (twipkit.analysis.metrics.simulation_metrics)
    roa/items-A-B.parquet    the region-of-attraction runs (cell, phi0, phi_dot0, sample,
                             controller, status, end_time, fall_time)
    summary.json             per controller: success rate, Wilson 95 % interval, status
                             counts, metric quantiles, worst cases; the ROA grids
    worst_cases/*.toml       scenario files: ``twip simulate`` reproduces the run
    *.png                    success rates with intervals, metric histograms, ROA maps

Chunks are Parquet (pyarrow, the optional ``sweep`` extra): typed columns, compressed, the
sweep's hash in each file's metadata, readable as one dataset by pandas, polars, DuckDB or
dask (``pandas.read_parquet("DIR/chunks")``). One file per chunk, written to a temporary
name and renamed, so a kill never leaves a half chunk: a resumed run reads the finished
chunks' metadata, checks the hash, and computes only the runs no chunk holds.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from twipkit.errors import ConfigError, DesignError, ParameterError
from twipkit.io import read_toml
from twipkit.names import STATE_INDEX, STATE_NAMES
from twipkit.params import PARAM_NAMES
from twipkit.sim.scenario import SENSOR_NAMES, Scenario, scenario_from_dict

__all__ = ["Distribution", "RoaSpec", "SweepOutcome", "SweepSpec", "compute_chunk",
           "dask_client", "load_results", "load_roa_results", "load_sweep", "run_sweep",
           "simulate_run", "summary_lines", "sweep_from_dict", "to_toml", "wilson_interval"]

Progress = Callable[[int, int], None]

FORMAT_VERSION = 2
"""Bumped when the chunk layout or the meaning of a column changes (part of the hash).
2: each run's noise is its one-robot scenario's (the sensors' per-robot streams)."""

WILSON_Z = 1.959963984540054
"""Standard normal quantile for a two-sided 95 % interval, ``Phi^-1(0.975)``."""

METRIC_NAMES: tuple[str, ...] = ("overshoot", "undershoot", "rise_time", "settling_time_2",
                                 "settling_time_5", "steady_state_error", "final_value",
                                 "iae", "ise")
"""Step metrics kept per signal (twipkit.analysis.metrics), NaN where they do not exist."""

QUANTILES: tuple[float, ...] = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)

# name -> (unit, support: True positive / False non-negative / None any, angle, exact)
# "exact": a scenario's [variation] can express it, so a worst case re-runs bit for bit
_PARAMETERS: dict[str, tuple[str, bool | None, bool, bool]] = {
    "body_mass": ("kg", True, False, True),
    "inertia": ("factor", True, False, True),
    "inertia_pitch": ("kg m^2", True, False, False),
    "inertia_yaw": ("kg m^2", True, False, False),
    "inertia_roll": ("kg m^2", True, False, False),
    "com_height": ("m", True, False, False),
    "wheel_mass": ("kg", True, False, False),
    "friction_body_wheel": ("N m s/rad", False, False, False),
    "friction_wheel_ground": ("N m s/rad", False, False, False),
    "gear_ratio": ("-", True, False, False),
    "rotor_inertia": ("kg m^2", False, False, False),
    "torque_constant": ("N m/A", False, False, False),
    "back_emf_constant": ("V s/rad", False, False, False),
    "resistance": ("ohm", True, False, False),
    "slope": ("rad", None, True, True),
}
_MOTOR = ("gear_ratio", "rotor_inertia", "torque_constant", "back_emf_constant", "resistance")
_SENSOR_KEYS: dict[str, tuple[str, ...]] = {
    "accelerometer": ("noise_std", "noise_density"),
    "gyro": ("noise_std", "noise_density"),
    "tilt": ("resolution",),
}
_ANGULAR = {"psi", "psi_dot", "phi", "phi_dot"}
_PI = STATE_INDEX["phi"]
_PD = STATE_INDEX["phi_dot"]
_CHUNK_RE = re.compile(r"^(runs|items)-(\d+)-(\d+)\.parquet$")


# =========================================================================== values
def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(value: Any, where: str, *, angle: bool = False) -> float:
    if angle:
        from twipkit.sim.scenario import _angle  # the one parser of "30deg" strings

        return _angle(value, where)
    if not _is_number(value) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number; got {value!r}")
    return float(value)


def _int(value: Any, where: str, *, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{where} must be an integer >= {minimum}; got {value!r}")
    return value


def _check_keys(table: Any, allowed: Sequence[str], where: str, name: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: [{name}] must be a table; got {table!r}")
    for key in table:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown key {name}.{key}; expected one of "
                              f"{', '.join(allowed)}")
    return table


# =========================================================================== distributions
@dataclass(frozen=True)
class Distribution:
    """One scalar distribution (module docstring), in its key's unit or as a factor.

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


def _distribution(raw: Any, where: str, *, angle: bool = False, integer: bool = False,
                  scale_allowed: bool = True, support: bool | None = None,
                  limit: float | None = None) -> Distribution:
    """Validate one distribution table (or bare number) for a key."""
    if _is_number(raw) or isinstance(raw, str):
        raw = {"dist": "constant", "value": raw}
    if not isinstance(raw, dict):
        raise ConfigError(f"{where} must be a number or a distribution table like "
                          f"{{dist = \"uniform\", low = 1.0, high = 2.0}}; got {raw!r}")
    if "same_as" in raw:
        if set(raw) != {"same_as"}:
            raise ConfigError(f"{where}: same_as takes no other keys; got {sorted(raw)}")
        if not isinstance(raw["same_as"], str):
            raise ConfigError(f"{where}.same_as must be a key name; got {raw['same_as']!r}")
        return Distribution("constant", 1.0, scale=True, same_as=raw["same_as"])
    kind = raw.get("dist")
    if kind not in _DIST_KEYS:
        raise ConfigError(f"{where}.dist must be one of {', '.join(_DIST_KEYS)}; got {kind!r}")
    allowed = ("dist", *_DIST_KEYS[kind], "scale") + (("low", "high") if kind == "normal"
                                                        else ())
    for key in raw:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown key {key!r} for dist = {kind!r}; expected "
                              f"{', '.join(allowed)}")
    for key in _DIST_KEYS[kind]:
        if key not in raw:
            raise ConfigError(f"{where}: dist = {kind!r} needs {key}")
    scale = raw.get("scale", False)
    if not isinstance(scale, bool):
        raise ConfigError(f"{where}.scale must be true or false; got {scale!r}")
    if scale and not scale_allowed:
        raise ConfigError(f"{where}: scale = true is not allowed here (give values in the "
                          "key's unit)")
    as_angle = angle and not scale
    if integer and kind not in ("integers", "constant"):
        raise ConfigError(f"{where}: an integer quantity needs dist = \"integers\" or a "
                          f"constant; got dist = {kind!r}")
    if kind == "integers" and not integer:
        raise ConfigError(f"{where}: dist = \"integers\" is for whole-tick quantities "
                          "(delay_ticks)")
    names = _DIST_KEYS[kind]
    if integer:
        a = float(_int(raw[names[0]], f"{where}.{names[0]}"))
        b = float(_int(raw[names[-1]], f"{where}.{names[-1]}")) if len(names) > 1 else a
    else:
        # sigma of a lognormal is dimensionless; std of an angle is an angle
        a = _number(raw[names[0]], f"{where}.{names[0]}", angle=as_angle)
        b = (_number(raw[names[1]], f"{where}.{names[1]}",
                     angle=as_angle and kind != "lognormal") if len(names) > 1 else 0.0)
    low = _number(raw["low"], f"{where}.low", angle=as_angle) if "low" in raw and \
        kind == "normal" else -math.inf
    high = _number(raw["high"], f"{where}.high", angle=as_angle) if "high" in raw and \
        kind == "normal" else math.inf
    if kind in ("uniform", "integers") and not a <= b:
        raise ConfigError(f"{where}: needs low <= high; got low = {a}, high = {b}")
    if kind == "normal":
        if b <= 0:
            raise ConfigError(f"{where}.std must be positive; got {b}")
        if not low < high:
            raise ConfigError(f"{where}: needs low < high; got low = {low}, high = {high}")
    if kind == "lognormal":
        if a <= 0 or b < 0:
            raise ConfigError(f"{where}: a lognormal needs median > 0 and sigma >= 0; got "
                              f"median = {a}, sigma = {b}")
    dist = Distribution(kind, a, b, low, high, scale=scale)
    lo, hi = dist.support()
    if scale and lo <= 0:
        raise ConfigError(f"{where}: scale factors must be positive; the distribution "
                          f"reaches {lo} (give a positive low)")
    if not scale and support is True and lo <= 0:
        raise ConfigError(f"{where}: the value must be positive; the distribution reaches "
                          f"{lo} (give a positive low)")
    if not scale and support is False and lo < 0:
        raise ConfigError(f"{where}: the value must not be negative; the distribution "
                          f"reaches {lo} (give low >= 0)")
    if limit is not None and not scale and not (-limit < lo and hi < limit):
        raise ConfigError(f"{where}: values must lie in (-{limit:.6g}, {limit:.6g}); the "
                          f"distribution spans [{lo:.6g}, {hi:.6g}]")
    return dist


# =========================================================================== the spec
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


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep (module docstring for the schema); build with :func:`load_sweep`.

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
        ``name``, ``table`` (the scenario [controller] table) and ``scenario`` (the base
        scenario with that controller).
    draws : dict of str to Distribution
        Full key (``parameters.body_mass``, ``sensors.gyro.noise_density``,
        ``timing.delay_ticks``, ``initial.phi``, ``disturbance.0.impulse``) to its
        distribution, sorted by key.
    disturbances : tuple of dict
        The sweep's own [[disturbance]] tables (magnitude placeholders).
    roa : RoaSpec or None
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
    roa: RoaSpec | None = None
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def controller_names(self) -> tuple[str, ...]:
        """Controller labels, in the file's order."""
        return tuple(c["name"] for c in self.controllers)

    def describe(self) -> dict[str, Any]:
        """What determines every run's result (what the hash covers), JSON-ready."""
        base = self.base.to_dict()
        base.pop("source", None)
        base.pop("name", None)
        base.pop("description", None)
        robot = dict(base["robot"])
        if "file" in robot:   # the file's content matters, not where it lies
            robot["file"] = hashlib.sha256(Path(robot["file"]).read_bytes()).hexdigest()
        base["robot"] = robot
        import twipkit

        return {"format": FORMAT_VERSION, "twipkit": twipkit.__version__, "seed": self.seed,
                "base": base, "controllers": [{"name": c["name"], **c["table"]}
                                              for c in self.controllers],
                "draws": {k: d.to_dict() for k, d in self.draws.items()},
                "disturbances": list(self.disturbances)}

    @property
    def hash(self) -> str:
        """SHA-256 of :meth:`describe` (runs, chunk size and reporting excluded)."""
        text = json.dumps(_jsonable(self.describe()), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def roa_hash(self) -> str:
        """Hash of the region-of-attraction runs (the sweep's plus the grid)."""
        text = json.dumps({"sweep": self.hash, "roa": _jsonable(self.roa.to_dict())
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
                "roa": None if self.roa is None else self.roa.to_dict(),
                "hash": self.hash}


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep TOML file.

    Raises
    ------
    ConfigError
        Missing or unreadable file, invalid TOML, or a schema violation; the message names
        the file and the key.
    """
    path = Path(path)
    data = read_toml(path, what="sweep file")
    return sweep_from_dict(data, where=str(path), base_dir=path.parent)


_SWEEP_KEYS = ("name", "scenario", "runs", "seed", "description", "chunk_size", "duration",
               "record_every", "worst_cases", "worst_metric")
_TOP = ("sweep", "controller", "parameters", "sensors", "timing", "initial", "disturbance",
        "roa")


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
        Folder the ``sweep.scenario`` path is relative to (the sweep file's).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: a sweep is a table of sections; got {data!r}")
    for key in data:
        if key not in _TOP:
            raise ConfigError(f"{where}: unknown section [{key}]; expected "
                              f"{', '.join('[' + s + ']' for s in _TOP)}")
    for key in ("sweep", "controller"):
        if key not in data:
            raise ConfigError(f"{where}: missing section [{key}]")
    sw = _check_keys(data["sweep"], _SWEEP_KEYS, where, "sweep")
    for key in ("name", "scenario", "runs", "seed"):
        if key not in sw:
            raise ConfigError(f"{where}: missing key sweep.{key}")
    for key in ("name", "scenario", "description", "worst_metric"):
        if key in sw and not isinstance(sw[key], str):
            raise ConfigError(f"{where}: sweep.{key} must be a string; got {sw[key]!r}")
    runs = _int(sw["runs"], f"{where}: sweep.runs", minimum=1)
    seed = _int(sw["seed"], f"{where}: sweep.seed")
    chunk = _int(sw.get("chunk_size", 256), f"{where}: sweep.chunk_size", minimum=1)
    worst = _int(sw.get("worst_cases", 5), f"{where}: sweep.worst_cases")
    metric = sw.get("worst_metric", "phi.iae")
    valid_metrics = ["end_time", "command_peak", "command_rms"] + [
        f"{s}.{m}" for s in ("phi", "v", "psi") for m in METRIC_NAMES]
    if metric not in valid_metrics:
        raise ConfigError(f"{where}: sweep.worst_metric must be one of "
                          f"{', '.join(valid_metrics)}; got {metric!r}")

    # ---- base scenario
    scen_path = Path(sw["scenario"])
    if not scen_path.is_absolute() and base_dir is not None:
        scen_path = Path(base_dir) / scen_path
    if not scen_path.is_file():
        raise ConfigError(f"{where}: sweep.scenario: scenario file {str(scen_path)!r} does "
                          "not exist")
    try:
        base_data = tomllib.loads(scen_path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{scen_path}: not valid TOML ({exc})") from None
    overrides: dict[str, Any] = {}
    if "duration" in sw:
        overrides["duration"] = _number(sw["duration"], f"{where}: sweep.duration")
        if overrides["duration"] <= 0:
            raise ConfigError(f"{where}: sweep.duration must be positive seconds; got "
                              f"{sw['duration']}")
    if "record_every" in sw:
        overrides["record_every"] = _int(sw["record_every"], f"{where}: sweep.record_every",
                                         minimum=1)
    base_data = copy.deepcopy(base_data)
    if isinstance(base_data.get("scenario"), dict):
        base_data["scenario"].update(overrides)
    base = scenario_from_dict(base_data, where=str(scen_path), base_dir=scen_path.parent)
    var = base.variation
    if "robots" in var or any(isinstance(v, list) for v in var.values()):
        raise ConfigError(f"{scen_path}: [variation] of a sweep's base scenario must give one "
                          "value per key (the sweep samples one plant per run); got "
                          f"{var}")
    if base.noise_seed is not None:
        raise ConfigError(f"{scen_path}: scenario.noise_seed of a sweep's base scenario: each "
                          "run's noise seed comes from sweep.seed (module docstring); remove "
                          f"it (got {list(base.noise_seed)})")
    for name, settings in base.sensors.items():
        if isinstance(settings.get("seed"), list):
            raise ConfigError(f"{scen_path}: sensors.{name}.seed of a sweep's base scenario "
                              "must be one int (every run's stream) or absent; got "
                              f"{settings['seed']}")
    for i, dist in enumerate(base.disturbances):
        for key in ("force", "impulse"):
            if isinstance(dist.get(key), list):
                raise ConfigError(f"{scen_path}: disturbance[{i}].{key} of a sweep's base "
                                  "scenario must be one value; sample it in the sweep")

    # ---- controllers
    raw_ctrl = data["controller"]
    if isinstance(raw_ctrl, dict):
        raw_ctrl = [raw_ctrl]
    if not isinstance(raw_ctrl, list) or not raw_ctrl:
        raise ConfigError(f"{where}: [[controller]] must be one or more tables")
    controllers = []
    for i, table in enumerate(raw_ctrl):
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: controller[{i}] must be a table; got {table!r}")
        table = dict(table)
        name = table.pop("name", table.get("kind"))
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
            raise ConfigError(f"{where}: controller[{i}].name must be letters, digits, '_', "
                              f"'-' or '.'; got {name!r}")
        if any(c["name"] == name for c in controllers):
            raise ConfigError(f"{where}: controller[{i}]: two controllers are named {name!r};"
                              " give each a unique name")
        doc = {**base_data, "controller": table}
        scen = scenario_from_dict(doc, where=f"{where}: controller[{i}]",
                                  base_dir=scen_path.parent)
        scen = replace(scen, source=str(scen_path))
        controllers.append({"name": name, "table": table, "scenario": scen})

    # ---- draws
    draws: dict[str, Distribution] = {}
    robot = _design_params(base)
    if "parameters" in data:
        params = _check_keys(data["parameters"], tuple(_PARAMETERS), where, "parameters")
        for key, raw in params.items():
            _unit, support, angle, _ = _PARAMETERS[key]
            w = f"{where}: parameters.{key}"
            if key in _MOTOR and robot is not None and robot.motor is None:
                raise ConfigError(f"{w}: robot {robot.name!r} has no motor model")
            dist = _distribution(raw, w, angle=angle, support=support,
                                 scale_allowed=key != "slope",
                                 limit=math.pi / 2 if key == "slope" else None)
            if key == "inertia" and not (dist.scale or dist.same_as):
                raise ConfigError(f"{w}: inertia (all three body inertias) takes scale "
                                  "factors only (scale = true or same_as)")
            draws[f"parameters.{key}"] = dist
        if "inertia" in params and {"inertia_pitch", "inertia_yaw", "inertia_roll"} & set(
                params):
            raise ConfigError(f"{where}: parameters.inertia scales all three inertias; do "
                              "not also give inertia_pitch, inertia_yaw or inertia_roll")
        if robot is None and params:
            raise ConfigError(f"{where}: [parameters] needs a physical robot; the base "
                              "scenario's is a published linear model")
    if "sensors" in data:
        table = _check_keys(data["sensors"], tuple(_SENSOR_KEYS), where, "sensors")
        for sensor, settings in table.items():
            _check_keys(settings, _SENSOR_KEYS[sensor], where, f"sensors.{sensor}")
            if sensor not in base.sensors:
                raise ConfigError(f"{where}: sensors.{sensor}: the base scenario fits no "
                                  f"{sensor} (add [sensors.{sensor}] to it)")
            if len(settings) > 1:
                raise ConfigError(f"{where}: sensors.{sensor}: give one of "
                                  f"{', '.join(settings)}")
            for key, raw in settings.items():
                w = f"{where}: sensors.{sensor}.{key}"
                other = {"noise_std": "noise_density", "noise_density": "noise_std"}.get(key)
                if other and other in base.sensors[sensor]:
                    raise ConfigError(f"{w}: the base scenario gives {sensor}.{other}; sample "
                                      "that instead")
                dist = _distribution(raw, w, support=False)
                if dist.scale and key not in base.sensors[sensor]:
                    raise ConfigError(f"{w}: scale = true needs a base value; the base "
                                      f"scenario gives no {sensor}.{key}")
                draws[f"sensors.{sensor}.{key}"] = dist
    if "timing" in data:
        table = _check_keys(data["timing"], ("delay_ticks",), where, "timing")
        if "delay_ticks" in table:
            draws["timing.delay_ticks"] = _distribution(
                table["delay_ticks"], f"{where}: timing.delay_ticks", integer=True,
                scale_allowed=False, support=False)
    if "initial" in data:
        table = _check_keys(data["initial"], STATE_NAMES, where, "initial")
        for key, raw in table.items():
            draws[f"initial.{key}"] = _distribution(raw, f"{where}: initial.{key}",
                                                    angle=key in _ANGULAR,
                                                    scale_allowed=False)
    disturbances = []
    raw_list = data.get("disturbance", [])
    if not isinstance(raw_list, list):
        raise ConfigError(f"{where}: disturbances are an array of tables, [[disturbance]]")
    for i, raw in enumerate(raw_list):
        if not isinstance(raw, dict):
            raise ConfigError(f"{where}: disturbance[{i}] must be a table; got {raw!r}")
        plain = dict(raw)
        for key in ("force", "impulse"):
            if key in plain and isinstance(plain[key], dict):
                draws[f"disturbance.{i}.{key}"] = _distribution(
                    plain[key], f"{where}: disturbance[{i}].{key}", scale_allowed=False)
                plain[key] = 1.0     # placeholder for validation
        probe = {"scenario": {"name": "probe", "duration": 1.0, "seed": 0},
                 "robot": {"preset": "muhammad2013"},
                 "controller": {"kind": "conventional", "rate_hz": 1000.0},
                 "disturbance": [plain]}
        checked = scenario_from_dict(probe, where=f"{where}: sweep").disturbances[0]
        disturbances.append({k: v for k, v in checked.items()
                             if f"disturbance.{i}.{k}" not in draws} | {
            k: None for k in ("force", "impulse") if f"disturbance.{i}.{k}" in draws})
    for key, dist in draws.items():
        if dist.same_as is not None:
            target = f"parameters.{dist.same_as}"
            if not key.startswith("parameters.") or target not in draws or \
                    draws[target].same_as is not None or not draws[target].scale:
                raise ConfigError(f"{where}: {key}.same_as must name another [parameters] "
                                  f"key drawn with scale = true; got {dist.same_as!r}")
    draws = dict(sorted(draws.items()))

    roa = None
    if "roa" in data:
        roa = _roa(data["roa"], where, overrides.get("duration", base.duration))
        if roa.plants == "sampled" and roa.samples > runs:
            raise ConfigError(f"{where}: roa.samples = {roa.samples} uses runs 0..samples-1;"
                              f" the sweep has only {runs} runs")
    return SweepSpec(name=sw["name"], description=sw.get("description", ""), source=where,
                     base=base, base_data=base_data, base_dir=scen_path.parent, runs=runs,
                     seed=seed, chunk_size=chunk, worst_cases=worst, worst_metric=metric,
                     controllers=tuple(controllers), draws=draws,
                     disturbances=tuple(disturbances), roa=roa, overrides=overrides)


def _roa(raw: Any, where: str, duration: float) -> RoaSpec:
    table = _check_keys(raw, ("phi", "phi_dot", "plants", "samples", "duration"), where,
                        "roa")
    axes = {}
    for key in ("phi", "phi_dot"):
        if key not in table:
            raise ConfigError(f"{where}: missing key roa.{key} ({{low, high, points}})")
        axis = _check_keys(table[key], ("low", "high", "points"), where, f"roa.{key}")
        for sub in ("low", "high", "points"):
            if sub not in axis:
                raise ConfigError(f"{where}: missing key roa.{key}.{sub}")
        lo = _number(axis["low"], f"{where}: roa.{key}.low", angle=True)
        hi = _number(axis["high"], f"{where}: roa.{key}.high", angle=True)
        points = _int(axis["points"], f"{where}: roa.{key}.points", minimum=1)
        if points > 1 and not lo < hi:
            raise ConfigError(f"{where}: roa.{key} needs low < high; got {lo}, {hi}")
        axes[key] = np.linspace(lo, hi, points)
    plants = table.get("plants", "nominal")
    if plants not in ("nominal", "sampled"):
        raise ConfigError(f"{where}: roa.plants must be \"nominal\" or \"sampled\"; got "
                          f"{plants!r}")
    samples = _int(table.get("samples", 1), f"{where}: roa.samples", minimum=1)
    if plants == "nominal" and samples != 1:
        raise ConfigError(f"{where}: roa.samples > 1 needs plants = \"sampled\" (the nominal "
                          "plant is the same every time)")
    dur = duration
    if "duration" in table:
        dur = _number(table["duration"], f"{where}: roa.duration")
        if dur <= 0:
            raise ConfigError(f"{where}: roa.duration must be positive seconds; got {dur}")
    return RoaSpec(axes["phi"], axes["phi_dot"], plants, samples, dur)


def _design_params(scenario: Scenario) -> Any:
    """The design robot's RobotParams (None for a published linear model)."""
    model = _model(scenario)
    return getattr(model, "params", None)


# =========================================================================== sampling
def run_seed_sequence(seed: int, run: int) -> np.random.SeedSequence:
    """Run ``run``'s root: the same as ``SeedSequence(seed).spawn(run + 1)[run]``."""
    return np.random.SeedSequence(seed, spawn_key=(run,))


def sample_runs(spec: SweepSpec, runs: Sequence[int]) -> tuple[dict[str, np.ndarray],
                                                              np.ndarray]:
    """The draws of the given runs (``-1``: the nominal run, no draws).

    Returns
    -------
    draws : dict of str to numpy.ndarray (n,)
        Per key (:attr:`SweepSpec.draws`); NaN for a nominal run.
    run_seed : numpy.ndarray (n,) of int64
        Each run's scenario seed (the base scenario's for a nominal run).
    """
    n = len(runs)
    out = {key: np.full(n, np.nan) for key in spec.draws}
    seeds = np.empty(n, dtype=np.int64)
    for j, run in enumerate(runs):
        if run < 0:
            seeds[j] = spec.base.seed
            continue
        sample_ss, seed_ss = run_seed_sequence(spec.seed, int(run)).spawn(2)
        rng = np.random.default_rng(sample_ss)
        for key, dist in spec.draws.items():
            if dist.same_as is None:
                out[key][j] = dist.sample(rng)
        seeds[j] = int(seed_ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
    for key, dist in spec.draws.items():
        if dist.same_as is not None:
            out[key] = out[f"parameters.{dist.same_as}"].copy()
    return out, seeds


def _plant_rows(spec: SweepSpec, model: Any, draws: Mapping[str, np.ndarray], n: int
                ) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """Per-robot parameter rows (None: the base plant) and the effective varied values."""
    from twipkit.sim.disturbances import varied_params

    var = spec.base.variation
    keys = [k for k in draws if k.startswith("parameters.")]
    if not keys and not var:
        return None, {}
    base = model.param_vector()
    index = {name: i for i, name in enumerate(PARAM_NAMES)}

    def column(key: str, default: Any) -> Any:
        full = f"parameters.{key}"
        if full not in draws:
            return default
        values = draws[full]
        nominal = ~np.isfinite(values)
        return np.where(nominal, default if default is not None else np.nan, values)

    mass = column("body_mass", var.get("mass_scale", 1.0))
    if "parameters.body_mass" in draws and not spec.draws["parameters.body_mass"].scale:
        # an absolute mass, applied as the factor a scenario's [variation] would use
        raw = draws["parameters.body_mass"]
        mass = np.where(np.isfinite(raw), raw / base[index["body_mass"]],
                        var.get("mass_scale", 1.0))
    inertia = column("inertia", var.get("inertia_scale", 1.0))
    slope = column("slope", var.get("slope"))
    if slope is not None and np.isnan(slope).any():
        slope = np.where(np.isnan(slope), base[index["slope"]], slope)
    rows = varied_params(base, mass_scale=mass, inertia_scale=inertia, slope=slope,
                         batch=n)
    effective = {}
    for key in keys:
        name = key.split(".", 1)[1]
        if name in ("body_mass", "inertia", "slope"):
            continue
        values = draws[key]
        j = index[name]
        new = base[j] * values if spec.draws[key].scale else values
        rows[:, j] = np.where(np.isfinite(values), new, rows[:, j])
    for key in keys:
        name = key.split(".", 1)[1]
        targets = ("inertia_pitch", "inertia_yaw", "inertia_roll") if name == "inertia" \
            else (name,)
        for t in targets:
            effective[f"plant.{t}"] = rows[:, index[t]].copy()
    return rows, effective


# =========================================================================== sensors
def _build_sensors(scenario: Scenario, draws: Mapping[str, np.ndarray], seeds: np.ndarray,
                   spec: SweepSpec) -> list[Any]:
    """The base scenario's sensors for a batch of runs, every run with its own streams.

    Run j's sensor k draws from ``SeedSequence(seeds[j]).spawn(4)[k]`` (or the base
    scenario's own ``seed`` for that sensor), consumed as a one-robot run does
    (twipkit.sim.sensors, "Random streams"): exactly the streams of the one-robot scenario
    with ``seed = seeds[j]``, whatever batch the run shares. Sampled noise settings are
    given per robot.
    """
    from twipkit.sim.sensors import Accelerometer, Gyro, TiltSensor, WheelEncoders

    classes: dict[str, Callable[..., Any]] = {
        "accelerometer": Accelerometer, "gyro": Gyro, "tilt": TiltSensor,
        "encoders": WheelEncoders}
    out = []
    for k, name in enumerate(SENSOR_NAMES):
        if name not in scenario.sensors:
            continue
        settings = dict(scenario.sensors[name])
        settings.setdefault("rate_hz", None)
        if name != "encoders":
            for key in _SENSOR_KEYS[name]:
                full = f"sensors.{name}.{key}"
                if full in draws:
                    values = draws[full]
                    if spec.draws[full].scale:
                        values = settings[key] * values
                    settings[key] = np.where(np.isfinite(values), values,
                                             settings.get(key, 0.0))
            own = settings.get("seed")
            settings["seed"] = ([own] * len(seeds) if own is not None else
                                [np.random.SeedSequence(int(s), spawn_key=(k,)) for s in seeds])
        try:
            out.append(classes[name](**settings))
        except ConfigError as exc:
            raise ConfigError(f"{scenario.source}: [sensors.{name}]: {exc}") from None
    return out


# =========================================================================== simulating
_local = threading.local()   # per worker thread: models and controllers (they hold state)


def _model(scenario: Scenario) -> Any:
    from twipkit.sim.scenario import build_model

    cache = _local.__dict__.setdefault("models", {})
    key = json.dumps(_jsonable(scenario.robot), sort_keys=True)
    if key not in cache:
        cache[key] = build_model(scenario)
    return cache[key]


def _controller(scenario: Scenario, model: Any) -> Any:
    from twipkit.control.factory import build_controller

    cache = _local.__dict__.setdefault("controllers", {})
    key = json.dumps(_jsonable([scenario.robot, scenario.controller]), sort_keys=True)
    if key not in cache:
        config = {**scenario.controller["options"], "kind": scenario.controller["kind"]}
        try:
            cache[key] = build_controller(model, config, scenario.dt)
        except (ConfigError, DesignError, ParameterError) as exc:
            raise type(exc)(f"{scenario.source}: [controller] kind = {config['kind']!r}: "
                            f"{exc}") from None
    return cache[key]


def _estimator(scenario: Scenario, model: Any, sensors: Sequence[Any]) -> Any:
    from twipkit.control.factory import build_estimator

    if scenario.estimator["kind"] == "none":
        return None
    config = {**scenario.estimator["options"], "kind": scenario.estimator["kind"]}
    keys = tuple(k for s in sensors for k in s.keys)
    return build_estimator(model, config, scenario.dt, keys)


def _disturbances(spec: SweepSpec, scenario: Scenario, model: Any,
                  draws: Mapping[str, np.ndarray]) -> list[Any]:
    from twipkit.sim.disturbances import force_impulse, force_pulse, force_step
    from twipkit.sim.scenario import build_disturbances

    out = build_disturbances(scenario, model)
    com = getattr(getattr(model, "params", None), "com_height", None)
    for i, dist in enumerate(spec.disturbances):
        def magnitude(key: str, dist: dict = dist, i: int = i) -> Any:
            full = f"disturbance.{i}.{key}"
            return draws[full] if full in draws else dist[key]

        drawn = [draws[k] for k in (f"disturbance.{i}.force", f"disturbance.{i}.impulse")
                 if k in draws]
        if drawn and np.isnan(drawn[0]).all():
            continue    # nominal runs: the base scenario's disturbances only
        common = {"start": dist["start"], "on": dist["on"], "height": dist.get("height"),
                  "com_height": com}
        if dist["kind"] == "step":
            out.append(force_step(force=magnitude("force"), **common))
        elif dist["kind"] == "pulse":
            out.append(force_pulse(force=magnitude("force"), duration=dist["duration"],
                                   **common))
        else:
            out.append(force_impulse(impulse=magnitude("impulse"), duration=dist["duration"],
                                     **common))
    return out


def _metric_columns() -> list[str]:
    return ["end_time", "fall_time", "command_peak", "command_rms"] + [
        f"{s}.{m}" for s in ("phi", "v", "psi") for m in METRIC_NAMES]


def _simulate(spec: SweepSpec, runs: np.ndarray, *, x0_grid: np.ndarray | None = None,
              duration: float | None = None, metrics: bool = True,
              keep: list[Any] | None = None) -> dict[str, Any]:
    """Simulate ``runs`` (sampling indices; -1 nominal) under every controller.

    Rows are run-major: row ``j * C + c`` is item j under controller c. With ``keep`` (a
    list) each batch's ``(controller name, item indices, SimResult)`` is appended to it.
    """
    from twipkit.analysis.metrics import STEP_SIGNALS, simulation_metrics
    from twipkit.sim.engine import simulate
    from twipkit.sim.scenario import build_actuator, reference_function
    from twipkit.sim.sensors import SensorSuite

    n = len(runs)
    draws, seeds = sample_runs(spec, runs)
    n_ctrl = len(spec.controllers)
    metric_cols = _metric_columns() if metrics else ["end_time", "fall_time"]
    per_ctrl: list[dict[str, Any]] = []
    effective: dict[str, np.ndarray] = {}
    for c in spec.controllers:
        scenario: Scenario = c["scenario"]
        if duration is not None:
            scenario = replace(scenario, duration=duration)
        model = _model(scenario)
        controller = _controller(scenario, model)
        rows, effective = _plant_rows(spec, model, draws, n)
        x0 = np.tile(scenario.initial, (n, 1))
        for k, name in enumerate(STATE_NAMES):
            values = draws.get(f"initial.{name}")
            if values is not None:
                x0[:, k] = np.where(np.isfinite(values), values, x0[:, k])
        if x0_grid is not None:
            x0[:, _PI] = x0_grid[:, 0]
            x0[:, _PD] = x0_grid[:, 1]
        delay = np.full(n, scenario.delay_ticks, dtype=np.int64)
        if "timing.delay_ticks" in draws:
            d = draws["timing.delay_ticks"]
            delay = np.where(np.isfinite(d), d, scenario.delay_ticks).astype(np.int64)
        status = np.empty(n, dtype=object)
        cols = {k: np.full(n, np.nan) for k in metric_cols}
        for value in np.unique(delay):
            idx = np.flatnonzero(delay == value)
            sub = {k: v[idx] for k, v in draws.items()}
            sensors = _build_sensors(scenario, sub, seeds[idx], spec)
            result = simulate(
                model, controller, duration=scenario.duration, x0=x0[idx],
                reference=reference_function(scenario), substeps=scenario.substeps,
                delay_ticks=int(value), actuator=build_actuator(scenario, model),
                sensors=SensorSuite(sensors) if sensors else None,
                estimator=_estimator(scenario, model, sensors),
                disturbances=_disturbances(spec, scenario, model, sub),
                params=None if rows is None else rows[idx],
                fall_limit=scenario.fall_limit, record_every=scenario.record_every)
            if keep is not None:
                keep.append((c["name"], idx, result))
            for j, row in enumerate(idx):
                status[row] = result.status[j]
                end = float(result.end_time[j])
                cols["end_time"][row] = end
                cols["fall_time"][row] = np.nan if result.status[j] == "ok" else end
                if not metrics:
                    continue
                m = simulation_metrics(result, robot=j)
                for key in ("command_peak", "command_rms"):
                    cols[key][row] = np.nan if m[key] is None else m[key]
                for sig in STEP_SIGNALS:
                    step = m["steps"][sig]
                    for name in METRIC_NAMES:
                        value_ = step.get(name)
                        cols[f"{sig}.{name}"][row] = np.nan if value_ is None else value_
        per_ctrl.append({"status": status, **cols})

    order = np.arange(n).repeat(n_ctrl)
    ctrl_index = np.tile(np.arange(n_ctrl), n)
    out: dict[str, Any] = {
        "controller": [spec.controllers[c]["name"] for c in ctrl_index],
        "run_seed": seeds[order]}
    for key in draws:
        out[f"draw.{key}"] = draws[key][order]
    for key, values in effective.items():
        out[key] = values[order]
    out["status"] = [per_ctrl[c]["status"][j] for j, c in zip(order, ctrl_index)]
    for key in metric_cols:
        stacked = np.stack([p[key] for p in per_ctrl], axis=1)   # (n, C)
        out[key] = stacked.reshape(-1)
    return out


def simulate_run(spec: SweepSpec, run: int, controller: str) -> Any:
    """Simulate one run of a sweep again, with its whole trajectory.

    The run is computed as in the sweep (the same draws, noise streams and batched
    arithmetic), so its status, end time and metrics are the sweep table's.

    Parameters
    ----------
    spec : SweepSpec
    run : int
        Run index, 0 <= run < spec.runs.
    controller : str
        Controller name.

    Returns
    -------
    SimResult
        A batch of one robot.
    """
    if controller not in spec.controller_names:
        raise ConfigError(f"unknown controller {controller!r}; expected one of "
                          f"{', '.join(spec.controller_names)}")
    if not 0 <= run < spec.runs:
        raise ConfigError(f"run must be in 0..{spec.runs - 1}; got {run}")
    keep: list[Any] = []
    _simulate(spec, np.array([run]), metrics=False, keep=keep)
    return next(r for name, _, r in keep if name == controller).robot(0)


def compute_chunk(spec: SweepSpec, part: str, first: int, end: int) -> dict[str, Any]:
    """The rows of items ``first <= i < end`` of ``part`` (``"runs"`` or ``"roa"``).

    Pure: the result depends on the spec and the item indices only (module docstring), so
    it can run in any process or on any dask worker. Returns plain columns (lists and numpy
    arrays), row-major in (item, controller).
    """
    items = np.arange(first, end)
    if part == "runs":
        cols = _simulate(spec, items)
        cols = {"run": items.repeat(len(spec.controllers)), **cols}
        return cols
    roa = spec.roa
    if roa is None:
        raise ConfigError(f"{spec.source}: the sweep has no [roa] table")
    n_dot = roa.phi_dot.size
    cell, sample = np.divmod(items, roa.samples)
    i_phi, i_dot = np.divmod(cell, n_dot)
    grid = np.column_stack([roa.phi[i_phi], roa.phi_dot[i_dot]])
    runs = sample if roa.plants == "sampled" else np.full(items.size, -1)
    cols = _simulate(spec, runs, x0_grid=grid, duration=roa.duration, metrics=False)
    c = len(spec.controllers)
    return {"item": items.repeat(c), "cell": cell.repeat(c), "i_phi": i_phi.repeat(c),
            "i_phi_dot": i_dot.repeat(c), "phi0": grid[:, 0].repeat(c),
            "phi_dot0": grid[:, 1].repeat(c), "sample": sample.repeat(c),
            "controller": cols["controller"], "status": cols["status"],
            "end_time": cols["end_time"], "fall_time": cols["fall_time"]}


# =========================================================================== chunk files
def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ConfigError("sweeps write Parquet chunks and need pyarrow: pip install "
                          "'twipkit[sweep]'") from None
    return pa, pq


def _write_chunk(folder: Path, part: str, first: int, end: int, cols: Mapping[str, Any],
                 digest: str) -> Path:
    pa, pq = _pyarrow()
    table = pa.table(dict(cols))
    meta = {b"twipkit.sweep_hash": digest.encode(), b"twipkit.first": str(first).encode(),
            b"twipkit.end": str(end).encode()}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
    prefix = "runs" if part == "runs" else "items"
    path = folder / f"{prefix}-{first:07d}-{end:07d}.parquet"
    tmp = folder / f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, path)      # atomic: a chunk is whole or absent
    return path


def _finished(folder: Path, digest: str, total: int, rows_per_item: int
              ) -> tuple[list[tuple[int, int, Path]], int]:
    """Finished chunk files that match ``digest``: (first, end, path) and the number of
    unreadable ones (to be recomputed)."""
    _pa, pq = _pyarrow()
    done, broken = [], 0
    if not folder.is_dir():
        return done, broken
    for path in sorted(folder.iterdir()):
        match = _CHUNK_RE.match(path.name)
        if path.name.endswith(".tmp"):
            path.unlink(missing_ok=True)     # left by a kill mid-write
            continue
        if not match:
            continue
        first, end = int(match.group(2)), int(match.group(3))
        try:
            meta = pq.read_metadata(path)
            stored = (meta.metadata or {}).get(b"twipkit.sweep_hash", b"").decode()
            rows = meta.num_rows
        except Exception:   # any unreadable file is simply not finished
            broken += 1
            path.unlink(missing_ok=True)
            continue
        if stored != digest:
            raise ConfigError(f"{path} belongs to another sweep (hash {stored[:12]}, this "
                              f"one {digest[:12]}): resume needs the same sweep file; use "
                              "another --out or remove the folder")
        if rows != (end - first) * rows_per_item:
            broken += 1
            path.unlink(missing_ok=True)
            continue
        done.append((first, end, path))
    return done, broken


def _todo(done: Sequence[tuple[int, int, Path]], total: int, chunk: int
          ) -> list[tuple[int, int]]:
    covered = np.zeros(total, dtype=bool)
    for first, end, _ in done:
        covered[first:min(end, total)] = True
    out = []
    i = 0
    while i < total:
        if covered[i]:
            i += 1
            continue
        j = i
        while j < total and not covered[j] and j - i < chunk:
            j += 1
        out.append((i, j))
        i = j
    return out


def _read(folder: Path, digest: str, total: int, key: str, names: Sequence[str]) -> Any:
    pa, pq = _pyarrow()
    files = sorted(p for p in folder.glob("*.parquet") if _CHUNK_RE.match(p.name))
    tables = []
    for path in files:
        table = pq.read_table(path)
        if (table.schema.metadata or {}).get(b"twipkit.sweep_hash", b"").decode() != digest:
            raise ConfigError(f"{path} belongs to another sweep")
        tables.append(table.replace_schema_metadata(None))
    if not tables:
        raise ConfigError(f"{folder}: no finished chunks")
    table = pa.concat_tables(tables)
    import pyarrow.compute as pc

    table = table.filter(pc.less(table[key], total))
    order = {n: i for i, n in enumerate(names)}
    ctrl = np.array([order[c] for c in table["controller"].to_pylist()])
    items = table[key].to_numpy()
    index = np.lexsort((ctrl, items))
    table = table.take(pa.array(index))
    # drop duplicates (overlapping chunks): keep the first row of each (item, controller)
    pairs = items[index] * len(names) + ctrl[index]
    keep = np.concatenate([[True], pairs[1:] != pairs[:-1]]) if len(pairs) else pairs
    return table.filter(pa.array(keep))


def load_results(out_dir: str | Path, spec: SweepSpec | None = None) -> Any:
    """The Monte Carlo table of a sweep folder, one row per (run, controller), sorted.

    Parameters
    ----------
    out_dir : path
        The sweep's folder.
    spec : SweepSpec, optional
        Check the chunks against it (default: the folder's spec.json).

    Returns
    -------
    pyarrow.Table
    """
    out = Path(out_dir)
    digest, total, names = _folder_identity(out, spec)
    return _read(out / "chunks", digest, total, "run", names)


def load_roa_results(out_dir: str | Path, spec: SweepSpec | None = None) -> Any:
    """The region-of-attraction table of a sweep folder (pyarrow.Table), sorted."""
    out = Path(out_dir)
    info = json.loads((out / "spec.json").read_text()) if spec is None else None
    digest = spec.roa_hash if spec is not None else info["roa_hash"]
    total = spec.roa.items if spec is not None else info["spec"]["roa_items"]
    names = spec.controller_names if spec is not None else tuple(
        c["name"] for c in info["spec"]["controllers"])
    return _read(out / "roa", digest, total, "item", names)


def _folder_identity(out: Path, spec: SweepSpec | None) -> tuple[str, int, tuple[str, ...]]:
    if spec is not None:
        return spec.hash, spec.runs, spec.controller_names
    info_path = out / "spec.json"
    if not info_path.is_file():
        raise ConfigError(f"{out} is not a sweep folder (no spec.json)")
    info = json.loads(info_path.read_text(encoding="utf-8"))
    return (info["hash"], info["spec"]["runs"],
            tuple(c["name"] for c in info["spec"]["controllers"]))


# =========================================================================== statistics
def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95 % by default).

    ``(p + z^2/2n -/+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = k/n``
    (Wilson 1927; Agresti & Coull 1998): unlike the normal approximation it stays inside
    [0, 1] and is sensible at 0 or n successes.

    Parameters
    ----------
    successes : int
        k, 0 <= k <= n.
    n : int
        Trials, > 0.
    z : float
        Normal quantile (1.96 for 95 %).
    """
    if n <= 0 or not 0 <= successes <= n:
        raise ConfigError(f"wilson_interval needs 0 <= successes <= n and n > 0; got "
                          f"{successes} of {n}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # at k = 0 (k = n) the lower (upper) bound is exactly 0 (1); rounding would miss it
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def _quantiles(values: np.ndarray) -> dict[str, Any]:
    finite = values[np.isfinite(values)]
    out: dict[str, Any] = {"n": int(finite.size)}
    if finite.size:
        qs = np.quantile(finite, QUANTILES)
        out["mean"] = float(finite.mean())
        out["quantiles"] = {f"{q:g}": float(v) for q, v in zip(QUANTILES, qs)}
    return out


def _summarise(spec: SweepSpec, table: Any) -> dict[str, Any]:
    cols = {name: table[name].to_numpy() for name in _metric_columns()}
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    status = np.asarray(table["status"].to_pylist(), dtype=object)
    out: dict[str, Any] = {}
    for name in spec.controller_names:
        sel = ctrl == name
        n = int(sel.sum())
        ok = sel & (status == "ok")
        k = int(ok.sum())
        lo, hi = wilson_interval(k, n)
        metrics = {key: _quantiles(np.asarray(cols[key], float)[ok])
                   for key in _metric_columns() if key not in ("fall_time", "end_time")}
        metrics["fall_time"] = _quantiles(np.asarray(cols["fall_time"], float)[sel & ~ok])
        out[name] = {"runs": n, "balanced": k, "success_rate": k / n if n else None,
                     "ci95": [lo, hi], "ci_method": "Wilson score, 95 %",
                     "status": {s: int((sel & (status == s)).sum())
                                for s in ("ok", "fallen", "diverged")},
                     "metrics": metrics}
    return out


def _worst(spec: SweepSpec, table: Any, name: str) -> list[int]:
    """Row indices of controller ``name``'s worst runs: falls first (earliest first), then
    the largest ``worst_metric`` (NaN counts as worst)."""
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    rows = np.flatnonzero(ctrl == name)
    status = np.asarray(table["status"].to_pylist(), dtype=object)[rows]
    end = table["end_time"].to_numpy()[rows]
    metric = table[spec.worst_metric].to_numpy()[rows].astype(float)
    metric = np.where(np.isnan(metric), np.inf, metric)
    ok = status == "ok"
    # lexsort: last key primary -> ok last; fallen by end time; ok by -metric
    key2 = np.where(ok, -metric, end)
    order = np.lexsort((table["run"].to_numpy()[rows], key2, ok))
    return rows[order[:spec.worst_cases]].tolist()


# =========================================================================== worst cases
def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)    # round-trips exactly; inf and nan are TOML too
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}"
                                for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ConfigError(f"cannot write {value!r} to TOML")  # pragma: no cover


def to_toml(document: Mapping[str, Any], header: str = "") -> str:
    """A TOML text for a scenario-like document (tables, arrays of tables, values)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for key, value in document.items():
        if not isinstance(value, dict) and not (
                isinstance(value, list) and value and all(isinstance(v, dict) for v in value)):
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")

    def table(path: str, data: Mapping[str, Any]) -> None:
        scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
        lines.append(f"\n[{path}]")
        for k, v in scalars.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in data.items():
            if isinstance(v, dict):
                table(f"{path}.{_toml_key(k)}", v)

    for key, value in document.items():
        if isinstance(value, dict):
            table(_toml_key(key), value)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for item in value:
                lines.append(f"\n[[{_toml_key(key)}]]")
                for k, v in item.items():
                    lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _not_exact(spec: SweepSpec) -> list[str]:
    return [k for k in spec.draws if k.startswith("parameters.")
            and not _PARAMETERS[k.split(".", 1)[1]][3]]


def _worst_case_document(spec: SweepSpec, row: Mapping[str, Any], folder: Path
                         ) -> tuple[dict[str, Any], list[str]]:
    """The scenario document that re-runs one sweep row, and the draws it cannot express."""
    c = next(c for c in spec.controllers if c["name"] == row["controller"])
    doc = copy.deepcopy(spec.base_data)
    run = int(row["run"])
    sc = doc["scenario"]
    sc["name"] = f"{spec.name}-{c['name']}-run{run}"
    sc["description"] = (f"sweep {spec.name!r} run {run} under {c['name']}: {row['status']} "
                         f"(end {row['end_time']:.6g} s)")
    sc["seed"] = int(row["run_seed"])
    sc.update(spec.overrides)
    draws = {k[5:]: float(row[k]) for k in row if k.startswith("draw.")}
    if "timing.delay_ticks" in draws:
        sc["delay_ticks"] = int(draws["timing.delay_ticks"])
    doc["controller"] = copy.deepcopy(c["table"])
    robot = doc["robot"]
    if "file" in robot:
        target = (spec.base_dir / robot["file"]).resolve()
        try:
            robot["file"] = os.path.relpath(target, folder.resolve())
        except ValueError:   # another drive
            robot["file"] = str(target)
    var = {k: v for k, v in doc.get("variation", {}).items()}
    design = _design_params(spec.base)
    if "parameters.body_mass" in draws:
        d = spec.draws["parameters.body_mass"]
        var["mass_scale"] = (draws["parameters.body_mass"] if d.scale else
                             draws["parameters.body_mass"] / design.body_mass)
    if "parameters.inertia" in draws:
        var["inertia_scale"] = draws["parameters.inertia"]
    if "parameters.slope" in draws:
        var["slope"] = draws["parameters.slope"]
    if var:
        doc["variation"] = var
    for key, value in draws.items():
        if key.startswith("sensors."):
            _, sensor, setting = key.split(".")
            base = spec.base.sensors[sensor].get(setting)
            doc["sensors"][sensor][setting] = base * value if spec.draws[key].scale else value
        elif key.startswith("initial."):
            doc.setdefault("initial", {})[key.split(".", 1)[1]] = value
    extra = []
    for i, dist in enumerate(spec.disturbances):
        table = {k: v for k, v in dist.items() if v is not None}
        for key in ("force", "impulse"):
            if f"disturbance.{i}.{key}" in draws:
                table[key] = draws[f"disturbance.{i}.{key}"]
        if table.get("height") is None:
            table.pop("height", None)
        extra.append(table)
    if extra:
        doc["disturbance"] = list(doc.get("disturbance", [])) + extra
    return doc, _not_exact(spec)


def _write_worst_cases(spec: SweepSpec, table: Any, out: Path) -> dict[str, list[dict]]:
    folder = out / "worst_cases"
    tmp = out / ".worst_cases.tmp"
    import shutil

    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    listing: dict[str, list[dict]] = {}
    for name in spec.controller_names:
        listing[name] = []
        for rank, r in enumerate(_worst(spec, table, name), start=1):
            row = {k: table[k][r].as_py() for k in table.column_names}
            doc, missing = _worst_case_document(spec, row, folder)
            stem = f"{name}-{rank:02d}-run{int(row['run']):07d}"
            header = (f"Worst case {rank} of controller {name!r} in sweep {spec.name!r}: run "
                      f"{row['run']}, {row['status']} at {row['end_time']:.6g} s.\n"
                      f"Reproduce: twip simulate {stem}.toml --out DIR")
            if missing:
                header += ("\nNOT an exact re-run: the sweep also varies "
                           f"{', '.join(m.split('.', 1)[1] for m in missing)}, which a "
                           "scenario's\n[variation] cannot express yet; the sampled values: "
                           + ", ".join(f"{m.split('.', 1)[1]} = {row['draw.' + m]!r}"
                                       for m in missing))
            (tmp / f"{stem}.toml").write_text(to_toml(doc, header), encoding="utf-8")
            listing[name].append({"rank": rank, "run": int(row["run"]),
                                  "file": f"worst_cases/{stem}.toml",
                                  "status": row["status"], "end_time": row["end_time"],
                                  spec.worst_metric: row[spec.worst_metric],
                                  "exact_rerun": not missing})
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)
    return listing


# =========================================================================== the driver
@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir : Path
    summary : dict
        The content of ``summary.json``.
    computed, reused : int
        Chunks computed in this call and finished chunks found and kept.
    wall_time : float
        s, this call.
    """

    out_dir: Path
    summary: dict[str, Any]
    computed: int
    reused: int
    wall_time: float


def _jsonable(value: Any) -> Any:
    from twipkit.sim.output import _jsonable as impl

    return impl(value)


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


@contextlib.contextmanager
def dask_client(*, workers: int | None = None, scheduler: str | None = None
                ) -> Iterator[Any]:
    """A ``distributed.Client``: a local cluster of ``workers`` processes (one thread each)
    or the existing scheduler at ``scheduler`` (``tcp://host:8786``)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("--workers/--scheduler need dask.distributed: pip install "
                          "'twipkit[sweep]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise ConfigError(f"--scheduler: cannot reach {scheduler!r} ({exc})") from None
        with client:
            yield client
        return
    if workers is None or workers < 1:
        raise ConfigError(f"--workers must be a positive integer; got {workers!r}")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


def run_sweep(spec: SweepSpec | str | Path, out_dir: str | Path, *,
              progress: Progress | None = None, client: Any = None,
              monte_carlo: bool = True, roa: bool = True, plots: bool = True
              ) -> SweepOutcome:
    """Run (or resume) a sweep into ``out_dir``: chunks, summary, worst cases, plots.

    Finished chunks in ``out_dir`` whose hash matches the spec are kept; only the missing
    runs are computed (module docstring), so an interrupted sweep re-run with the same file
    continues where it stopped and the result is the same however it was split.

    Parameters
    ----------
    spec : SweepSpec or path
        From :func:`load_sweep`, or a sweep file.
    out_dir : path
        Result folder (created; a folder of another sweep is refused).
    progress : callable ``(items_done, items_total) -> None``, optional
        Called after each chunk (items: runs plus region-of-attraction points).
    client : distributed.Client, optional
        Run the chunks as dask tasks (:func:`dask_client`); results come back to this
        process, which writes them, so workers need no shared file system.
    monte_carlo, roa : bool
        Which parts to run (the region of attraction only if the spec has [roa]).
    plots : bool
        Write the PNG plots.

    Returns
    -------
    SweepOutcome
    """
    start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output folder {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    _pyarrow()
    info_path = out / "spec.json"
    if info_path.is_file():
        old = json.loads(info_path.read_text(encoding="utf-8")).get("hash")
        if old != spec.hash:
            raise ConfigError(f"{out} holds another sweep (hash {str(old)[:12]}, this one "
                              f"{spec.hash[:12]}): resume needs the same sweep file; use "
                              "another --out or remove the folder")
    info = {"hash": spec.hash, "roa_hash": spec.roa_hash,
            "spec": {**spec.to_dict(), "roa_items": spec.roa.items if spec.roa else 0},
            "resolved": spec.describe()}
    _write_json(info_path, info)

    parts: list[tuple[str, Path, str, int]] = []
    if monte_carlo:
        parts.append(("runs", out / "chunks", spec.hash, spec.runs))
    if roa and spec.roa is not None:
        parts.append(("roa", out / "roa", spec.roa_hash, spec.roa.items))
    n_ctrl = len(spec.controllers)
    tasks: list[tuple[str, Path, str, int, int]] = []
    reused = done_items = total_items = 0
    for part, folder, digest, total in parts:
        folder.mkdir(exist_ok=True)
        finished, _broken = _finished(folder, digest, total, n_ctrl)
        reused += len(finished)
        total_items += total
        todo = _todo(finished, total, spec.chunk_size)
        done_items += total - sum(b - a for a, b in todo)
        tasks += [(part, folder, digest, a, b) for a, b in todo]
    if progress is not None:
        progress(done_items, total_items)

    def finish(task: tuple[str, Path, str, int, int], cols: Mapping[str, Any]) -> None:
        nonlocal done_items
        part, folder, digest, a, b = task
        _write_chunk(folder, part, a, b, cols, digest)
        done_items += b - a
        if progress is not None:
            progress(done_items, total_items)

    if client is None:
        for task in tasks:
            finish(task, compute_chunk(spec, task[0], task[3], task[4]))
    else:
        from distributed import as_completed

        futures = {client.submit(compute_chunk, spec, t[0], t[3], t[4], pure=False): t
                   for t in tasks}
        try:
            for future in as_completed(futures):
                finish(futures[future], future.result())
        finally:
            for future in futures:
                future.cancel()

    summary: dict[str, Any] = {"name": spec.name, "description": spec.description,
                               "source": spec.source, "hash": spec.hash, "runs": spec.runs,
                               "seed": spec.seed, "controllers": list(spec.controller_names),
                               "draws": {k: d.to_dict() for k, d in spec.draws.items()}}
    table = roa_table = None
    if monte_carlo:
        table = load_results(out, spec)
        summary["results"] = _summarise(spec, table)
        listing = _write_worst_cases(spec, table, out)
        for name, cases in listing.items():
            summary["results"][name]["worst_cases"] = cases
    if roa and spec.roa is not None:
        roa_table = load_roa_results(out, spec)
        summary["roa"] = _roa_summary(spec, roa_table)
    summary["chunks"] = {"computed": len(tasks), "reused": reused}
    wall = time.perf_counter() - start
    summary["wall_time_s"] = wall
    if plots:
        from twipkit.report.sweep_plots import save_sweep_plots

        summary["plots"] = [p.name for p in save_sweep_plots(summary, table, out)]
    _write_json(out / "summary.json", summary)
    return SweepOutcome(out_dir=out, summary=summary, computed=len(tasks), reused=reused,
                        wall_time=wall)


def _roa_summary(spec: SweepSpec, table: Any) -> dict[str, Any]:
    roa = spec.roa
    assert roa is not None
    shape = (roa.phi.size, roa.phi_dot.size)
    ctrl = np.asarray(table["controller"].to_pylist(), dtype=object)
    ok = np.asarray(table["status"].to_pylist(), dtype=object) == "ok"
    cell = table["cell"].to_numpy()
    end = table["end_time"].to_numpy()
    out: dict[str, Any] = {**roa.to_dict(), "controllers": {}}
    for name in spec.controller_names:
        sel = ctrl == name
        frac = np.bincount(cell[sel], weights=ok[sel], minlength=shape[0] * shape[1])
        frac = frac / roa.samples
        mean_end = np.bincount(cell[sel], weights=end[sel], minlength=frac.size) / roa.samples
        out["controllers"][name] = {
            "balanced_fraction": frac.reshape(shape).tolist(),
            "mean_end_time": mean_end.reshape(shape).tolist(),
            "grid_balanced": float(frac.mean())}
    return out


def _fmt_rate(result: Mapping[str, Any]) -> str:
    """``"97.3 % (95 % CI 96.9-97.6 %), 9730/10000 balanced"``."""
    lo, hi = result["ci95"]
    return (f"{100 * result['success_rate']:.2f} % (95 % CI {100 * lo:.2f}-{100 * hi:.2f} %),"
            f" {result['balanced']}/{result['runs']} balanced")


def summary_lines(summary: Mapping[str, Any]) -> list[str]:
    """One line per controller: success rate and interval; ROA coverage if present."""
    lines = []
    for name, result in summary.get("results", {}).items():
        lines.append(f"{name}: success {_fmt_rate(result)}")
    for name, grid in summary.get("roa", {}).get("controllers", {}).items():
        lines.append(f"{name}: region of attraction, {100 * grid['grid_balanced']:.1f} % of "
                     "the (phi_0, phi_dot_0) grid balanced")
    return lines

