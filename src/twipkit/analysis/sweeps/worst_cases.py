"""Worst cases as scenario files: each re-runs its sweep run exactly (``twip simulate``).

A worst case's file is the base scenario with the run's seed, controller, initial state,
sensor settings, delay and disturbances, and a [variation] that sets every plant parameter
the run changed as an absolute value (and, with it, what would otherwise follow it: the
inertias), so the one assembly computes the same plant bit for bit.
"""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.analysis.sweeps.statistics import worst_rows
from twipkit.config.scenario import FOLLOW_RULES, VARIABLE_KEYS
from twipkit.errors import ConfigError

__all__ = ["to_toml", "worst_case_document", "write_worst_cases"]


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


def _plant_variation(spec: Any, row: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """[variation.<section>] tables setting every parameter the run changed (absolute)."""
    from twipkit.analysis.sweeps.sampling import _design_vector
    from twipkit.params import PARAM_NAMES

    base = _design_vector(spec.base)
    if base is None:
        return {}
    index = {name: i for i, name in enumerate(PARAM_NAMES)}
    changed = set()
    for key, name in VARIABLE_KEYS.items():
        value = row.get(f"plant.{name}")
        if value is not None and value != base[index[name]]:
            changed.add(key)
    for key in list(changed):          # what follows a key is written with it
        changed.update(FOLLOW_RULES.get(key, {}))
    if changed & {"body.inertia_pitch", "body.inertia_yaw", "body.inertia_roll"}:
        changed.update(FOLLOW_RULES["body.mass"])
    out: dict[str, dict[str, float]] = {}
    for key in VARIABLE_KEYS:
        if key in changed:
            section, name = key.split(".")
            out.setdefault(section, {})[name] = float(row[f"plant.{VARIABLE_KEYS[key]}"])
    return out


def worst_case_document(spec: Any, row: Mapping[str, Any], folder: Path) -> dict[str, Any]:
    """The scenario document that re-runs one sweep row exactly."""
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
    doc.pop("variation", None)
    variation = _plant_variation(spec, row)
    if variation:
        doc["variation"] = variation
    for key, value in draws.items():
        if key.startswith("sensors."):
            _, sensor, setting = key.split(".")
            base = spec.base.sensors[sensor].get(setting)
            doc["sensors"][sensor][setting] = base * value if spec.draws[key].scale else value
        elif key.startswith("initial."):
            doc.setdefault("initial", {})[key.split(".", 1)[1]] = value
        elif key.startswith("actuator."):
            setting = key.split(".", 1)[1]
            if spec.draws[key].scale:
                value = spec.base.actuator[setting] * value
            doc["actuator"][setting] = int(value) if setting == "pwm_bits" else value
    extra = []
    for i, dist in enumerate(spec.disturbances):
        table = {k: v for k, v in dist.items() if v is not None}
        for key in ("force", "impulse"):
            if f"disturbance.{i}.{key}" in draws:
                table[key] = draws[f"disturbance.{i}.{key}"]
        extra.append(table)
    if extra:
        base_list = [] if spec.disturbance_mode == "replace" else list(
            doc.get("disturbance", []))
        doc["disturbance"] = base_list + extra
    return doc


def write_worst_cases(spec: Any, table: Any, out: Path) -> dict[str, list[dict]]:
    """Write each controller's worst runs to ``out/worst_cases`` (replaced whole)."""
    folder = out / "worst_cases"
    tmp = out / ".worst_cases.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    listing: dict[str, list[dict]] = {}
    for name in spec.controller_names:
        listing[name] = []
        for rank, r in enumerate(worst_rows(spec, table, name), start=1):
            row = {k: table[k][r].as_py() for k in table.column_names}
            doc = worst_case_document(spec, row, folder)
            stem = f"{name}-{rank:02d}-run{int(row['run']):07d}"
            header = (f"Worst case {rank} of controller {name!r} in sweep {spec.name!r}: run "
                      f"{row['run']}, {row['status']} at {row['end_time']:.6g} s.\n"
                      f"Reproduce exactly: twip simulate {stem}.toml --out DIR")
            (tmp / f"{stem}.toml").write_text(to_toml(doc, header), encoding="utf-8")
            listing[name].append({"rank": rank, "run": int(row["run"]),
                                  "file": f"worst_cases/{stem}.toml",
                                  "status": row["status"], "end_time": row["end_time"],
                                  spec.worst_metric: row[spec.worst_metric]})
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)
    return listing


_ = (json, re, np, ConfigError)
