"""Sampling a sweep's runs and simulating them through the one assembly.

Randomness: run ``i`` draws from ``SeedSequence(seed).spawn(runs)[i]`` (built directly as
``SeedSequence(seed, spawn_key=(i,))``): its first child samples the distributions (one draw
per key, keys in sorted order), its second gives the run's scenario seed, which keys the
sensors' streams exactly as in a one-robot scenario with that seed. A [grid] key takes
grid point ``i mod points``. Nothing depends on chunk order or size, on the number of
workers, or on which controller runs; every controller sees the same plants and noise.

A batch of runs is a :class:`~twipkit.sim.scenario.Scenario` -- the base scenario with a
[variation] of one value per run, per-run noise seeds, initial states, sensor settings and
disturbance magnitudes -- assembled by :func:`twipkit.config.assembly.assemble`, so the
one-robot scenario written for a worst case is the same computation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import STATE_INDEX, STATE_NAMES
from twipkit.params import PARAM_NAMES
from twipkit.sim.scenario import SENSOR_NAMES, Scenario

__all__ = [
    "METRIC_COLUMNS",
    "batch_scenario",
    "compute_chunk",
    "metric_columns",
    "run_seed_sequence",
    "sample_runs",
    "simulate_run",
    "simulate_runs",
]

_PI = STATE_INDEX["phi"]
_PD = STATE_INDEX["phi_dot"]
_SENSOR_KEYS = {"accelerometer": ("noise_std", "noise_density"),
                "gyro": ("noise_std", "noise_density"), "tilt": ("resolution",)}


def metric_columns() -> list[str]:
    """The metric columns of a run's row."""
    from twipkit.config.sweep import METRIC_NAMES

    return ["end_time", "fall_time", "command_peak", "command_rms"] + [
        f"{s}.{m}" for s in ("phi", "v", "psi") for m in METRIC_NAMES]


METRIC_COLUMNS = tuple(metric_columns())


def run_seed_sequence(seed: int, run: int) -> np.random.SeedSequence:
    """Run ``run``'s root: the same as ``SeedSequence(seed).spawn(run + 1)[run]``."""
    return np.random.SeedSequence(seed, spawn_key=(run,))


def sample_runs(spec: Any, runs: Sequence[int]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The draws (and grid values) of the given runs (``-1``: the nominal run, no draws).

    Returns
    -------
    draws : dict of str to numpy.ndarray (n,)
        Per draw key and grid key; NaN for a nominal run.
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
    if spec.grid is not None:
        runs_arr = np.asarray(runs)
        values = spec.grid.point(np.where(runs_arr < 0, 0, runs_arr))
        for key, v in values.items():
            out[key] = np.where(runs_arr < 0, np.nan, v.astype(float))
    return out, seeds


def _design_vector(scenario: Scenario) -> np.ndarray | None:
    from twipkit.config.assembly import _cached, build_model

    model = _cached("models", scenario.robot, lambda: build_model(scenario))
    return None if getattr(model, "params", None) is None else model.param_vector()


def _variation(spec: Any, scenario: Scenario, draws: Mapping[str, np.ndarray], n: int
               ) -> dict[str, Any]:
    """The batch's [variation]: the base scenario's, then the draws and grid values, one
    value per run (NaN draws: the nominal run keeps the base value)."""
    base = _design_vector(scenario)
    var: dict[str, Any] = {k: v for k, v in scenario.variation.items() if k != "robots"}
    if "slope" in var:                       # one spelling of the slope
        var["ground.slope"] = var.pop("slope")
    index = {name: i for i, name in enumerate(PARAM_NAMES)}

    def keep(values: np.ndarray, default: Any) -> np.ndarray:
        default = np.broadcast_to(np.asarray(default, dtype=float), values.shape)
        return np.where(np.isfinite(values), values, default)

    if "parameters.body_mass" in draws:      # legacy: a factor on the mass alone
        raw = draws["parameters.body_mass"]
        factor = raw if spec.draws["parameters.body_mass"].scale else \
            raw / base[index["body_mass"]]
        var["mass_scale"] = keep(factor, var.get("mass_scale", 1.0))
    if "parameters.inertia" in draws:
        var["inertia_scale"] = keep(draws["parameters.inertia"], var.get("inertia_scale", 1.0))
    for key, values in draws.items():
        if not key.startswith("parameters.") or key in ("parameters.body_mass",
                                                         "parameters.inertia"):
            continue
        full = key.split(".", 1)[1]
        from twipkit.config.scenario import VARIABLE_KEYS

        j = index[VARIABLE_KEYS[full]]
        dist = spec.draws.get(key)
        values = base[j] * values if dist is not None and dist.scale else values
        var[full] = keep(values, var.get(full, base[j]))
    var = {k: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for k, v in var.items()}
    var["robots"] = n
    return var


def _sensors(spec: Any, scenario: Scenario, draws: Mapping[str, np.ndarray], n: int
             ) -> dict[str, dict[str, Any]]:
    """The base scenario's sensors with the drawn settings (one per run); a sensor's own
    ``seed`` becomes one stream per run (each run its own copy, as its one-robot file)."""
    out = {}
    for name in SENSOR_NAMES:
        if name not in scenario.sensors:
            continue
        settings = dict(scenario.sensors[name])
        for key in _SENSOR_KEYS.get(name, ()):
            full = f"sensors.{name}.{key}"
            if full in draws:
                values = draws[full]
                if spec.draws[full].scale:
                    values = settings[key] * values
                settings[key] = np.where(np.isfinite(values), values, settings.get(key, 0.0))
        if isinstance(settings.get("seed"), int):
            settings["seed"] = [settings["seed"]] * n
        out[name] = settings
    return out


def _actuators(spec: Any, scenario: Scenario, draws: Mapping[str, np.ndarray], n: int
               ) -> list[tuple[tuple[str, Any], ...]]:
    """Each run's drawn [actuator] settings as ``((key, value), ...)`` (empty: the base
    scenario's actuator; NaN draws, the nominal run, keep the base values)."""
    keys = sorted(k for k in draws if k.startswith("actuator."))
    out = []
    for j in range(n):
        settings = []
        for full in keys:
            key = full.split(".", 1)[1]
            value = float(draws[full][j])
            if not np.isfinite(value):
                continue
            if spec.draws[full].scale:
                value *= scenario.actuator[key]
            settings.append((key, int(value) if key == "pwm_bits" else value))
        out.append(tuple(settings))
    return out


def _disturbances(spec: Any, scenario: Scenario, draws: Mapping[str, np.ndarray]
                  ) -> tuple[dict[str, Any], ...]:
    base = list(scenario.disturbances)
    extra = []
    nominal = False
    for i, dist in enumerate(spec.disturbances):
        table = dict(dist)
        drawn = [k for k in ("force", "impulse") if f"disturbance.{i}.{k}" in draws]
        for key in drawn:
            values = draws[f"disturbance.{i}.{key}"]
            if np.isnan(values).all():
                nominal = True
            table[key] = values
        if table.get("height") is None:
            table.pop("height", None)
        extra.append(table)
    if nominal:
        return tuple(base)     # nominal runs: the base scenario's disturbances only
    if spec.disturbance_mode == "replace" and spec.disturbances:
        return tuple(extra)
    return tuple(base + extra)


def batch_scenario(spec: Any, controller: Mapping[str, Any], runs: Sequence[int], *,
                   draws: Mapping[str, np.ndarray], seeds: np.ndarray,
                   x0_grid: np.ndarray | None = None, duration: float | None = None
                   ) -> Scenario:
    """The scenario that simulates ``runs`` under ``controller`` as one batch (module
    docstring); every run is the one-robot scenario written for it."""
    scenario: Scenario = controller["scenario"]
    n = len(runs)
    x0 = np.tile(scenario.initial, (n, 1))
    for k, name in enumerate(STATE_NAMES):
        values = draws.get(f"initial.{name}")
        if values is not None:
            x0[:, k] = np.where(np.isfinite(values), values, x0[:, k])
    if x0_grid is not None:
        x0[:, _PI] = x0_grid[:, 0]
        x0[:, _PD] = x0_grid[:, 1]
    variation = _variation(spec, scenario, draws, n) if _design_vector(scenario) is not None \
        else {}
    return replace(scenario, initial=x0, variation=variation,
                   sensors=_sensors(spec, scenario, draws, n),
                   disturbances=_disturbances(spec, scenario, draws),
                   noise_seed=tuple(int(s) for s in seeds),
                   duration=scenario.duration if duration is None else duration)


def simulate_runs(spec: Any, runs: np.ndarray, *, x0_grid: np.ndarray | None = None,
                  duration: float | None = None, metrics: bool = True,
                  keep: list[Any] | None = None) -> dict[str, Any]:
    """Simulate ``runs`` (sampling indices; -1 nominal) under every controller.

    Rows are run-major: row ``j * C + c`` is item j under controller c. With ``keep`` (a
    list) each batch's ``(controller name, item indices, SimResult)`` is appended to it.
    """
    from twipkit.analysis.metrics import STEP_SIGNALS, simulation_metrics
    from twipkit.config.assembly import assemble, plant_rows

    n = len(runs)
    draws, seeds = sample_runs(spec, runs)
    n_ctrl = len(spec.controllers)
    cols_names = metric_columns() if metrics else ["end_time", "fall_time"]
    per_ctrl: list[dict[str, Any]] = []
    plant: dict[str, np.ndarray] = {}
    from twipkit.config.sweep import METRIC_NAMES

    for c in spec.controllers:
        scenario: Scenario = c["scenario"]
        delay = np.full(n, scenario.delay_ticks, dtype=np.int64)
        if "timing.delay_ticks" in draws:
            d = draws["timing.delay_ticks"]
            delay = np.where(np.isfinite(d), d, scenario.delay_ticks).astype(np.int64)
        status = np.empty(n, dtype=object)
        cols = {k: np.full(n, np.nan) for k in cols_names}
        batch = batch_scenario(spec, c, runs, draws=draws, seeds=seeds, x0_grid=x0_grid,
                               duration=duration)
        base_vec = _design_vector(scenario)
        if base_vec is not None and not plant:
            var = {k: v for k, v in batch.variation.items() if k != "robots"}
            rows = plant_rows(base_vec, var, n)
            plant = {f"plant.{p}": rows[:, i] for i, p in enumerate(PARAM_NAMES)}
        actuators = _actuators(spec, scenario, draws, n)
        # one engine batch per (delay, actuator settings): both are one value per batch
        groups: dict[tuple[Any, ...], list[int]] = {}
        for j in range(n):
            groups.setdefault((int(delay[j]), actuators[j]), []).append(j)
        for (value, act), members in groups.items():
            idx = np.asarray(members)
            sub = _subset(batch, idx, delay=value)
            if act:
                sub = replace(sub, actuator={**(scenario.actuator or {}), **dict(act)})
            inputs = assemble(sub, cache=True, controller_where=c.get("where"),
                              describe=False)
            result = inputs.simulate()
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
    for key, values in plant.items():
        out[key] = values[order]
    out["status"] = [per_ctrl[c]["status"][j] for j, c in zip(order, ctrl_index)]
    for key in cols_names:
        stacked = np.stack([p[key] for p in per_ctrl], axis=1)   # (n, C)
        out[key] = stacked.reshape(-1)
    return out


def _subset(batch: Scenario, idx: np.ndarray, *, delay: int) -> Scenario:
    """Robots ``idx`` of a batch scenario (one delay group)."""
    def pick(value: Any) -> Any:
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n:
            return value[idx]
        if isinstance(value, list) and len(value) == n:
            return [value[i] for i in idx]
        return value

    n = len(batch.noise_seed)
    variation = {k: pick(v) for k, v in batch.variation.items() if k != "robots"}
    if batch.variation:
        variation["robots"] = len(idx)
    sensors = {name: {k: (v if k == "bias" else pick(v)) for k, v in s.items()}
               for name, s in batch.sensors.items()}
    disturbances = tuple({k: pick(v) for k, v in d.items()} for d in batch.disturbances)
    return replace(batch, initial=batch.initial[idx], variation=variation, sensors=sensors,
                   disturbances=disturbances,
                   noise_seed=tuple(batch.noise_seed[i] for i in idx), delay_ticks=delay)


def simulate_run(spec: Any, run: int, controller: str) -> Any:
    """Simulate one run of a sweep again, with its whole trajectory.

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
    simulate_runs(spec, np.array([run]), metrics=False, keep=keep)
    return next(r for name, _, r in keep if name == controller).robot(0)


def compute_chunk(spec: Any, part: str, first: int, end: int) -> dict[str, Any]:
    """The rows of items ``first <= i < end`` of ``part`` (``"runs"`` or ``"roa"``).

    Pure: the result depends on the spec and the item indices only, so it can run in any
    process or on any dask worker. Returns plain columns, row-major in (item, controller).
    """
    items = np.arange(first, end)
    if part == "runs":
        cols = simulate_runs(spec, items)
        return {"run": items.repeat(len(spec.controllers)), **cols}
    roa = spec.roa
    if roa is None:
        raise ConfigError(f"{spec.source}: the sweep has no [roa] table")
    n_dot = roa.phi_dot.size
    cell, sample = np.divmod(items, roa.samples)
    i_phi, i_dot = np.divmod(cell, n_dot)
    grid = np.column_stack([roa.phi[i_phi], roa.phi_dot[i_dot]])
    runs = sample if roa.plants == "sampled" else np.full(items.size, -1)
    cols = simulate_runs(spec, runs, x0_grid=grid, duration=roa.duration, metrics=False)
    c = len(spec.controllers)
    return {"item": items.repeat(c), "cell": cell.repeat(c), "i_phi": i_phi.repeat(c),
            "i_phi_dot": i_dot.repeat(c), "phi0": grid[:, 0].repeat(c),
            "phi_dot0": grid[:, 1].repeat(c), "sample": sample.repeat(c),
            "controller": cols["controller"], "status": cols["status"],
            "end_time": cols["end_time"], "fall_time": cols["fall_time"]}
