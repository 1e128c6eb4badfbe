"""The kernels' compiled code: every kernel compiled once per machine, the ones a run does
not need compiled in the background.

The engine has three compiled entry points (:data:`KERNELS`): the tick kernel (every
configuration), the block kernel for ideal state feedback on one block of robots, and the
same over many blocks in parallel. numba compiles each on its first use and caches its
machine code on disk (``cache=True``); a later process loads it. So that the first run that
needs *another* kernel does not compile it then, the first compile of any kernel in a
process starts a background process (:func:`entry_compiling`) that compiles the others
into the same cache, on another core while this one compiles its own, and goes on after
this process ends: any later run, of any kernel, loads from the cache.

* The background process is detached (its own session, reparented to init: no zombie),
  runs at lower priority (``nice``), and compiles by running a tiny scenario of each
  kernel through :func:`~twipkit.sim.engine.simulate` (:func:`warm_up`), so it compiles
  exactly what a real run of that kernel would.
* Every compile holds a file lock beside the function's cache files
  (:func:`twipkit.sim.engine.jit.cache_lock`): a process that needs a function another
  process is compiling waits for it and loads it. numba writes each cache file whole (a
  temporary file renamed into place), so a compile killed half way leaves no broken cache.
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

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["KERNELS", "cache_dir", "entry_compiling", "precompile", "wait_background",
           "warm_up"]

ENV_OPT_OUT = "TWIPKIT_PRECOMPILE"
"""Environment variable: ``0`` (or ``no``, ``off``, ``false``) turns the background compile
off."""
_ENV_WORKER = "TWIPKIT_PRECOMPILE_WORKER"   # set in the background process itself
_BUSY = "twipkit-precompile.busy"
_LOG = "twipkit-precompile.log"

KERNELS: dict[str, tuple[str, str]] = {
    "block": ("twipkit.sim.engine.compiled", "_block_ticks"),
    "block-batch": ("twipkit.sim.engine.compiled", "_block_kernel"),
    "tick": ("twipkit.sim.engine.kernel", "tick_range"),
}
"""Kernel name -> (module, entry function); the order the background compiles them in
(shortest first)."""

_started: list[int] = []    # a background compile was started (its launcher's status)


def _entry(name: str) -> Any:
    import importlib

    module, attr = KERNELS[name]
    return getattr(importlib.import_module(module), attr)


def cache_dir() -> str | None:
    """The directory of the tick kernel's numba cache (``NUMBA_CACHE_DIR``'s tree, else
    ``__pycache__`` beside the engine's sources or numba's per-user cache); None where
    numba cannot cache (no writable place, or ``NUMBA_DISABLE_JIT=1``)."""
    from twipkit.sim.engine import jit

    path = jit.lock_path(_entry("tick"))
    return None if path is None else os.path.dirname(path)


def _opted_out() -> bool:
    return os.environ.get(ENV_OPT_OUT, "1").strip().lower() in ("0", "no", "off", "false")


def _kernel_of(dispatcher: Any) -> str | None:
    for name, (module, attr) in KERNELS.items():
        if dispatcher.py_func.__module__ == module and dispatcher.py_func.__name__ == attr:
            return name
    return None


def entry_compiling(dispatcher: Any) -> None:
    """An entry point started compiling (a cache miss, :mod:`twipkit.sim.engine.jit`):
    compile the other kernels in a background process, once per process, unless turned
    off (:data:`ENV_OPT_OUT`) or this is the background process itself."""
    name = _kernel_of(dispatcher)
    if name is None or _started or _opted_out() or os.environ.get(_ENV_WORKER):
        return
    others = [k for k in KERNELS if k != name]
    try:
        _started.append(start_background(others))
    except Exception:   # never fail a run for its background helper
        _started.append(-1)


# a tiny launcher: takes the busy lock (shared), forks a child that starts a new session
# and becomes the background process (keeping the locked descriptor: the lock lives as
# long as it does), and exits at once; so the caller waits only for this launcher, and the
# background process, whose parent is gone, is reaped by init (no zombie)
_LAUNCHER = r"""
import fcntl, os, sys
busy, argv = sys.argv[1], sys.argv[2:]
fd = os.open(busy, os.O_RDWR | os.O_CREAT, 0o666)
fcntl.flock(fd, fcntl.LOCK_SH)
os.set_inheritable(fd, True)
if os.fork() == 0:
    os.setsid()
    null = os.open(os.devnull, os.O_RDWR)
    for k in (0, 1, 2):
        os.dup2(null, k)
    os.execv(argv[0], argv)
os._exit(0)
"""


def start_background(kernels: Iterable[str]) -> int:
    """Start the background compile of ``kernels`` (detached: :data:`_LAUNCHER`); returns
    the launcher's exit status (0)."""
    import twipkit

    busy_dir = cache_dir()
    if busy_dir is None:
        return -1
    os.makedirs(busy_dir, exist_ok=True)
    env = dict(os.environ)
    env[_ENV_WORKER] = "1"
    # the same twipkit as this process, whatever put it on sys.path here
    root = os.path.dirname(os.path.dirname(os.path.abspath(twipkit.__file__)))
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in
                                                 env.get("PYTHONPATH", "").split(os.pathsep)
                                                 if p])
    argv = [sys.executable, "-m", "twipkit.sim.engine.warm", "--background", *kernels]
    proc = subprocess.run([sys.executable, "-c", _LAUNCHER, os.path.join(busy_dir, _BUSY),
                           *argv], env=env, stdin=subprocess.DEVNULL,
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60,
                          check=False)
    return proc.returncode


def wait_background(timeout: float = 600.0) -> bool:
    """Wait until no background compile runs on this cache (its busy lock is free);
    returns False after ``timeout`` seconds."""
    from twipkit.sim.engine import jit

    path = cache_dir()
    if path is None:
        return True
    with jit.cache_lock(os.path.join(path, _BUSY), timeout=timeout) as held:
        return held


# --------------------------------------------------------------------------- warm-ups
def _scenario(name: str) -> None:
    """A tiny run of kernel ``name`` through :func:`~twipkit.sim.engine.simulate` (its
    arguments made as every run makes them, so the same compiled signature)."""
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import simulate

    m = load_model("muhammad2013")
    c = build_controller(m, {"kind": "conventional"}, 1e-3)
    x0 = [0.0, 0.0, 0.0, 0.0, 0.05, 0.0]
    if name == "tick":          # a computation delay: the tick kernel's
        r = simulate(m, c, duration=2e-3, x0=x0, delay_ticks=1)
    elif name == "block":       # one robot, ideal sensing: the block kernel, one block
        r = simulate(m, c, duration=2e-3, x0=x0)
    else:                       # two blocks: the block kernel over blocks in parallel
        r = simulate(m, c, duration=2e-3, x0=[x0] * 33)
    want = "compiled" if name == "tick" else "compiled-block"
    if r.kernel != want:        # pragma: no cover - the engine's dispatch changed
        raise RuntimeError(f"the {name!r} warm-up ran {r.kernel!r}, not {want!r}")


def warm_up(name: str) -> dict[str, Any]:
    """Compile (or load) kernel ``name`` (:data:`KERNELS`) in this process: what it did
    (``compiled``: numba compiled the entry point here, else it was loaded from the
    cache), wall and CPU seconds."""
    entry = _entry(name)
    misses = sum(entry.stats.cache_misses.values())
    t0, c0 = time.perf_counter(), time.process_time()
    _scenario(name)
    return {"kernel": name, "compiled": sum(entry.stats.cache_misses.values()) > misses,
            "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}


def precompile(kernels: Iterable[str] | None = None,
               report: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Compile (or load) every kernel in this process (``twip precompile``): one
    :func:`warm_up` each, ``report`` called with each result."""
    _started.append(0)      # (no background compile: this process compiles them all)
    out = []
    for name in KERNELS if kernels is None else kernels:
        row = warm_up(name)
        out.append(row)
        if report is not None:
            report(row)
    return out


def _background(kernels: list[str]) -> None:
    """The background process: compile ``kernels``, log a line each."""
    try:
        os.nice(10)
    except OSError:   # pragma: no cover - not permitted: same priority
        pass
    path = cache_dir()
    log = None if path is None else os.path.join(path, _LOG)

    def write(line: str) -> None:
        if log is not None:
            with open(log, "a", encoding="utf-8") as f:
                f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} pid {os.getpid()} {line}\n")

    for name in kernels:
        try:
            row = warm_up(name)
            write(f"{name}: {'compiled' if row['compiled'] else 'loaded'} in "
                  f"{row['wall_s']:.1f} s ({row['cpu_s']:.1f} s CPU)")
        except Exception as exc:  # logged; the kernel compiles on first use
            write(f"{name}: failed: {type(exc).__name__}: {exc}")
    write(f"done, process CPU {time.process_time():.1f} s")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--background"]:
        _background([k for k in sys.argv[2:] if k in KERNELS])
