"""The engine's laws compiled for compiled callers only (twipkit.sim.engine.jit)."""

import re

import numba
import numpy as np
import pytest
from numba import njit
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

from twipkit.sim.engine import compiled, jit, kernel, laws, rng

pytestmark = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="the plain path has no "
                                "dispatchers to mark")


def test_the_kernels_laws_are_marked_and_their_entry_points_are_not():
    for law in (compiled._control, compiled._pid_control, compiled._stage_lanes,
                compiled._rk4_lanes, kernel.sense, kernel._derivative,
                laws.tilt_odometry_lanes, rng.normals4):
        assert isinstance(law, jit._Law), law
        assert law.targetoptions["no_cpython_wrapper"]
    # the laws and helpers run per lane inside those: inlined by LLVM (jit.inlined), not
    # by numba's inline="always" (typed again at every call site)
    for small in (compiled._actuate, compiled._state_feedback, compiled._f_lane,
                  kernel._six, laws.gyro, laws.lowpass, rng.philox4x32, rng._round):
        assert isinstance(small, jit._Inlined), small
    for entry in (kernel.tick_range, rng.normals_rows):
        assert type(entry) is jit._Entry, entry      # (compiles under its file lock)
        assert not entry.targetoptions.get("no_cpython_wrapper", False)


def test_a_marked_law_called_from_python_runs_its_cached_twin_with_the_same_numbers():
    x = np.linspace(-3.0, 3.0, 7)
    got = [compiled._clip(v, -1.0, 2.0) for v in x]
    assert got == [compiled._clip.py_func(v, -1.0, 2.0) for v in x]
    twin = compiled._clip.__dict__["_twin"]
    assert twin.py_func.__qualname__ == "_clip" + jit._TWIN_SUFFIX   # its own cache files
    assert not isinstance(twin._cache, NullCache)
    assert not twin.targetoptions.get("no_cpython_wrapper", False)


def test_compiled_callers_marks_a_namespace_except_its_entries():
    def plus_one(x):
        return x + 1.0

    def twice(x):
        return 2.0 * x

    ns = {"__name__": "tests.fake_laws", "plus_one": njit(plus_one), "twice": njit(twice),
          "not_a_law": 3}
    jit.compiled_callers(ns, entries=("twice",))
    assert isinstance(ns["plus_one"], jit._Law)
    assert type(ns["twice"]) is jit._Entry
    law = ns["plus_one"]

    @njit
    def caller(x):
        return law(x) * 3.0

    assert caller(1.0) == 6.0        # the compiled caller: the law without its wrappers
    assert law.signatures             # compiled for the caller
    assert law(1.0) == 2.0            # from Python: the twin
    assert "_twin" in law.__dict__
    # a law compiled already keeps what it was compiled with
    done = njit(twice)
    done(1.0)
    ns2 = {"__name__": "tests.fake_laws2", "done": done}
    jit.compiled_callers(ns2)
    assert type(ns2["done"]) is CPUDispatcher


def _fma_candidate(a, b, c):
    return a * b + c


def test_an_inlined_function_is_compiled_with_each_callers_flags_and_inlined_by_llvm():
    f = jit.inlined(error_model="numpy")(_fma_candidate)

    @njit(fastmath=False)
    def ieee(a, b, c):
        return f(a, b, c)

    @njit(fastmath={"contract"})
    def fast(a, b, c):
        return f(a, b, c)

    # IEEE first, then fastmath: the second caller must not get the first one's code
    assert ieee(1.5, 2.0, 0.25) == 3.25
    assert fast(1.5, 2.0, 0.25) == 3.25

    def body(disp):     # the caller's own function in its optimised module
        ir = disp.inspect_llvm(disp.signatures[0])
        name = disp.py_func.__name__
        start = next(m.start() for m in re.finditer(r"^define .*$", ir, re.M)
                     if f"{len(name)}{name}B" in m.group() and "cpython" not in m.group()
                     and "@cfunc" not in m.group())
        return ir[start:ir.index("\n}", start)]

    ieee_ir, fast_ir = body(ieee), body(fast)
    for code in (ieee_ir, fast_ir):
        assert "fmul" in code and "_fma_candidate" not in code   # inlined: no call left
    assert "contract" not in ieee_ir            # the IEEE caller's code is IEEE
    assert "fmul contract" in fast_ir           # the fastmath caller's carries its flags


def test_an_inlined_function_called_from_python_runs_a_cached_twin():
    f = jit.inlined(error_model="numpy")(_fma_candidate)
    assert f(1.5, 2.0, 0.25) == _fma_candidate(1.5, 2.0, 0.25)
    twin = f.__dict__["_twin"]
    assert twin.py_func.__qualname__ == "_fma_candidate" + jit._TWIN_SUFFIX
    assert twin.signatures


def test_the_elementary_functions_are_inlined_by_llvm():
    from twipkit.sim.engine import elementary

    for fn in (elementary.sincos, elementary.atan2, elementary.log_pos,
               elementary.sincos_turns53):
        assert isinstance(fn, jit._Inlined), fn


def test_a_law_makes_no_machine_code_of_its_own_and_its_caller_links_it():
    """A law's compile stops before machine code (jit._LinkOnlyLibrary): its compiled
    callers link its optimised module and make their own; the execution engine holds no
    code of the law (a stub of its environment pointer only), and the caller's numbers
    are the law's."""
    def cube(x):
        return x * x * x

    ns = {"__name__": "tests.fake_link_only", "cube": njit(cube)}
    jit.compiled_callers(ns)
    law = ns["cube"]

    @njit
    def caller_jit(x):
        return law(x) + 1.0

    assert caller_jit(1.5) == 1.5 ** 3 + 1.0
    cres = law.overloads[law.signatures[0]]
    assert isinstance(cres.library, jit._LinkOnlyLibrary)
    engine = cres.library.codegen._engine
    assert not engine.is_symbol_defined(cres.fndesc.mangled_name)    # no code made
    assert engine.is_symbol_defined(cres.fndesc.env_name)            # (its stub)
    assert cres.fndesc.mangled_name in str(cres.library._get_module_for_linking())
    # the caller made its own code from the law's module
    assert caller_jit.overloads[caller_jit.signatures[0]].library.get_pointer_to_function(
        caller_jit.overloads[caller_jit.signatures[0]].fndesc.llvm_cpython_wrapper_name)


_LINK_ONLY_MODULE = '''
from numba import njit
from twipkit.sim.engine import jit


@njit(cache=True)
def cube(x):
    return x * x * x


@njit(cache=True)
def caller(x):
    return cube(x) + 1.0


jit.compiled_callers(globals(), entries=("caller",))
'''

_LINK_ONLY_RUN = '''
import json, sys
from numba import float64
import link_only_laws as m
if sys.argv[1] == "law":
    m.cube.compile((float64,))
    out = {}
else:
    out = {"caller": m.caller(1.5)}
out.update(law=[sum(m.cube.stats.cache_hits.values()), sum(m.cube.stats.cache_misses.values())],
           entry=[sum(m.caller.stats.cache_hits.values()),
                  sum(m.caller.stats.cache_misses.values())],
           library=[type(c.library).__name__ for c in m.cube.overloads.values()])
print(json.dumps(out))
'''


def test_a_law_without_machine_code_is_cached_and_a_later_processs_caller_links_it(
        tmp_path):
    """The cache across processes (jit._LinkOnlyLibrary): a process compiles a law alone
    (the background compile's part); a later process compiling a caller of the law loads
    the law from the cache (a hit, no compile) and links it, with the right numbers; a
    third loads both."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "link_only_laws.py").write_text(_LINK_ONLY_MODULE)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), src]), jit.ENV_OPT_OUT: "0"}

    def run(what):
        proc = subprocess.run([sys.executable, "-c", _LINK_ONLY_RUN, what], env=env,
                              capture_output=True, text=True, timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.strip().splitlines()[-1])

    first = run("law")
    assert first["law"] == [0, 1] and first["library"] == ["_LinkOnlyLibrary"]
    second = run("caller")
    assert second["caller"] == 1.5 ** 3 + 1.0
    assert second["law"] == [1, 0], second          # loaded: not compiled again
    assert second["entry"] == [0, 1], second        # the caller compiled, linking it
    third = run("caller")
    assert third["caller"] == 1.5 ** 3 + 1.0 and third["entry"] == [1, 0], third
    assert third["law"] == [0, 0], third    # (the caller's code holds the law's)


def test_the_engines_compile_flags_are_numbas_with_the_same_identity():
    """jit._Flags reads the options' values directly (numba hashes and compares a compile's
    flags at every call it types); its values, hash and equality are numba's."""
    from numba.core.compiler import Flags
    from numba.core.targetconfig import TargetConfig

    f = Flags()
    f.error_model = "numpy"
    f.forceinline = True
    f.fastmath = {"nsz", "contract"}
    fast = jit._Flags(f)
    assert fast.values() == TargetConfig.values(f) == TargetConfig.values(fast)
    assert hash(fast) == hash(f) and fast == f and f == fast
    f.nrt = True        # a copy, as numba's own copy is
    assert fast != f and jit._Flags(f) == f
    # every engine function compiles under them (its Python twin under numba's own)
    for fn in (kernel.tick_range, kernel.sense, compiled._control, laws.tilt_odometry_lanes):
        assert type(fn._compiler) is jit._FastFlagsCompiler
    assert type(jit._twin(kernel.sense)._compiler) is not jit._FastFlagsCompiler
