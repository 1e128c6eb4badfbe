"""Compiled once per machine: the kernels' cache, its locks and the background compile
(twipkit.sim.engine.warm, twipkit.sim.engine.jit)."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numba
import numpy as np
import pytest
from numba import njit
from numba.core import event

from twipkit.control.factory import build_controller
from twipkit.sim.engine import Stepper, compiled, jit, kernel, simulate, warm

pytestmark = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="the plain path compiles "
                                "nothing")

SRC = str(Path(__file__).resolve().parents[1] / "src")
X0 = [0.0, 0.0, 0.0, 0.0, 0.05, 0.0]


def test_plain_array_copies_only_what_a_kernel_would_compile_anew_for():
    a = np.zeros((3, 2))
    assert jit.plain_array(a) is a
    assert jit.plain_array(3.0) == 3.0
    ro = np.broadcast_to(np.arange(2.0), (3, 2))
    strided = np.zeros((3, 4))[:, ::2]
    for given in (ro, strided):
        got = jit.plain_array(given)
        assert got.flags.c_contiguous and got.flags.writeable
        np.testing.assert_array_equal(got, given)


def test_read_only_and_strided_inputs_run_the_one_compiled_signature(model):
    """A read-only reference, commands as a broadcast view, a read-only gain, one robot or
    a batch: the same compiled tick kernel (a new signature would be a whole new
    compile), one signature per build: these are all on the core build, a PID on the
    complete build (kernel.complete_build)."""
    c = build_controller(model, {"kind": "conventional"}, 1e-3)
    ref = np.zeros(6)
    ref.setflags(write=False)
    simulate(model, c, duration=0.005, x0=X0, delay_ticks=1, reference=ref)
    s = Stepper(model, None, dt=1e-3, x0=X0)
    s.advance(np.broadcast_to(np.zeros(2), (1, 2)), ticks=3)
    s.advance(np.zeros((1, 4))[:, ::2], ticks=2)
    c.design.K.setflags(write=False)        # a design's gain, read-only
    for x0 in (X0, [X0] * 33):
        r = simulate(model, c, duration=0.005, x0=x0)
        assert r.kernel == "compiled"
    core = {sig for sig in kernel.tick_range.signatures if str(sig[-1]) == "none"}
    assert len(core) == 1
    pid = build_controller(model, {"kind": "pid", "gains": {"kp": 60.0, "kd": 6.0},
                                   "units": "si"}, 1e-3)
    for x0 in (X0, [X0] * 33):
        simulate(model, pid, duration=0.005, x0=x0, reference=ref)
    assert len(kernel.tick_range.signatures) == 2
    assert {str(sig[-1]) for sig in kernel.tick_range.signatures} == {"none", "bool"}


def test_a_file_lock_excludes_another_holder_until_released(tmp_path):
    path = str(tmp_path / "f.lock")
    with jit.cache_lock(path) as held:
        assert held
        with jit.cache_lock(path, timeout=0.05) as other:
            assert not other            # taken: the block ran without it, after the wait
        with jit.cache_lock(path, timeout=0.05, shared=True) as other:
            assert not other
    with jit.cache_lock(path, shared=True) as a, jit.cache_lock(path, shared=True,
                                                                  timeout=0.05) as b:
        assert a and b                  # shared holders (background compiles) coexist
    with jit.cache_lock(path, timeout=0.05) as again:
        assert again
    with jit.cache_lock(None) as none:
        assert not none


def _square_plus(x):
    return x * x + 1.0


def test_a_compile_waits_for_another_holder_of_its_signatures_lock():
    """The lock of a signature, beside the cache: a process (here a thread on its own
    descriptor) that holds it makes that signature's compile wait; it compiles, or loads,
    once it is free."""
    f = njit(cache=True)(_square_plus)
    f.__class__ = jit._Entry
    f._cache.flush()                # (not in the cache: a compile)
    path = jit.lock_path(f, (numba.float64,))
    assert path is not None and path.endswith(".lock")
    assert os.path.dirname(path) == f._cache._cache_path      # beside the cache index
    assert path not in (jit.lock_path(f), jit.lock_path(f, (numba.int64,)))
    assert path == jit.lock_path(njit(cache=True)(_square_plus), (numba.float64,))
    acquired, released = threading.Event(), threading.Event()

    def hold():
        with jit.cache_lock(path) as held:
            assert held
            acquired.set()
            time.sleep(0.3)
            released.set()

    t = threading.Thread(target=hold)
    t.start()
    assert acquired.wait(10.0)
    assert f(2.0) == 5.0
    assert released.is_set()        # the compile (or load) came after the holder let go
    t.join()


def test_two_signatures_compile_at_once_and_only_their_saves_take_turns():
    """Another signature's lock holds no compile back (the tick kernel's two builds
    compile at once, in a run and its background process); the function's own lock holds
    back a save into the function's one cache index (each save rewrites it whole: two at
    once would each drop the other's entry), not the compile before it."""
    f = njit(cache=True)(_square_plus)
    f.__class__ = jit._Entry
    f._cache.flush()
    with jit.cache_lock(jit.lock_path(f, (numba.int64,))) as other:
        assert other
        assert f(2.0) == 5.0        # compiled while the other signature's lock is held
    g = njit(cache=True)(_square_plus)
    g.__class__ = jit._Entry
    acquired, compiled, released = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    class Compiled(event.Listener):
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            if ev.data["dispatcher"] is g:
                compiled.set()

    def hold():
        with jit.cache_lock(jit.lock_path(g)) as held:
            assert held
            acquired.set()
            seen["compiled while held"] = compiled.wait(30.0)
            time.sleep(0.2)
            released.set()

    t = threading.Thread(target=hold)
    t.start()
    assert acquired.wait(10.0)
    with event.install_listener("numba:compile", Compiled()):
        assert g(3) == 10
        saved_after_release = released.is_set()
    t.join()
    assert seen["compiled while held"]      # the compile did not wait for the lock
    assert saved_after_release              # its save did
    index = g._cache._cache_file._load_index()
    assert {key[0] for key in index} == {(numba.float64,), (numba.int64,)}


def test_a_signature_in_the_cache_loads_while_another_holds_the_functions_lock():
    """A signature the cache holds loads at once, whoever holds the function's lock (the
    background process saving the tick kernel's other build under it)."""
    f = njit(cache=True)(_square_plus)
    f.__class__ = jit._Entry
    assert f(2.0) == 5.0            # compiled, or loaded: now in the cache
    g = njit(cache=True)(_square_plus)
    g.__class__ = jit._Entry
    acquired, loaded, released = threading.Event(), threading.Event(), threading.Event()

    def hold():
        with jit.cache_lock(jit.lock_path(g)) as held:
            assert held
            acquired.set()
            loaded.wait(30.0)       # (held until the load is done, or for 30 s)
            released.set()

    t = threading.Thread(target=hold)
    t.start()
    assert acquired.wait(10.0)
    assert g(3.0) == 10.0
    assert not released.is_set()    # loaded with the lock still held
    loaded.set()
    assert sum(g.stats.cache_hits.values()) == 1
    t.join()


def _record_background_starts(monkeypatch) -> list:
    """From now on, the background compiles this process would start, recorded (kernels,
    cache folder) in the list returned instead of started; none started yet, and this
    process is not the background process."""
    started = []
    monkeypatch.setattr(jit, "start_background",
                        lambda ks, cache: started.append((list(ks), cache)) or 0)
    monkeypatch.setattr(jit, "_started", [])
    monkeypatch.delenv(jit._ENV_WORKER, raising=False)
    return started


def test_the_first_compile_of_the_kernel_starts_one_background_compile_of_its_laws(
        monkeypatch):
    started = _record_background_starts(monkeypatch)
    monkeypatch.setenv(jit.ENV_OPT_OUT, "0")
    jit.entry_compiling(kernel.tick_range)
    assert started == []                            # turned off
    monkeypatch.setenv(jit.ENV_OPT_OUT, "1")
    jit.entry_compiling(njit(_square_plus))         # not a kernel: nothing
    assert started == []
    jit.entry_compiling(kernel.tick_range)          # the tick kernel's laws, split
    jit.entry_compiling(kernel.tick_range)          # once per process
    assert started == [(["tick-laws"], warm.cache_dir())]
    monkeypatch.setattr(jit, "_started", [])
    jit.entry_compiling(kernel.tick_range)
    assert len(started) == 2
    monkeypatch.setattr(jit, "_started", [])
    monkeypatch.setenv(jit._ENV_WORKER, "1")        # the background process itself
    jit.entry_compiling(kernel.tick_range)
    assert len(started) == 2


def test_an_uncached_tick_kernel_starts_the_background_compile_at_its_import(model,
                                                                              monkeypatch):
    """kernel.py's import on a cache without the tick kernel's machine code (the first
    run on a machine) starts the background compile of every kernel at once, so it
    overlaps the caller's set-up; a cached kernel, the opt-out, the background process
    itself or a background already started: nothing."""
    c = build_controller(model, {"kind": "conventional"}, 1e-3)
    simulate(model, c, duration=0.002, x0=X0, delay_ticks=1)     # the tick kernel, cached
    started = _record_background_starts(monkeypatch)
    monkeypatch.setenv(jit.ENV_OPT_OUT, "1")
    assert jit._cached(kernel.tick_range)
    jit.kernel_defined(kernel.tick_range)
    assert started == []                        # cached: nothing to compile
    monkeypatch.setattr(jit, "_cached", lambda dispatcher: False)
    monkeypatch.setenv(jit.ENV_OPT_OUT, "0")
    jit.kernel_defined(kernel.tick_range)
    assert started == []                        # turned off
    monkeypatch.setenv(jit.ENV_OPT_OUT, "1")
    monkeypatch.setenv(jit._ENV_WORKER, "1")
    jit.kernel_defined(kernel.tick_range)
    assert started == []                        # the background process itself
    monkeypatch.delenv(jit._ENV_WORKER)
    jit.kernel_defined(kernel.tick_range)
    jit.kernel_defined(kernel.tick_range)       # once per process
    jit.entry_compiling(kernel.tick_range)      # (and not again at the first compile)
    assert started == [(["tick-laws", "tick"], warm.cache_dir())]
    assert jit._started == [0]


def test_whether_a_law_is_inlined_is_its_own_never_its_first_callers(model):
    """numba gives a function compiled inside another the caller's options where it sets
    none: a law first compiled inside a forceinline caller (a piece of tick_range, an
    `inlined` function) would be inlined, the same law compiled by the background process
    on its own not, and the cached kernel would depend on which process came first (so
    with the error model). Every law states both (jit.compiled_callers); compiled, each is
    inlined as it states; its Python twin keeps numba's default error model."""
    import importlib

    c = build_controller(model, {"kind": "conventional"}, 1e-3)
    simulate(model, c, duration=0.002, x0=X0, delay_ticks=1)     # the tick kernel
    laws = {id(obj): obj for module in warm._ENGINE_MODULES
            for obj in vars(importlib.import_module(module)).values()
            if isinstance(obj, jit._Law)}
    assert len(laws) >= 20
    assert all("forceinline" in law.targetoptions and "error_model" in law.targetoptions
               for law in laws.values())
    assert not kernel.sense.targetoptions["forceinline"]          # (a call: large)
    assert kernel._decide.targetoptions["forceinline"]            # (a piece: inlined)
    checked = set()
    for law, sig in warm.plan():        # each law as the tick kernel compiles it
        law.compile(sig)                # (compiled here, or loaded from the cache)
        assert law.overloads[sig].fndesc.inline == law.targetoptions["forceinline"], law
        checked.add(law.py_func.__name__)
    assert {"sense", "_decide", "_control"} <= checked
    # (the plan is the core build's: the PWM driver is the complete build's alone)
    assert "_actuate_pwm" not in checked
    row = numba.types.float64[::1]
    sig = (numba.types.boolean,) + (row,) * 6       # (voltage, y, req_duty, ast, af, p, u)
    compiled._actuate_pwm.compile(sig)
    pwm = compiled._actuate_pwm.overloads[sig]
    assert pwm.fndesc.inline == compiled._actuate_pwm.targetoptions["forceinline"]
    assert compiled._control.targetoptions["error_model"] == "numpy"  # (the kernels')
    assert "error_model" not in jit._twin(compiled._control).targetoptions
    assert jit._twin(kernel.sense).targetoptions["error_model"] == "numpy"   # (its own)


def test_the_tick_laws_plan_is_what_the_tick_kernel_compiles(model):
    """Each law of twipkit.sim.engine.compile_plan, with the signature it names, is what
    the tick kernel compiled (in this process, or into the cache it loaded from): else the
    background compile of the tick kernel's laws compiles laws nobody loads. After a
    change of a law's arguments: python -m twipkit.sim.engine.warm --write-plan."""
    from twipkit.sim.engine import compile_plan

    for build in warm.BUILDS:
        warm._scenario(build)                # (a run of that build)
    for build, table in (("core", compile_plan.TICK_LAWS),
                         ("complete", compile_plan.TICK_LAWS_COMPLETE)):
        entries = warm.plan(build)
        assert len(entries) == len(table) >= 10
        stale = [(law.py_func.__name__, sig) for law, sig in entries
                 if sig not in law.overloads
                 and law._cache.load_overload(sig, law.targetctx) is None]
        assert not stale, ("the plan is stale: python -m twipkit.sim.engine.warm "
                           "--write-plan", build, stale)
    # the complete build's plan has its own pieces and the laws only it holds
    names = {build: {law.py_func.__name__ for law, _ in warm.plan(build)}
             for build in warm.BUILDS}
    assert {"linear_observer", "lti_controller", "_pid_control"} <= names["complete"]
    assert not {"linear_observer", "lti_controller", "_pid_control"} & names["core"]


def test_the_background_compile_takes_the_plan_of_the_build_its_process_runs_first(
        monkeypatch, tmp_path):
    """A process that started a background compile names the build it runs first
    (jit.BUILD_FILE); the background process takes that build's plan, and after the laws
    loads that build before it compiles the other."""
    monkeypatch.setattr(warm, "cache_dir", lambda: str(tmp_path))
    monkeypatch.setenv(jit.ENV_FOR, "4242")
    assert warm._announced() is None                     # (not said yet)
    assert warm._callers_build_first() == warm.BUILDS
    path = tmp_path / jit.BUILD_FILE.format(pid=4242)
    for build in warm.BUILDS:
        path.write_text(build)
        assert warm._announced() == build
        # (the background process loads the caller's build first, then the other)
        order = warm._callers_build_first()
        assert sorted(order) == sorted(warm.BUILDS) and order[0] == build
    path.write_text("neither")
    assert warm._announced() is None
    # the kernel writes it at its first call, where this process started the compile
    monkeypatch.setattr(jit, "_started", [0])
    monkeypatch.setattr(jit, "lock_path", lambda d: str(tmp_path / "tick_range.lock"))
    kernel._announce(True)
    assert (tmp_path / jit.BUILD_FILE.format(pid=os.getpid())).read_text() == "complete"
    monkeypatch.setattr(jit, "_started", [])
    (tmp_path / jit.BUILD_FILE.format(pid=os.getpid())).unlink()
    kernel._announce(None)                               # (no background: nothing)
    assert not (tmp_path / jit.BUILD_FILE.format(pid=os.getpid())).exists()


class _FakeLaw:
    """A law of a plan for laws_backwards: records its compile, or finds it in the cache
    (compiled by the other process)."""

    def __init__(self, name, order, cached=False):
        self.name, self.order, self.cached = name, order, cached
        self.overloads = {}
        self.stats = type("S", (), {"cache_hits": {}})()

    def compile(self, sig):
        if self.cached:
            self.stats.cache_hits[sig] = 1
        else:
            self.order.append(self.name)
        self.overloads[sig] = object()


def _fake_plan(monkeypatch, tmp_path, names, shared, cached=()):
    order = []
    laws = {n: _FakeLaw(n, order, cached=n in cached) for n in names}
    sig = (numba.types.float64,)
    monkeypatch.setattr(warm, "plan", lambda build="core": [(laws[n], sig) for n in names])
    monkeypatch.setattr(warm, "shared",
                        lambda build="core", entries=None: [(laws[n], sig) for n in shared])
    monkeypatch.setattr(warm, "_announced", lambda: None)
    monkeypatch.setattr(jit, "lock_path", lambda law, s=None: str(tmp_path / f"{law.name}.lock"))
    monkeypatch.setattr(jit, "_in_cache", lambda law, s: law.cached)
    return order


def test_the_background_compiles_the_shared_laws_first_then_walks_back_to_the_other(
        monkeypatch, tmp_path):
    """laws_backwards: the plan's shared laws first (a law near the end calls them, the
    other process needs them near the start), from the last, then the plan from its
    end backwards until a law the other process compiled (a cache hit) or is compiling
    (its lock held); a shared law the other process has is passed over, not a stop."""
    names = ["a", "b", "c", "d", "e", "f"]
    order = _fake_plan(monkeypatch, tmp_path, names, shared=["b", "c"], cached=["d"])
    assert warm.laws_backwards() == 4
    assert order == ["c", "b", "f", "e"]        # (d: compiled by the other: met)
    # a shared law being compiled by the other process (its lock held) is skipped
    order = _fake_plan(monkeypatch, tmp_path, names, shared=["a", "b"])
    with jit.cache_lock(str(tmp_path / "a.lock")), jit.cache_lock(str(tmp_path / "d.lock")):
        assert warm.laws_backwards() == 3
    assert order == ["b", "f", "e"]             # (d: being compiled by the other: met)


def test_the_plans_shared_laws_are_laws_of_the_plan():
    """Each build's shared laws (compile_plan's _SHARED) are in its plan, the plant's RK4
    stages among the core build's (the sensors' derivative and the RK4 substep call
    them)."""
    for build in warm.BUILDS:
        laws = {id(law) for law, _ in warm.plan(build)}
        shared = warm.shared(build)
        assert shared and all(id(law) in laws for law, _ in shared)
    assert compiled._stage_lanes in [law for law, _ in warm.shared("core")]


_FIRST = r"""
import json, os
from twipkit.model import load_model
from twipkit.control.factory import build_controller, build_estimator
from twipkit.sim.engine import simulate, warm, jit
from twipkit.sim.sensors import Gyro, Accelerometer, WheelEncoders
at_import = list(jit._started)      # (the engine imported, nothing compiled yet)
m = load_model("muhammad2013")
c = build_controller(m, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0, "psi": 1.0}}, 1e-3)
s = [Gyro(rate_hz=None, noise_std=0.01, seed=1),
     Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.02, seed=2),
     WheelEncoders(rate_hz=None, counts_per_rev=1024)]
e = build_estimator(m, {"kind": "complementary", "a": 0.98}, 1e-3,
                    ("gyro_pitch", "gyro_yaw", "accel_forward", "accel_up", "wheel_left",
                     "wheel_right"))
r = simulate(m, c, duration=0.005, x0=[0, 0, 0, 0, 0.05, 0], sensors=s, estimator=e)
try:
    os.waitpid(-1, os.WNOHANG)
    children = True
except ChildProcessError:
    children = False
from twipkit.sim.engine import compiled, kernel, laws as L
laws = warm.plan()
complete_only = [L.lti_controller, L.pure_pursuit, L.linear_observer, L.linear_rhs,
                 compiled._pid_control, compiled._actuate_pwm, kernel._rk4_linear]
print(json.dumps({"kernel": r.kernel, "started": jit._started, "children": children,
                  "complete_only": sum(len(f.overloads) for f in complete_only),
                  "at_import": at_import,
                  "misses": sum(kernel.tick_range.stats.cache_misses.values()),
                  "laws_loaded": sum(sum(law.stats.cache_hits.values()) for law, _ in laws),
                  "laws_compiled": sum(sum(law.stats.cache_misses.values())
                                       for law, _ in laws),
                  "cache": warm.cache_dir()}))
"""

_LATER = r"""
import json
from twipkit.model import load_model
from twipkit.control.factory import build_controller
from twipkit.sim.actuators import TorqueActuator
from twipkit.sim.engine import simulate, warm, kernel, jit
assert warm.wait_background(600.0)
m = load_model("muhammad2013")
sf = build_controller(m, {"kind": "conventional"}, 1e-3)
r1 = simulate(m, sf, duration=0.005, x0=[0, 0, 0, 0, 0.05, 0])
r2 = simulate(m, sf, duration=0.005, x0=[[0, 0, 0, 0, 0.05, 0]] * 40)
pid = build_controller(m, {"kind": "pid", "gains": {"kp": 60.0, "ki": 0.0, "kd": 4.0},
                           "units": "si"}, 1e-3)
r3 = simulate(m, pid, duration=0.005, x0=[0, 0, 0, 0, 0.05, 0],
              actuator=TorqueActuator(torque_limit=5.0, time_constant=0.01))
out = {"kernels": [r1.kernel, r2.kernel, r3.kernel], "started": jit._started}
d = kernel.tick_range
out["tick"] = [sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values())]
print(json.dumps(out))
"""


def _python(script, env):
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=900, check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_after_a_first_run_on_an_empty_cache_any_later_run_loads_the_kernel(tmp_path):
    """End to end in fresh processes on an empty cache: the first run's import of the
    engine starts the background process (the cache lacks the tick kernel), the run
    (sensors and a filter) compiles the kernel; the background process compiles the tick
    kernel's laws from the end of their order (the first run loads those: numba's cache
    hits); a later process runs other combinations of laws (ideal state feedback on one
    robot and on a batch in threads: the core build; a PID under a lagged torque limit:
    the complete build, which the background process compiled after the core one) and
    loads the kernel from the cache for all: hits, no compile."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": SRC}
    env.pop(jit.ENV_OPT_OUT, None)
    env.pop(jit._ENV_WORKER, None)
    first = _python(_FIRST, env)
    assert first["kernel"] == "compiled"
    assert first["misses"] == 1                 # compiled here: the cache was empty
    assert first["at_import"] == [0]            # started at the engine's import ...
    assert first["started"] == [0]              # (once) the launcher exited cleanly ...
    assert first["children"] is False           # ... and left no child process behind
    # the laws split between the two processes: this one compiled some, and loaded the
    # ones the background process compiled first (it starts within a second or two of a
    # compile of about 20 s of CPU)
    assert first["laws_compiled"] >= 1 and first["laws_loaded"] >= 1, first
    # the core build's compile never met the laws it leaves out (kernel.complete_build)
    assert first["complete_only"] == 0, first
    later = _python(_LATER, env)
    assert later["kernels"] == ["compiled"] * 3
    assert later["tick"][0] >= 2 and later["tick"][1] == 0, later      # (both builds)
    assert later["started"] == []               # nothing compiled: no background either
    log = Path(first["cache"], "twipkit-precompile.log").read_text()
    assert "tick-laws: " in log and "failed" not in log, log
    assert "tick (core build): " in log and "tick (complete build): compiled" in log, log


def test_twip_precompile_compiles_or_loads_every_kernel_and_says_where(monkeypatch):
    from tests.cli_here import twip_here

    monkeypatch.setattr(jit, "_started", [])
    got = twip_here("precompile")
    assert got.returncode == 0, got.stderr
    lines = got.stdout.splitlines()
    n = len(warm.KERNELS) * len(warm.BUILDS)
    assert list(warm.KERNELS) == ["tick"]
    assert [ln.split(":")[0] for ln in lines[:n]] == ["tick (core build)",
                                                      "tick (complete build)"]
    assert all(("compiled in" in ln) or ("loaded from the cache in" in ln)
               for ln in lines[:n])
    assert lines[n] == f"cache: {warm.cache_dir()}"
    assert jit._started == [0]          # all in the foreground: no background process
    for name in warm.KERNELS:           # each kernel's builds in this process now
        assert len(warm._entry(name).signatures) == len(warm.BUILDS)
