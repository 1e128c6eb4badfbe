"""The tick kernel's two builds (twipkit.sim.engine.kernel.complete_build): which laws put a
configuration on the complete build, and that a configuration of the core build gets the
same numbers on either."""

import itertools
from pathlib import Path

import numpy as np
import pytest

from twipkit.config.assembly import run_scenario
from twipkit.sim.engine import kernel
from twipkit.sim.engine import layout as L
from twipkit.sim.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# the laws the core build leaves out (the oracle: kernel.complete_build's docstring)
COMPLETE_ONLY = {"plant": {L.PLANT_LINEAR}, "ref": {L.REF_COURSE},
                 "ctrl": {L.CTRL_PID, L.CTRL_LTI}, "act": {L.ACT_PWM},
                 "est": {L.EST_OBSERVER}}


def test_the_complete_build_is_for_exactly_the_laws_the_core_build_leaves_out():
    codes = {"plant": (L.PLANT_NONLINEAR, L.PLANT_LINEAR),
             "ref": (L.REF_CONST, L.REF_RAMP, L.REF_TABLE, L.REF_COURSE),
             "ctrl": (L.CTRL_SF, L.CTRL_SCHED_NEAREST, L.CTRL_SCHED_LINEAR, L.CTRL_PID,
                      L.CTRL_LTI, L.CTRL_PLAYBACK),
             "act": (L.ACT_IDEAL, L.ACT_TORQUE, L.ACT_PWM),
             "est": (L.EST_NONE, L.EST_TILT, L.EST_OBSERVER, L.EST_GIVEN)}
    seen = set()
    for combo in itertools.product(*codes.values()):
        row = dict(zip(codes, combo))
        ints = np.zeros(16, dtype=np.int64)
        ints[0], ints[2], ints[3], ints[4], ints[6] = (row["plant"], row["ref"], row["ctrl"],
                                                       row["act"], row["est"])
        want = any(row[k] in COMPLETE_ONLY[k] for k in COMPLETE_ONLY)
        assert kernel.complete_build(ints) is (True if want else None), row
        seen.add(want)
    assert seen == {True, False}


@pytest.mark.parametrize("name", ["muhammad2013_lqr.toml",
                                  "muhammad2013_conventional.toml"])
def test_a_core_configuration_gets_the_same_numbers_on_the_complete_build(name, monkeypatch):
    """The laws are the same functions in both builds; the core build only leaves some out.
    (Observed bit for bit; LLVM optimises each build's code on its own, so a difference in
    the last bit would not be an error of a law, but none is seen.)"""
    spec = load_scenario(EXAMPLES / name).with_duration(0.5)
    ints = []
    real = kernel.complete_build
    monkeypatch.setattr(kernel, "complete_build", lambda i: ints.append(real(i)) or real(i))
    core = run_scenario(spec)
    assert ints and set(ints) == {None}, "not a configuration of the core build"
    monkeypatch.setattr(kernel, "complete_build", lambda i: True)
    complete = run_scenario(spec)
    for field in ("states", "commands", "requested", "references", "end_time"):
        np.testing.assert_array_equal(getattr(core, field), getattr(complete, field),
                                      err_msg=field)
    for group in ("measurements", "estimates"):
        a, b = getattr(core, group), getattr(complete, group)
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{group}[{k}]")
    assert core.status == complete.status
