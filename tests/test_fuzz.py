"""Property-based tests (hypothesis): robot, scenario and sweep files and command lines,
valid and broken. Whatever comes in, only a clean error (a TwipError whose message is one
line naming the file; on the command line exit code 2 and one line on stderr) or a correct
result comes out -- never a traceback, a warning, or a second line.

Kept fast: files are only validated (no simulation), command lines are the cheap commands,
and every test draws a bounded number of examples.
"""

from __future__ import annotations

import copy
import sys
import warnings
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from twipkit.errors import TwipError  # noqa: E402
from twipkit.params import RobotParams, params_from_dict, preset_path  # noqa: E402
from twipkit.sim.scenario import Scenario, scenario_from_dict  # noqa: E402

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ROBOT = tomllib.loads(preset_path("arduino_pd").read_text())
SCENARIOS = [tomllib.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.toml"))
             if not p.name.startswith("sweep_")]
SWEEP = tomllib.loads((EXAMPLES / "sweep_small.toml").read_text())
FAST = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# TOML values: what a user can write (and a few a parser never gives, like None)
scalars = st.one_of(
    st.booleans(), st.integers(min_value=-10**12, max_value=10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-308, 0.5, 2.0, 1e12]),
    st.text(max_size=12),
    st.sampled_from(["30deg", "5deg/s", "-0.2rad", "1e3deg", "deg", "nan", "lqr", "body",
                     "impulse", "uniform", "torque", "pwm"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=6)


def _paths(doc, prefix=()):
    """Every (path, value) in a document, tables and values."""
    for key, value in doc.items():
        yield (*prefix, key), value
        if isinstance(value, dict):
            yield from _paths(value, (*prefix, key))
        elif isinstance(value, list):
            for i, item in enumerate(value):
                if isinstance(item, dict):
                    yield from _paths(item, (*prefix, key, i))


@st.composite
def mutated(draw, base):
    """``base`` with a few random edits: a value replaced, a key removed, a key added."""
    doc = copy.deepcopy(draw(st.sampled_from(base)) if isinstance(base, list) else base)
    for _ in range(draw(st.integers(min_value=0, max_value=3))):
        paths = list(_paths(doc))
        if not paths:
            break
        path, _ = draw(st.sampled_from(paths))
        parent = doc
        for part in path[:-1]:
            parent = parent[part]
        action = draw(st.sampled_from(["replace", "remove", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(values)
        elif action == "remove" and isinstance(parent, dict):
            parent.pop(path[-1], None)
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(values)
    return doc


def _clean(call, where: str, ok_type):
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a warning is a failure too
        try:
            result = call()
        except TwipError as exc:
            text = str(exc)
            assert "\n" not in text, text
            assert text.startswith(where), text
            return None
    assert isinstance(result, ok_type)
    return result


@FAST
@given(mutated(ROBOT))
def test_robot_files(doc):
    params = _clean(lambda: params_from_dict(doc, "fuzz.toml"), "fuzz.toml", RobotParams)
    if params is not None:        # a valid robot is what the file says
        assert params.body_mass == doc["body"]["mass"] and params.body_mass > 0


@FAST
@given(mutated(SCENARIOS))
def test_scenario_files(doc):
    _clean(lambda: scenario_from_dict(doc, where=str(EXAMPLES / "fuzz.toml"),
                                      base_dir=EXAMPLES), str(EXAMPLES), Scenario)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated(SWEEP))
def test_sweep_files(doc):
    from twipkit.analysis.sweeps import SweepSpec, sweep_from_dict

    # a base scenario's own errors name that file, which also lies in EXAMPLES
    _clean(lambda: sweep_from_dict(doc, where=str(EXAMPLES / "fuzz.toml"), base_dir=EXAMPLES),
           str(EXAMPLES), SweepSpec)


_OPTION_VALUES = st.one_of(st.text(max_size=10), st.sampled_from([
    "phi=10deg,phi_dot=6", "phi=1e300", "x=abc", "nan", "-4,-4,-8,-8,-2,-3", "1e400",
    "-1e300,-2,-3,-4,-5,-6", "phi=100,x=1,psi=1", "phi=-100", "0", "-1", "abc", "sector",
    "jacobian", "json", "table", "decoupled", "mimo", "1,2,3,4,5,6;1,2,3,4,5,6"]))


@st.composite
def command_lines(draw):
    command = draw(st.sampled_from([
        ["linearize", "muhammad2013"], ["linearize", "lee_kaist"], ["linearize", "nope"],
        ["design", "pole-placement", "muhammad2013"], ["design", "lqr", "muhammad2013"],
        ["design", "state-feedback", "muhammad2013"], ["design", "magic", "muhammad2013"],
        ["robot", "show", "arduino_pd"], ["robot", "show", "missing.toml"],
        ["schema", "robot"], ["schema", "nothing"],
        ["simulate", "missing.toml", "--out", "x"], ["sweep", "missing.toml", "--out", "x"],
    ]))
    options = {"linearize": ["--at", "--method", "--format"],
               "design": ["--at", "--method", "--poles", "--overshoot", "--settling", "--q",
                          "--r", "--rate", "--structure", "--K", "--format"],
               "robot": ["--format"], "schema": [], "simulate": ["--duration"],
               "sweep": ["--workers"]}[command[0]] + ["--bogus"]
    for _ in range(draw(st.integers(min_value=0, max_value=3))):
        command += [draw(st.sampled_from(options)), draw(_OPTION_VALUES)]
    return command


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(command_lines())
def test_command_lines(capsys, tmp_path_factory, monkeypatch, argv):
    """A command line gives exit code 0, or 2 with exactly one line on stderr."""
    from twipkit.cli import main

    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SystemExit) as info:
            main(argv)
    out = capsys.readouterr()
    code = info.value.code
    assert code in (0, 2), (argv, code, out.err)
    if code == 2:
        lines = out.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, out.err)
    else:
        assert out.err.strip() == "", (argv, out.err)


# plausible option values per key (most pass the schema, so the design is reached), mixed
# with arbitrary TOML values
_STATE_POINTS = [{"phi": "10deg"}, {"phi": 0.1, "phi_dot": 1.0}, {"x": 1.0}, {}]
_CONTROLLER_OPTION_VALUES = {
    "q": [{"phi": 100.0, "x": 1.0, "psi": 1.0}, {"phi": 1.0}, {"phi": 1e6, "x": 1e-6,
                                                              "psi": 0.0},
          {"phi": 100.0, "x": 1.0, "psi": 1.0, "integral_x": 1.0}, "scalar", 1.0, 0.0,
          "optimized"],
    "r": [1.0, 0.01, {"left": 1.0, "right": 2.0}, 1e9],
    "poles": [[-1, -2, -4, -4, -8, -8], ["-0.4+0.5458j", "-0.4-0.5458j", -4, -4, -8, -8],
              [[-1, 0.5], [-1, -0.5], -2, -3, -4, -5], [0, 1, 2, 3, 4, 5],
              [-1e4, -2, -3, -4, -5, -6]],
    "observer_poles": [[-10, -11, -12, -13], [0.5, 0.5, 0.5, 0.5]],
    "overshoot": [5.0, 50.0, 99.0], "settling": [0.5, 2.0, 1e-3],
    "method": ["jacobian", "sector"], "at": _STATE_POINTS,
    "structure": ["decoupled", "mimo"], "reference_scaling": ["eq21", "steady-state"],
    "discrete": [True, False], "integral": [["x"], [], ["x", "psi"]],
    "K": [[[1.0] * 6, [1.0] * 6], [[0.0] * 6, [0.0] * 6], [[-3, -5, 1, 1, -40, -5]] * 2],
    "N": [[[1.0] * 6, [1.0] * 6]],
    "interpolation": ["nearest", "linear"], "mirror": ["full", "point", "none"],
    "outputs": [["x"], ["x", "phi"], ["phi"]], "h21_limit": [10.0, 1e-3],
    "gains": ["P", "PD_7_20", "adaptive_tuned", {"kp": 10.0, "kd": 1.0}, {"ki": 1.0}],
    "units": ["pwm", "si"], "battery_voltage": [12.0, 1e-3], "output_limit": [5.0],
    "speed_loop": [{"kp": 0.1, "error_limit": 1.0}, {"kp": 0.1, "error_limit": 1.0,
                                                     "tilt_limit": "5deg"}],
    "yaw_loop": [{"kp": 1.0}, {"kp": 1.0, "kd": 0.1}],
    "derivative": ["difference", "rate"], "indexing": ["paper", "immediate"],
    "loop_period": [0.01], "signal": ["error", "reference"],
}


@st.composite
def controller_configs(draw):
    from twipkit.config.scenario import CONTROLLER_OPTIONS

    kind = draw(st.sampled_from(["pole-placement", "lqr", "state-feedback", "qparam",
                                 "pid"]))
    keys = draw(st.lists(st.sampled_from(CONTROLLER_OPTIONS[kind]), unique=True,
                         max_size=3))
    # the keys a design needs, most of the time (else the file is refused, never designed)
    needed = {"lqr": ["q"], "state-feedback": ["K"],
              "pole-placement": draw(st.sampled_from([["poles"], ["overshoot", "settling"]]))}
    if draw(st.integers(0, 4)):
        keys = [*needed.get(kind, []), *keys]
    options = {}
    for key in keys:
        plausible = st.sampled_from(_CONTROLLER_OPTION_VALUES.get(key, [1.0]))
        arbitrary = draw(st.integers(0, 9)) == 0
        options[key] = draw(values if arbitrary else plausible)
    robot = draw(st.sampled_from(["muhammad2013", "arduino_pd"]))
    return kind, options, robot


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(controller_configs())
def test_controller_options_the_schema_accepts_design_or_fail_cleanly(config):
    """[controller.options]: the file either is refused when loaded (one line naming the
    file) or its controller is designed or refused with a TwipError -- never a crash of the
    design on a value the schema let through."""
    from twipkit.config.assembly import build_controller, build_model
    from twipkit.control.base import Controller

    kind, options, robot = config
    doc = {"scenario": {"name": "f", "duration": 1.0, "seed": 1},
           "robot": {"preset": robot},
           "controller": {"kind": kind, "rate_hz": 100.0, "options": options}}
    where = str(EXAMPLES / "fuzz.toml")
    scenario = _clean(lambda: scenario_from_dict(doc, where=where), where, Scenario)
    if scenario is None:
        return
    model = build_model(scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # the command line silences numeric warnings
        try:
            controller = build_controller(scenario, model)
        except TwipError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(where), str(exc)
            return
    assert isinstance(controller, Controller)
