"""The kernels' compiled code: every kernel compiled once per machine, in the background
where it can.

The engine has one compiled entry point (:data:`KERNELS`): the tick kernel, in every
configuration. numba compiles it, and each law it calls, on first use and caches the machine
code on disk (``cache=True``); a later process loads it. The first compile in a process
starts a background process (:func:`twipkit.sim.engine.jit.entry_compiling`) that compiles
the tick kernel's shared laws, then its laws from the end of their compile order
(:func:`laws_backwards`) into the
same cache, on another core while this one compiles from the start, and goes on after this
process ends: any later run loads from the cache. Where the cache lacks the tick kernel, the
import of its module starts that process already
(:func:`twipkit.sim.engine.jit.kernel_defined`), so it works while the caller builds its
model, controller and sensors.

* The background process is detached (its own session, reparented to init: no zombie),
  runs at lower priority (``nice``), and compiles by running a tiny scenario of each
  kernel through :func:`~twipkit.sim.engine.simulate` (:func:`warm_up`), so it compiles
  exactly what a real run of that kernel would.
* Every compile holds a file lock beside the function's cache files, one per signature
  (:func:`twipkit.sim.engine.jit.cache_lock`): a process that needs a function another
  process is compiling for the same signature waits for it and loads it; two signatures
  (the tick kernel's two builds) compile at once in two processes. After the laws, the
  background process loads the build its caller runs first (compiled by the caller) and
  then compiles the other (:func:`_callers_build_first`). numba writes each cache file
  whole (a temporary file renamed into place), so a compile killed half way leaves no
  broken cache.
* The background process holds a shared lock on ``twipkit-precompile.busy`` in the cache
  directory while it runs (:func:`wait_background` waits for it), and appends what it did to
  ``twipkit-precompile.log`` there.
* ``TWIPKIT_PRECOMPILE=0`` in the environment: no background compile (each kernel is
  compiled on its own first use). ``twip precompile`` compiles every kernel in the
  foreground (:func:`precompile`), for an image or a CI cache.

The numbers do not depend on any of this: the same functions, compiled with the same
options, wherever they are compiled.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

from twipkit.sim.engine import jit
from twipkit.sim.engine.jit import ENV_OPT_OUT, KERNELS

__all__ = ["ENV_OPT_OUT", "KERNELS", "cache_dir", "precompile", "wait_background",
           "warm_up"]


def _entry(name: str) -> Any:
    import importlib

    module, attr = KERNELS[name]
    return getattr(importlib.import_module(module), attr)


def cache_dir() -> str | None:
    """The directory of the kernels' numba cache (``NUMBA_CACHE_DIR``'s tree, else
    ``__pycache__`` beside the engine's sources or numba's per-user cache); None where
    numba cannot cache (no writable place, or ``NUMBA_DISABLE_JIT=1``)."""
    path = jit.lock_path(_entry("tick"))
    return None if path is None else os.path.dirname(path)


def wait_background(timeout: float = 600.0) -> bool:
    """Wait until no background compile runs on this cache (its busy lock is free);
    returns False after ``timeout`` seconds."""
    path = cache_dir()
    if path is None:
        return True
    with jit.cache_lock(os.path.join(path, jit._BUSY), timeout=timeout) as held:
        return held


# --------------------------------------------------------------------------- warm-ups
BUILDS = ("core", "complete")
"""The tick kernel's two builds (:func:`twipkit.sim.engine.kernel.complete_build`), in the
order a warm-up compiles them."""


def _scenario(build: str) -> None:
    """A tiny run of the tick kernel's ``build`` through
    :func:`~twipkit.sim.engine.simulate` (its arguments made as every run makes them, so
    the same compiled signature)."""
    from twipkit.control.pid import ControllerUnits, PIDBalanceController, PIDGains
    from twipkit.control.scheduled import conventional_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import simulate

    m = load_model("muhammad2013")
    if build == "core":
        c = conventional_controller(m, dt=1e-3)     # (Muhammad et al. 2013's single gain)
    else:       # (a PID controller runs on the complete build)
        c = PIDBalanceController(dt=1e-3, balance=PIDGains(kp=60.0, kd=6.0),
                                 units=ControllerUnits.si())
    x0 = [0.0, 0.0, 0.0, 0.0, 0.05, 0.0]
    # (every configuration of a build compiles its one signature; this one, with a
    # computation delay, is the one compile_plan.py was recorded on)
    r = simulate(m, c, duration=2e-3, x0=x0, delay_ticks=1)
    if r.kernel != "compiled":  # pragma: no cover - the engine's dispatch changed
        raise RuntimeError(f"the {build!r} warm-up ran {r.kernel!r}, not the tick kernel")


def warm_up(name: str, builds: Iterable[str] = BUILDS) -> list[dict[str, Any]]:
    """Compile (or load) kernel ``name`` (:data:`KERNELS`) in this process, each of its
    ``builds`` in turn (:data:`BUILDS`): per build what it did (``compiled``: numba
    compiled the entry point here, else it was loaded from the cache), wall and CPU
    seconds."""
    entry = _entry(name)
    rows = []
    for build in builds:
        misses = sum(entry.stats.cache_misses.values())
        t0, c0 = time.perf_counter(), time.process_time()
        _scenario(build)
        rows.append({"kernel": f"{name} ({build} build)",
                     "compiled": sum(entry.stats.cache_misses.values()) > misses,
                     "wall_s": time.perf_counter() - t0,
                     "cpu_s": time.process_time() - c0})
    return rows


def precompile(kernels: Iterable[str] | None = None,
               report: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Compile (or load) every kernel in this process (``twip precompile``): one
    :func:`warm_up` each, ``report`` called with each build's result."""
    jit._started.append(0)      # (no background compile: this process compiles them all)
    out = []
    for name in KERNELS if kernels is None else kernels:
        for row in warm_up(name):
            out.append(row)
            if report is not None:
                report(row)
    return out


# --------------------------------------------------------------------------- the tick laws
# The tick kernel's first compile is one long chain on one core: numba types tick_range
# and compiles each law it calls where the typing first meets it (each law's own typing,
# lowering and LLVM passes), then lowers tick_range and optimises the whole. The laws'
# part (about two thirds) can run elsewhere: the background process compiles the laws
# from the *end* of that order backwards (the signatures each law is compiled for, in the
# order numba starts them: twipkit.sim.engine.compile_plan), while this process works
# forward from the start; each law compiles under its lock (jit.cache_lock), so where they
# meet one loads what the other compiled. The background stops at the first law it finds
# compiled (or being compiled) by the other. Before that it compiles the *shared* laws, the
# few that a law near the end calls and the forward walk needs near the start (the plant's
# RK4 stages: the sensors' derivative and the RK4 substep): walking backwards it would
# compile them inside the late law, while the forward walk waited for them (measured:
# about 1 s of the run's first compile spent waiting, with the other core busy).
TICK_LAWS = "tick-laws"
"""The background job name of the tick kernel's laws (:func:`laws_backwards`)."""

_ENGINE_MODULES = ("twipkit.sim.engine.kernel", "twipkit.sim.engine.compiled",
                   "twipkit.sim.engine.laws", "twipkit.sim.engine.rng",
                   "twipkit.sim.engine.elementary")


def _engine_laws() -> dict[int, tuple[str, str]]:
    """id(law) -> (module, name) of every law in the engine's modules (not one with
    ``*args``: numba's compile signature of it is not the one it is called with)."""
    import importlib
    import inspect

    out: dict[int, tuple[str, str]] = {}
    for module in _ENGINE_MODULES:
        for attr, obj in vars(importlib.import_module(module)).items():
            if isinstance(obj, jit._Law) and not any(
                    p.kind is p.VAR_POSITIONAL
                    for p in inspect.signature(obj.py_func).parameters.values()):
                out.setdefault(id(obj), (module, attr))
    return out


def _numba_type(text: str) -> Any:
    """A numba type from its ``repr`` (the plan's: arrays, tuples, scalars, literals)."""
    import re

    from numba.core import types

    text = re.sub(r"Literal\[int\]\((-?\d+)\)", r"IntegerLiteral(\1)", text)
    text = re.sub(r"Literal\[bool\]\((True|False)\)", r"BooleanLiteral(\1)", text)
    return eval(text, {"__builtins__": {}}, vars(types))   # (the plan file's own text)


def record_plan(build: str = "core") -> tuple[list[tuple[str, str, tuple[str, ...]]],
                                              list[tuple[str, str]]]:
    """Compile the tick kernel here (on an empty cache: ``--write-plan`` runs it in a fresh
    process) and return each law's compile, in the order numba starts them: (module,
    name, the argument types' ``repr``); and the laws of those with more than one caller
    among the tick kernel and its laws, in the same order, (module, name): the *shared*
    laws (:func:`laws_backwards`).

    A law's callers are the compiled functions whose code links the law's (numba's
    ``_linking_libraries`` of a library: where another numba lacks it, no law is shared,
    and the background compile only walks backwards)."""
    from numba.core import event

    names = _engine_laws()
    rows: list[tuple[str, str, tuple[str, ...]]] = []
    seen: list[tuple[Any, Any]] = []

    class Record(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            d = ev.data["dispatcher"]
            if id(d) in names:
                rows.append((*names[id(d)], tuple(repr(a) for a in ev.data["args"])))
                seen.append((d, ev.data["args"]))

        def on_end(self, ev: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", Record()):
        _scenario(build)
    callers: dict[int, int] = {}
    try:
        libraries = [law.overloads[tuple(args)].library for law, args in seen]
        libraries += [cres.library for cres in _entry("tick").overloads.values()]
        mine = {id(lib): k for k, lib in enumerate(libraries[:len(seen)])}
        for lib in libraries:
            for callee in {mine.get(id(c)) for c in lib._linking_libraries} - {None}:
                callers[callee] = callers.get(callee, 0) + 1
    except (AttributeError, KeyError):   # pragma: no cover - another numba's internals
        callers = {}
    shared = [rows[k][:2] for k in range(len(rows)) if callers.get(k, 0) > 1]
    return rows, shared


def write_plan(path: str | None = None) -> str:
    """Record each build's law plan in a fresh process on an empty cache of its own and
    write them as :mod:`twipkit.sim.engine.compile_plan` (``--write-plan``)."""
    import json
    import subprocess
    import tempfile

    import numba

    target = path or os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                  "compile_plan.py")
    plans = {}
    for build in BUILDS:
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache, ENV_OPT_OUT: "0"}
            code = ("import json; from twipkit.sim.engine import warm; "
                    f"print(json.dumps(warm.record_plan({build!r})))")
            out = subprocess.run([sys.executable, "-c", code], capture_output=True,
                                 text=True, env=env, check=True).stdout
            plans[build] = json.loads(out.strip().splitlines()[-1])
    lines = ['"""The tick kernel\'s laws in the order numba starts compiling them, each with the',
             "argument types it is compiled for, for each build, and the laws of those that more",
             "than one compiled function calls (``_SHARED``; generated: ``python -m",
             "twipkit.sim.engine.warm --write-plan``; tests/test_engine_warm.py checks it is",
             "current). The background compile (:mod:`twipkit.sim.engine.warm`) compiles the",
             "shared laws of the build its process runs first, then its laws from the end",
             "backwards.",
             '"""', "", f"NUMBA = {numba.__version__!r}"]
    for build in BUILDS:
        rows, shared = plans[build]
        lines += ["", f"{_PLAN_NAMES[build]} = ("]
        for module, attr, args in rows:
            lines.append(f"    ({module!r}, {attr!r}, (")
            lines.extend(f"        {a!r}," for a in args)
            lines.append("    )),")
        lines.append(")")
        lines += ["", f"{_PLAN_NAMES[build]}_SHARED = ("]
        lines.extend(f"    ({module!r}, {attr!r})," for module, attr in shared)
        lines.append(")")
    if max(len(line) for line in lines) > 100:
        lines[10:10] = ["# ruff: noqa: E501  (a type's repr is one string)", ""]
    with open(target, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return target


_PLAN_NAMES = {"core": "TICK_LAWS", "complete": "TICK_LAWS_COMPLETE"}


def plan(build: str = "core") -> list[tuple[Any, tuple[Any, ...]]]:
    """(law, signature) of the ``build``'s plan in :mod:`twipkit.sim.engine.compile_plan`,
    in its order (under another numba than the one that wrote it, a type may read
    differently: that law is left out, or compiled for a signature the kernel does not
    use; time lost, nothing else)."""
    import importlib

    from twipkit.sim.engine import compile_plan

    out = []
    for module, attr, args in getattr(compile_plan, _PLAN_NAMES[build], ()):
        try:
            law = getattr(importlib.import_module(module), attr)
            out.append((law, tuple(_numba_type(a) for a in args)))
        except Exception:   # a law renamed or removed since: the foreground compiles it
            continue
    return out


def shared(build: str = "core", entries: list[tuple[Any, tuple[Any, ...]]] | None = None,
           ) -> list[tuple[Any, tuple[Any, ...]]]:
    """(law, signature) of the ``build``'s shared laws (:func:`record_plan`), in the plan's
    order: those of ``entries``, the build's :func:`plan` (made here where not given)."""
    import importlib

    from twipkit.sim.engine import compile_plan

    keep = {id(getattr(importlib.import_module(module), attr, None)) for module, attr in
            getattr(compile_plan, _PLAN_NAMES[build] + "_SHARED", ())}
    return [(law, sig) for law, sig in (plan(build) if entries is None else entries)
            if id(law) in keep]


def _compiling_elsewhere(law: Any, sig: tuple[Any, ...]) -> bool:
    """Whether another process holds the lock of ``law``'s compile for ``sig`` now."""
    with jit.cache_lock(jit.lock_path(law, sig), timeout=0.0) as free:
        return not free


def _announced() -> str | None:
    """The build the process this background compile works for runs first, once it has
    said so (``kernel.BUILD_FILE``), else None."""
    pid, path = os.environ.get(jit.ENV_FOR), cache_dir()
    if not pid or path is None:
        return None
    try:
        with open(jit.build_file(path, pid), encoding="utf-8") as f:
            build = f.read().strip()
    except OSError:
        return None
    return build if build in BUILDS else None


def _callers_build_first() -> tuple[str, ...]:
    """:data:`BUILDS`, the one the process this background compile works for runs first
    (:func:`_announced`) first: that process compiles it, and this one waits for it and
    loads it, then compiles the other. Compiling the other build at the same time as the
    caller compiles its own (each signature has a lock of its own: jit.lock_path) had the
    other build ready about 9 s sooner, but the two compiles share the machine's caches
    and memory, and the caller's first run measured 0.7-1.0 s longer on average (within
    the machine's spread; benchmarks/README.md, session 12): the first run comes first."""
    first = _announced()
    return tuple(sorted(BUILDS, key=lambda build: build != first))


def laws_backwards() -> int:
    """Compile the plan's shared laws (:func:`shared`), then its laws from the end
    backwards until meeting a law another process compiled or is compiling (module
    comment); returns how many were compiled here.

    The plan is the core build's until the process this one works for says it runs the
    complete build first (:func:`_announced`, asked before each law: it says so at its
    first run, usually while this process compiles its first law or two), then the
    complete build's, from its end (the laws compiled meanwhile are skipped)."""
    plans = {build: plan(build) for build in BUILDS}
    build, left = "core", {b: len(p) for b, p in plans.items()}
    done = 0
    if _announced() == "complete":
        build = "complete"
    # the shared laws first: the backward walk would compile one where a law near the end
    # calls it (the plant's RK4 stages under the RK4 substep), while the other process
    # needs it near the start (the sensors' derivative) and would wait for it here. The
    # last one first, as the walk goes: the other process, which meets them in the plan's
    # order, compiles itself the first ones it meets before this process is there
    for law, sig in reversed(shared(build, plans[build])):
        if not (sig in law.overloads or jit._in_cache(law, sig)
                or _compiling_elsewhere(law, sig)):
            law.compile(sig)
            done += 1
    while True:
        if build == "core" and _announced() == "complete":
            build = "complete"
        left[build] -= 1
        if left[build] < 0:
            break
        law, sig = plans[build][left[build]]
        if sig in law.overloads:
            continue
        if _compiling_elsewhere(law, sig):
            break           # the other process compiles it now: met
        hits = sum(law.stats.cache_hits.values())
        law.compile(sig)
        if sum(law.stats.cache_hits.values()) > hits:
            break           # compiled by the other process already: met
        done += 1
    return done


def _background(kernels: list[str]) -> None:
    """The background process: compile ``kernels``, log a line each (the tick kernel's
    laws at the caller's priority: the caller waits for them; the rest niced)."""
    path = cache_dir()
    log = None if path is None else os.path.join(path, jit._LOG)

    def write(line: str) -> None:
        if log is not None:
            with open(log, "a", encoding="utf-8") as f:
                f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} pid {os.getpid()} {line}\n")

    niced = False
    for name in kernels:
        if name != TICK_LAWS and not niced:
            niced = True
            try:
                os.nice(10)
            except OSError:   # pragma: no cover - not permitted: same priority
                pass
        try:
            if name == TICK_LAWS:
                t0, c0 = time.perf_counter(), time.process_time()
                n = laws_backwards()
                write(f"{name}: {n} compiled in {time.perf_counter() - t0:.1f} s "
                      f"({time.process_time() - c0:.1f} s CPU)")
                continue
            for row in warm_up(name, _callers_build_first()):
                write(f"{row['kernel']}: {'compiled' if row['compiled'] else 'loaded'} "
                      f"in {row['wall_s']:.1f} s ({row['cpu_s']:.1f} s CPU)")
        except Exception as exc:  # logged; the kernel compiles on first use
            write(f"{name}: failed: {type(exc).__name__}: {exc}")
    write(f"done, process CPU {time.process_time():.1f} s")
    if path is not None and os.environ.get(jit.ENV_FOR):
        with contextlib.suppress(OSError):   # (the build the caller announced)
            os.remove(jit.build_file(path, os.environ[jit.ENV_FOR]))


if __name__ == "__main__":
    if sys.argv[1:2] == ["--background"]:
        _background([k for k in sys.argv[2:] if k in KERNELS or k == TICK_LAWS])
    elif sys.argv[1:2] == ["--write-plan"]:
        print(f"wrote {write_plan()}")
