"""The command-line contract of DESIGN.md (issue 2, item 6)."""

import json
import math
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from tests.reference.muhammad2013 import A_TABLE
from twipkit.cli import app, parse_assignments

runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, list(args))


def test_linearize_json_prints_model_4():
    """Done-when of issue 2: `--at phi=10deg,phi_dot=6 --method sector` is
    Muhammad et al. (2013)'s model 4."""
    result = run("linearize", "muhammad2013", "--at", "phi=10deg,phi_dot=6", "--method",
                 "sector", "--format", "json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert set(data) == {"robot", "method", "operating_point", "states", "inputs",
                         "input_unit", "A", "B", "eigenvalues", "controllable"}
    assert data["method"] == "sector" and data["controllable"] is True
    assert data["operating_point"]["phi"] == pytest.approx(math.pi / 18)
    row = next(r for r in A_TABLE if r[0] == 4)
    A = data["A"]
    # Muhammad et al. 2013 model 4 (published-values.md); tolerance as in
    # test_muhammad2013_models.py
    assert A[1][4] == pytest.approx(-row[3], rel=5e-4)
    assert A[1][5] == pytest.approx(row[4], rel=5e-4)
    assert A[5][4] == pytest.approx(row[5], rel=5e-4)
    assert A[5][5] == pytest.approx(-row[6], rel=5e-4)
    assert data["B"][5] == pytest.approx([-2.3652, -2.3652], rel=5e-4)
    assert len(data["eigenvalues"]) == 6 and all(len(e) == 2 for e in data["eigenvalues"])


def test_linearize_table_and_robot_commands():
    result = run("linearize", "muhammad2013", "--at", "phi=0.1")
    assert result.exit_code == 0 and "controllable: True" in result.stdout
    assert "muhammad2013" in run("robots").stdout
    shown = run("robot", "show", "muhammad2013")
    assert shown.exit_code == 0 and "body.mass" in shown.stdout and "15" in shown.stdout
    lee = run("robot", "show", "lee_kaist", "--format", "json")
    assert lee.exit_code == 0 and json.loads(lee.stdout)["A"][5][4] == 25.77


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("linearize", "muhammad2013", "--at", "theta=1"), "unknown name 'theta'"),
        (("linearize", "muhammad2013", "--at", "phi=ten"), "expected a number"),
        (("linearize", "muhammad2013", "--method", "secant"), "expected 'jacobian' or 'sector'"),
        (("linearize", "nosuchrobot"), "unknown robot 'nosuchrobot'"),
        (("linearize", "lee_kaist", "--at", "phi=0.1"), "published linear model"),
        (("robot", "show", "muhammad2013", "--format", "xml"), "expected 'table' or 'json'"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(args, message):
    result = run(*args)
    assert result.exit_code == 2
    # exactly one line, on stderr, starting "error: "; nothing on stdout
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert message in result.stderr
    assert result.stdout == ""


def test_robot_file_with_a_typo_from_the_installed_command(tmp_path):
    """Done-when of issue 2: one clear line, exit code 2, no traceback (real subprocess)."""
    from twipkit.params import preset_path

    path = tmp_path / "typo.toml"
    path.write_text(preset_path("muhammad2013").read_text().replace("com_height", "com_hieght"))
    proc = subprocess.run([sys.executable, "-m", "twipkit.cli", "linearize", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "com_hieght" in lines[0] and str(path) in lines[0]


def test_parse_assignments_degrees():
    assert parse_assignments("phi=10deg, phi_dot=6", option="--at") == pytest.approx(
        {"phi": math.pi / 18, "phi_dot": 6.0})


def test_design_pole_placement_prints_muhammad2013_k4():
    """Done-when of issue 3: the CLI prints K_4 of Muhammad et al. 2013 (section IV)."""
    from twipkit.studies.published.muhammad2013 import GAIN_ORDER
    from twipkit.studies.published.muhammad2013 import K as K_PRINTED

    result = run("design", "pole-placement", "muhammad2013", "--at", "phi=10deg,phi_dot=6",
                 "--method", "sector", "--poles", "-0.4+0.5458j,-0.4-0.5458j,-4,-4,-8,-8",
                 "--format", "json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert {"states", "inputs", "K", "N", "closed_loop_poles"} <= set(data)
    K = data["K"]
    for wheel in (0, 1):
        ours = [abs(K[wheel][i]) for i in GAIN_ORDER]
        # 5e-4: 4 significant digits of the printed gains (see test_state_feedback.py)
        assert ours == pytest.approx(K_PRINTED[3], rel=5e-4)
    assert sorted(p[0] for p in data["closed_loop_poles"]) == pytest.approx(
        [-8, -8, -4, -4, -0.4, -0.4], abs=1e-6)


@pytest.mark.parametrize("kind", ["lqr", "scheduled", "conventional", "qparam", "pid"])
def test_design_every_kind_runs(kind):
    extra = {"lqr": ["--q", "phi=100,x=1,psi=1"], "pid": ["--gains", "kp=60,kd=5"]}
    result = run("design", kind, "muhammad2013", *extra.get(kind, []), "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["kind"] == kind


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("design", "pole-placement", "muhammad2013", "--poles", "-1,-1,-1,-2,-3,-4",
          "--structure", "mimo"), "repeated 3 times"),
        (("design", "lqr", "muhammad2013", "--q", "phi=100,theta=1"), "unknown name 'theta'"),
        (("design", "lqr", "muhammad2013", "--q", "phi=-1,x=1,psi=1"), "phi"),
        (("design", "lqr", "muhammad2013", "--q", "phi=100"), "not asymptotically stable"),
        (("design", "magic", "muhammad2013"), "unknown controller kind 'magic'"),
        (("design", "pole-placement", "muhammad2013"), "needs --poles"),
        (("design", "pole-placement", "muhammad2013", "--poles", "-1,-2,x"), "a pole must be"),
    ],
)
def test_design_bad_input(args, message):
    result = run(*args)
    assert result.exit_code == 2, result.output
    assert message in result.stderr and "Traceback" not in result.output


def test_simulate_writes_outputs(tmp_path):
    out = tmp_path / "run"
    result = run("simulate", "examples/muhammad2013_lqr.toml", "--out", str(out),
                 "--duration", "0.5", "--no-plots")
    assert result.exit_code == 0, result.output
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:11] == ["t", "x", "v", "psi", "psi_dot", "phi", "phi_dot", "X", "Y",
                           "u_left", "u_right"]
    assert json.loads((out / "metrics.json").read_text())["metrics"]["status"] == "ok"


def test_the_lqr_example_recovers_from_its_push_and_reports_when(tmp_path):
    """The example's push comes once the initial 5 deg has settled, so the tilt's recovery
    time (back within 10 % of the peak deviation of its pre-push value) is a number, well
    before the run ends 7 s after the push."""
    out = tmp_path / "run"
    result = run("simulate", "examples/muhammad2013_lqr.toml", "--out", str(out), "--no-plots")
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    (push,) = metrics["disturbances"]
    phi = push["signals"]["phi"]
    assert push["start"] == 5.0 and metrics["status"] == "ok"
    assert phi["recovery_time"] is not None and 0.5 < phi["recovery_time"] < 6.0
    assert abs(phi["final_value"] - phi["before"]) < phi["band"]


def test_simulate_bad_scenario_is_one_line_exit_2_nothing_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(open("examples/muhammad2013_lqr.toml").read().replace("duration", "duratoin",
                                                                         1))
    result = run("simulate", str(bad), "--out", str(tmp_path / "out"))
    assert result.exit_code == 2 and "duratoin" in result.stderr
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_reproduce_list_and_unknown():
    listed = run("reproduce", "--list")
    assert listed.exit_code == 0 and "muhammad2013" in listed.stdout
    bad = run("reproduce", "seed999", "--out", "/tmp/never")
    assert bad.exit_code == 2 and "unknown study 'seed999'" in bad.stderr


def test_design_state_feedback_with_a_given_gain():
    """Lee, Kim and Kwak's printed LQR gain (one stabilising sign pattern) through --K: its
    closed-loop poles are those test_muhammad2013_models.py computes by hand (yaw pair within 1 % of
    the printed -44.1030, -2.2389)."""
    left = "-3.1623,-4.1756,-1.5811,-0.7481,-11.7320,-2.0908"
    right = "-3.1623,-4.1756,1.5811,0.7481,-11.7320,-2.0908"
    result = run("design", "state-feedback", "lee_kaist", "--K", f"{left};{right}",
                 "--format", "json")
    assert result.exit_code == 0, result.output
    poles = [complex(*p) for p in json.loads(result.stdout)["closed_loop_poles"]]
    real = sorted(p.real for p in poles if abs(p.imag) < 1e-9)
    # 1 %: ours are -44.49 and -2.219 (0.9 % off), the paper's own inconsistency between its
    # printed gain and model (test_muhammad2013_models.py measures and explains it)
    assert real == pytest.approx([-44.1030, -2.2389], rel=0.01)
    bad = run("design", "state-feedback", "lee_kaist", "--K", "1,2;3")
    assert bad.exit_code == 2 and "(2, 6) matrix" in bad.stderr
