"""``twip schema``, ``twip robot new``, ``twip scenario new``: the files users write.

``twip schema robot|scenario|sweep`` prints the JSON Schema an editor uses to complete and
check a TOML file (a ``#:schema`` first line, taplo / Even Better TOML). ``twip robot new``
and ``twip scenario new`` write commented templates generated from the same schemas: every
key with its meaning, unit and bounds, required keys with example values (the
Muhammad et al. 2013 robot), optional ones commented out with their defaults.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import typer

__all__ = ["robot_template", "scenario_template", "schema_app_command", "write_template"]


def _describe(info: Any, model: Any, key: str) -> str:
    from twipkit.config.export import _bounds_text, _clean, _type_text

    schema = _clean(model.model_json_schema())
    node = schema["properties"][key]
    defs = schema.get("$defs", {})
    text = " ".join(str(info.description or "").split())
    kind = _type_text(node, defs).replace("`", "")     # Markdown quoting: not in TOML
    unit = node.get("x-unit") or next((a.get("x-unit") for a in node.get("anyOf", [])
                                       if isinstance(a, dict) and a.get("x-unit")), "")
    bounds = _bounds_text(node, defs)
    extra = ", ".join(p for p in (kind, unit, bounds) if p and p != "value")
    return f"{text} [{extra}]" if extra else text


def _toml(value: Any) -> str:
    from twipkit.analysis.sweeps.worst_cases import _toml_value

    return _toml_value(value)


def _table_lines(model: Any, section: str, example: dict[str, Any]) -> list[str]:
    lines = [f"[{section}]"]
    doc = " ".join(str(model.__doc__ or "").split())
    if doc:
        lines.insert(0, f"# {doc}")
    for key, info in model.model_fields.items():
        comment = _describe(info, model, key)
        required = info.is_required()
        if key in example:
            lines += [f"# {comment}", f"{key} = {_toml(example[key])}"]
        elif not required:
            default = info.get_default(call_default_factory=True)
            shown = "..." if default is None else _toml(default)
            lines += [f"# {comment}", f"# {key} = {shown}"]
    return lines


_ROBOT_EXAMPLE = {
    "robot": {"name": "my_robot", "source": "measured on my bench (replace with yours)",
              "gravity": 9.81, "notes": ["values below are Muhammad et al. (2013), Table I: "
                                          "replace them with your robot's"]},
    "body": {"mass": 15.0, "com_height": 0.212, "inertia_pitch": 1.12, "inertia_yaw": 0.63,
             "inertia_roll": 0.63},
    "wheel": {"mass": 0.42, "radius": 0.106, "half_track": 0.2,
              "inertia_spin": 0.00236, "inertia_diameter": 0.00118},
    "friction": {"body_wheel": 0.0, "wheel_ground": 0.0},
    "ground": {"slope": 0.0},
}


def robot_template() -> str:
    """A commented robot file that loads (``twip robot show``)."""
    from twipkit.config.robot import Body, Friction, Ground, Motor, RobotInfo, Wheel

    out = ["# A twipkit robot file (SI units). Every key: docs/reference/robot.md.",
           "# Editor completion: twip schema robot > robot.schema.json, and make the first "
           "line",
           "#   #:schema ./robot.schema.json",
           "# Check it with: twip robot show THIS_FILE", ""]
    for section, model in (("robot", RobotInfo), ("body", Body), ("wheel", Wheel)):
        out += [*_table_lines(model, section, _ROBOT_EXAMPLE[section]), ""]
    motor = _table_lines(Motor, "motor", {"gear_ratio": 30.0, "rotor_inertia": 5.0e-6,
                                          "torque_constant": 0.03,
                                          "back_emf_constant": 0.03, "resistance": 2.5,
                                          "voltage_limit": 12.0})
    out += ["# Optional: a DC motor with a gear head on each wheel (inputs become voltages).",
            "# Uncomment [motor] and give all six keys."]
    out += ["# " + line if not line.startswith("#") else line for line in motor] + [""]
    for section, model in (("friction", Friction), ("ground", Ground)):
        out += [*_table_lines(model, section, _ROBOT_EXAMPLE[section]), ""]
    return "\n".join(out).rstrip() + "\n"


_SCENARIO_EXAMPLE = {
    "scenario": {"name": "my_scenario", "duration": 5.0, "seed": 1},
    "robot": {"preset": "muhammad2013"},
    "controller": {"kind": "lqr", "rate_hz": 200.0},
    "initial": {"phi": "5deg"},
}


def scenario_template() -> str:
    """A commented scenario file that loads and runs (``twip simulate``)."""
    from twipkit.config.scenario import (
        Initial,
        RobotRef,
        ScenarioTable,
        TorqueActuator,
    )

    out = ["# Editor completion: twip schema scenario > scenario.schema.json, and make the "
           "first line",
           "#   #:schema ./scenario.schema.json",
           "# A twipkit scenario (SI units; angles in rad or \"30deg\"). Every key, with the "
           "optional tables",
           "# ([estimator], [sensors.*], [reference], [[disturbance]], [variation]): "
           "docs/reference/scenario.md.",
           "# Run it with: twip simulate THIS_FILE --out run/", ""]
    out += [*_table_lines(ScenarioTable, "scenario", _SCENARIO_EXAMPLE["scenario"]), ""]
    out += [*_table_lines(RobotRef, "robot", _SCENARIO_EXAMPLE["robot"]), ""]
    out += ["# [controller]: the control law and its rate; kind is one of pole-placement, "
            "lqr,", "# state-feedback, scheduled, conventional, qparam, pid "
            "(options: docs/reference/scenario.md)", "[controller]",
            'kind = "lqr"', "# Controller rate [number, Hz, > 0]", "rate_hz = 200.0",
            "", "[controller.options]", "# LQR state weights and input weight",
            "q = { x = 1.0, v = 1.0, psi = 1.0, psi_dot = 1.0, phi = 100.0, phi_dot = 1.0 }",
            "r = 1.0", ""]
    torque = {"kind": "torque", "torque_limit": 30.0, "time_constant": 0.005}
    out += [*_table_lines(TorqueActuator, "actuator", torque), ""]
    out += [*_table_lines(Initial, "initial", _SCENARIO_EXAMPLE["initial"]), ""]
    return "\n".join(out).rstrip() + "\n"


def write_template(kind: str, path: Path, *, force: bool = False) -> Path:
    """Write a robot or scenario template to ``path`` (refused if it exists, unless
    ``force``); the text is checked to load before it is written."""
    from twipkit.errors import ConfigError
    from twipkit.io import check_output_dir, tomllib  # tomli on Python 3.10

    text = robot_template() if kind == "robot" else scenario_template()
    data = tomllib.loads(text)
    if kind == "robot":
        from twipkit.params import params_from_dict

        params_from_dict(data, "template")
    else:
        from twipkit.sim.scenario import scenario_from_dict

        scenario_from_dict(data, where="template")
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder; expected a new file name")
    if path.exists() and not force:
        raise ConfigError(f"{path}: exists; give another name (or --force to replace it)")
    check_output_dir(path.parent if str(path.parent) else Path("."), what="FILE")
    path.write_text(text, encoding="utf-8")
    return path


def schema_app_command(name: str) -> None:
    """Print the JSON Schema of a file kind to stdout."""
    from twipkit.config.export import SCHEMA_NAMES, schema_text
    from twipkit.errors import ConfigError

    if name not in SCHEMA_NAMES:
        raise ConfigError(f"twip schema: KIND: expected one of {', '.join(SCHEMA_NAMES)}; got "
                          f"{name!r} (see twip schema --help)")
    sys.stdout.write(schema_text(name))


_ = typer
