"""How the engine's laws are compiled: without a Python entry point where compiled code calls
them.

numba compiles every ``@njit`` function with a CPython wrapper and a C wrapper: code that
unboxes each argument from Python objects, lowered, optimised and turned into machine code
with the function. A law that the tick loop calls (a sensor, an estimator, a controller, a
stage of the RK4) never needs them there, and over the tick loop's callees they were about
an eighth of its first compile on an empty cache (measured: 3 s of CPU of 22). So
:func:`compiled_callers` marks a module's laws to be compiled without them. Such a law
stays callable from Python (tests, a script): a call from Python goes to its twin, the
same function compiled with the wrappers under cache entries of its own (compiled at the
first such call). The numbers are the same: the same function, the same options.

Nor does a law get machine code of its own (:class:`_LinkOnlyLibrary`): its compiled
callers link its optimised LLVM module and generate their own code from it, so the law's
compile stops after its LLVM passes (measured: about 1 s of CPU of each process's part of
the tick kernel's first compile).

Under ``NUMBA_DISABLE_JIT=1`` the laws are plain Python functions and nothing is marked.

:func:`inlined` is how a small function (an elementary function, a piece of a law) goes
into the loops of its compiled callers: compiled once per set of caller flags and handed to
LLVM to inline (``alwaysinline``), where numba's own ``inline="always"`` copies the
function's numba IR into every call site and types and lowers each copy again (measured on
the tick loop's first compile: the nine call sites of ``sincos`` and the three of
``atan2``/``log_pos``/``sincos_turns53`` cost about 4 s of CPU of 27; the same machine
code either way, so the same numbers).

Every engine function compiles under a file lock beside its cache files, one per
signature (:func:`cache_lock`, :func:`lock_path`): a process that finds a signature missing
from the cache while another process compiles it waits for that compile and loads the
result, rather than compiling it a second time (a test session and a command run at once;
the background compile of :mod:`twipkit.sim.engine.warm`). Two signatures of one function
(the tick kernel's two builds) compile at once in two processes; only their saves into the
function's one cache index take turns, under the function's own lock.

A kernel entry point (:func:`compiled_callers`' ``entries``) that starts compiling starts a
background process that compiles the other kernels (:func:`entry_compiling`,
:mod:`twipkit.sim.engine.warm`); so does the import of the tick kernel's module where the
cache lacks that kernel (:func:`kernel_defined`: the compile then overlaps the caller's
set-up of its first run).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import os
import time
import types
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numba
import numpy as np
from numba import njit
from numba.core import event, sigutils
from numba.core.caching import FunctionCache, NullCache
from numba.core.codegen import JITCodeLibrary
from numba.core.compiler import Compiler, Flags
from numba.core.compiler_lock import global_compiler_lock
from numba.core.dispatcher import _FunctionCompiler
from numba.core.registry import CPUDispatcher

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no file locks (each process compiles)
    fcntl = None  # type: ignore[assignment]

__all__ = ["cache_lock", "compiled_callers", "inlined", "plain_array"]

_NO_ENTRY = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}
_TWIN_SUFFIX = "__from_python"
_LAW_DEFAULTS = {"forceinline": False, "error_model": "numpy"}
"""A law's options where it gives none (:func:`compiled_callers`): the kernels'."""
LOCK_TIMEOUT = 900.0
"""Seconds a compile waits for another process's compile of the same function before it
compiles the function itself (a hung process must not block others for ever)."""
_LOCK_POLL = 0.02       # s between tries of a held lock


def plain_array(a: Any) -> Any:
    """``a`` as a kernel's one compiled signature takes an array: C-contiguous, writable
    and aligned (a copy where it is not; anything else as it is).

    numba types a read-only, strided or unaligned array as another type, and compiles the
    whole kernel again for it (about 20 s for the tick kernel, in every process: the cache
    holds each signature it has seen, but a new one is a new compile). Only for arrays the
    kernel reads: a copy of an array it writes would drop the writes.
    """
    f = getattr(a, "flags", None)
    if f is None or (f.c_contiguous and f.writeable and f.aligned):
        return a
    return np.array(a, order="C", copy=True)


def lock_path(dispatcher: Any, sig: tuple[Any, ...] | None = None) -> str | None:
    """The lock file of a cached numba function: beside its cache index (``NAME.lock`` for
    ``NAME.nbi``), or with ``sig`` (its argument types) the lock of that signature's
    compile (``NAME-HASH.lock``, the hash of numba's cache key for it); None for a function
    without a cache."""
    cache = getattr(dispatcher, "_cache", None)
    if cache is None or isinstance(cache, NullCache):
        return None
    try:
        if sig is None:
            return _lock_file(cache)
        key = cache._index_key(tuple(sig), dispatcher.targetctx.codegen())[:2]
        return _lock_file(cache, "-" + hashlib.sha256(repr(key).encode()).hexdigest()[:16])
    except AttributeError:   # pragma: no cover - another numba's cache layout
        return None


def _lock_file(cache: FunctionCache, tag: str = "") -> str:
    """``NAME{tag}.lock`` beside the cache index ``NAME.nbi`` of ``cache``."""
    name = cache._cache_file._index_name.rsplit(".", 1)[0]
    return os.path.join(cache._cache_path, f"{name}{tag}.lock")


@contextlib.contextmanager
def cache_lock(path: str | None, timeout: float = LOCK_TIMEOUT,
               shared: bool = False) -> Iterator[bool]:
    """Hold the file lock ``path`` (exclusive, or ``shared``) for the block; yields whether
    it is held.

    An advisory ``flock`` on a file of its own: released when the block ends or the process
    dies (so a killed compile never leaves a stale lock). Where there is no lock (``path``
    None, a cache directory that cannot be written, no ``fcntl``) or it stays taken for
    ``timeout`` seconds, the block runs without it: numba writes each cache file whole
    (a temporary file renamed into place), so two compiles of one function at once cost
    time, never a broken cache.
    """
    if path is None or fcntl is None:
        yield False
        return
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        yield False
        return
    try:
        mode = (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB
        deadline = time.monotonic() + timeout
        held = False
        while True:
            try:
                fcntl.flock(fd, mode)
                held = True
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    break
                time.sleep(_LOCK_POLL)
            except OSError:     # a file system without locks
                break
        yield held
    finally:
        os.close(fd)        # (releases the lock)


class _Flags(Flags):
    """numba's compile flags, with :meth:`values` reading the options' values directly.

    numba keys its cache of an overload's implementations on the flags of the compile that
    types the call (``templates._get_impl``): each call it types hashes the flags and
    compares them, and each of those reads every option (about 40) through its property.
    Over the tick kernel's first compile that was about 40,000 lookups, about 1 s of CPU of
    22 (measured). The same dictionary, without the properties: ``values`` is numba's own
    definition of a config's identity (its hash, its equality), unchanged.
    """

    def values(self) -> dict[str, Any]:
        v = self._values
        return {k: v.get(k, o.default) for k, o in self.options.items()}


class _FastFlagsCompiler(_FunctionCompiler):
    """numba's function compiler, whose compile runs under :class:`_Flags`."""

    def _customize_flags(self, flags: Flags) -> Flags:
        return _Flags(super()._customize_flags(flags))


def _in_cache(dispatcher: Any, sig: Any) -> bool:
    """Whether ``dispatcher``'s cache index holds machine code for ``sig`` (False where
    that cannot be read: another numba's cache layout)."""
    try:
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:   # pragma: no cover - another numba's cache layout
        return False


class _Locked(CPUDispatcher):
    """A cached numba function that compiles each signature under that signature's file
    lock (:func:`cache_lock`, :func:`lock_path`), so another process compiling it at the
    same time is waited for and its result loaded.

    A signature the cache holds already loads without a lock; another signature of the
    same function compiles beside it (the tick kernel's other build, in the background
    process: a run must neither wait for it nor wait to compile its own build). Its cache
    saves under the function's lock (:class:`_SavesUnderLock`)."""

    def compile(self, sig: Any) -> Any:
        args, _ = sigutils.normalize_signature(sig)
        if tuple(args) in self.overloads or _in_cache(self, tuple(args)):
            return super().compile(sig)
        if type(self._cache) is FunctionCache:
            self._cache.__class__ = _SavesUnderLock
        # numba's compiler lock first: a thread of this process never holds a file lock
        # while it waits for the compiler lock (another thread holding the compiler lock
        # may be waiting for that file lock)
        with global_compiler_lock, cache_lock(lock_path(self, tuple(args))):
            return super().compile(sig)


class _SavesUnderLock(FunctionCache):
    """numba's cache of a function, saving a signature under the function's file lock
    (``NAME.lock``): each save reads the cache index, adds its entry and writes the whole
    index back, so two processes saving two signatures of one function at once would each
    write an index without the other's entry (and may pick the same data file name)."""

    def save_overload(self, sig: Any, data: Any) -> None:
        with cache_lock(_lock_file(self)):
            super().save_overload(sig, data)


class _Entry(_Locked):
    """A kernel entry point called from Python: compiled with its wrappers, under its file
    lock; its first compile in a process starts the background compile of the other
    kernels (:mod:`twipkit.sim.engine.warm`)."""


# --------------------------------------------------------------------------- background
ENV_OPT_OUT = "TWIPKIT_PRECOMPILE"
"""Environment variable: ``0`` (or ``no``, ``off``, ``false``) turns the background compile
off."""
_ENV_WORKER = "TWIPKIT_PRECOMPILE_WORKER"   # set in the background process itself
ENV_FOR = "TWIPKIT_PRECOMPILE_FOR"  # the pid of the process a background compile works for
_BUSY = "twipkit-precompile.busy"
_LOG = "twipkit-precompile.log"
BUILD_FILE = "twipkit-build.{pid}"
"""In the cache folder: the build of the tick kernel (``core`` or ``complete``) process
``pid`` runs first, written where it started a background compile, which then compiles that
build's laws (:func:`twipkit.sim.engine.warm.laws_backwards`)."""


def build_file(cache: str, pid: int | str) -> str:
    """The path of process ``pid``'s :data:`BUILD_FILE` in the cache folder ``cache``."""
    return os.path.join(cache, BUILD_FILE.format(pid=pid))

KERNELS: dict[str, tuple[str, str]] = {
    "tick": ("twipkit.sim.engine.kernel", "tick_range"),
}
"""Kernel name -> (module, entry function) of the engine's compiled entry points (one: the
tick loop, in every configuration); :mod:`twipkit.sim.engine.warm` runs each."""

_started: list[int] = []    # a background compile was started here (its launcher's status)


def _opted_out() -> bool:
    return os.environ.get(ENV_OPT_OUT, "1").strip().lower() in ("0", "no", "off", "false")


def _kernel_of(dispatcher: Any) -> str | None:
    f = dispatcher.py_func
    for name, (module, attr) in KERNELS.items():
        if f.__module__ == module and f.__name__ == attr:
            return name
    return None


def entry_compiling(dispatcher: Any) -> None:
    """A kernel entry point started compiling (a cache miss): compile the other kernels
    in a background process (:func:`start_background`), once per process, unless turned
    off (:data:`ENV_OPT_OUT`) or this is the background process itself."""
    name = _kernel_of(dispatcher)
    if name is None or _started or _opted_out() or os.environ.get(_ENV_WORKER):
        return
    path = lock_path(dispatcher)
    if path is None:
        return
    jobs = [k for k in KERNELS if k != name]
    # the tick kernel's laws from the end of its compile order backwards
    # (warm.laws_backwards) first: this process, or one started meanwhile, compiling the
    # tick kernel forward meets the background process half way (the other kernel then
    # only loads them)
    jobs.insert(0 if name == "tick" else jobs.index("tick"), "tick-laws")
    try:
        _started.append(start_background(jobs, os.path.dirname(path)))
    except Exception:   # never fail a run for its background helper
        _started.append(-1)


def _cached(dispatcher: Any) -> bool:
    """Whether the cache holds machine code of ``dispatcher`` for the current sources (its
    index names at least one compiled signature under the engine's stamp); True where
    that cannot be read (a cache layout of another numba: no early start then)."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:   # pragma: no cover - another numba's cache layout
        return True


def kernel_defined(dispatcher: Any) -> None:
    """The tick kernel (``dispatcher``) was defined, at the import of its module: where
    the cache lacks its machine code (the first run on a machine, or the engine's sources
    changed), start the background compile of every kernel now, once per process, unless
    turned off (:data:`ENV_OPT_OUT`) or this is the background process itself.

    The compile then overlaps whatever the caller does before its first run (building a
    model, designing a controller: about 2 s in ``benchmarks/run.py``'s first run), and
    the tick kernel's laws are compiled from the end of its compile order on (as when the
    first compile starts it, :func:`entry_compiling`), then the
    tick kernel itself (loaded, where this process compiled it meanwhile; the run that
    needs it compiles it itself rather than wait)."""
    if _started or _opted_out() or os.environ.get(_ENV_WORKER):
        return
    path = lock_path(dispatcher)
    if path is None or _cached(dispatcher):
        return
    try:
        _started.append(start_background(["tick-laws", *KERNELS],
                                         os.path.dirname(path)))
    except Exception:   # never fail an import for its background helper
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


def start_background(kernels: Iterable[str], cache: str) -> int:
    """Start the background compile (``python -m twipkit.sim.engine.warm``) of ``kernels``
    on the cache directory ``cache``, detached (:data:`_LAUNCHER`); returns the launcher's
    exit status (0)."""
    import subprocess
    import sys

    os.makedirs(cache, exist_ok=True)
    env = dict(os.environ)
    env[_ENV_WORKER] = "1"
    env[ENV_FOR] = str(os.getpid())
    # the same twipkit as this process, whatever put it on sys.path here
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))))
    env["PYTHONPATH"] = os.pathsep.join(
        [root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    argv = [sys.executable, "-m", "twipkit.sim.engine.warm", "--background", *kernels]
    proc = subprocess.run([sys.executable, "-c", _LAUNCHER, os.path.join(cache, _BUSY),
                           *argv], env=env, stdin=subprocess.DEVNULL,
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60,
                          check=False)
    return proc.returncode


class _EntryCompiles(event.Listener):
    """Calls :func:`entry_compiling` when an entry point starts compiling (numba fires
    ``numba:compile`` only after a cache miss: a load from the cache is silent)."""

    def on_start(self, ev: event.Event) -> None:
        dispatcher = ev.data["dispatcher"] if isinstance(ev.data, dict) else None
        if isinstance(dispatcher, _Entry):
            entry_compiling(dispatcher)

    def on_end(self, ev: event.Event) -> None:
        pass


if not numba.config.DISABLE_JIT:
    event.register("numba:compile", _EntryCompiles())


# --------------------------------------------------------------------------- link-only laws
_ENV_GLOBAL = "_ZN08NumbaEnv"   # numba's prefix of a function's environment pointer


class _LinkOnlyLibrary(JITCodeLibrary):
    """A law's code library whose machine code is never made (:class:`_LinkOnly`).

    numba finalises every function's library into machine code (MCJIT's code generation
    of its whole optimised module), and a caller *links the optimised module itself*
    (its bitcode: numba's ``add_linking_library``) and optimises and code-generates it
    again as part of its own. A law's own machine code would serve only a call from
    Python, which a law has no entry for (its twin is another function): a caller's call
    to a law that LLVM did not inline goes to the caller's own linked copy of it (in a
    process that loads the caller from the cache, there is no other). Measured on the
    tick kernel's first compile on an empty cache: the laws' code generation, about 1 s
    of CPU in each of the two processes.

    This library is finalised as numba's is (its dependencies linked, the same module
    passes on the same module: the bitcode a caller links is the same, so is the caller's
    machine code), except that the execution engine gets a stub: a module of the law's
    environment pointers only (numba sets the law's one at the end of its compile and at
    a load from the cache), whose machine code, a few bytes, is what the cache stores as
    the law's object code beside the bitcode. A later process loading the law from the
    cache needs nothing else: numba's own loader links the stub's object and keeps the
    bitcode for the law's callers.

    The module a caller links is the law's optimised module as numba's passes left it.
    Before, MCJIT's code generation had run over it first (it works on the module in
    place: LLVM's IR-level code-generation preparation), so the kernel's optimiser now
    starts from a slightly different module and its machine code differs in places; the
    numbers did not (the examples', sweeps', Stepper's and batches' result arrays compared
    bytewise with the kernel compiled before, fresh and from the cache), nor did the run
    speed, side by side (benchmarks/README.md, cold compile).
    """

    def _finalize_final_module(self) -> None:
        # CPUCodeLibrary._finalize_final_module and JITCodeLibrary._finalize_specific
        # (numba 0.68) with the stub in place of the final module
        import weakref

        from llvmlite import binding as ll

        mod = self._final_module
        try:
            lines = [f'target triple = "{mod.triple}"',
                     f'target datalayout = "{mod.data_layout}"']
            lines += [str(gv).strip() for gv in mod.global_variables
                      if gv.name.startswith(_ENV_GLOBAL) and not gv.is_declaration]
            stub = ll.parse_assembly("\n".join(lines) + "\n")
            steps = (self._finalize_dynamic_globals, self._verify_declare_only_symbols,
                     self._codegen._add_module, self._codegen._scan_and_fix_unresolved_refs,
                     self._codegen._engine.finalize_object)
        except Exception:   # pragma: no cover - another numba or llvmlite: its own code
            super()._finalize_final_module()
            return
        finalize_dynamic_globals, verify, add_module, fix_refs, finalize_object = steps
        finalize_dynamic_globals()
        verify()
        stub.name = mod.name + ".stub"
        # (the object cache hook finds the library from the module: its code is what the
        # cache stores, CPUCodeLibrary._object_compiled_hook)
        stub._CPUCodeLibrary__library = weakref.proxy(self)
        add_module(stub)
        fix_refs(stub)
        timings = self._recorded_timings
        with getattr(timings, "record_legacy", timings.record)("Finalize object"):
            finalize_object()
        self._finalized = True


class _LinkOnly(Compiler):
    """numba's compiler pipeline with a :class:`_LinkOnlyLibrary` as the function's
    library (numba makes a :class:`~numba.core.codegen.JITCodeLibrary` where the
    pipeline has none: ``NativeLowering``)."""

    def compile_extra(self, func: Any) -> Any:
        if self.state.library is None:
            codegen = self.state.targetctx.codegen()
            self.state.library = _LinkOnlyLibrary(codegen, func.__qualname__)
            self.state.library.enable_object_caching()   # (as NativeLowering does)
        return super().compile_extra(func)


class _Law(_Locked):
    """A law compiled for compiled callers only (no Python entry point); a call from
    Python runs its twin (module docstring)."""

    def __call__(self, *args: Any, **kws: Any) -> Any:
        twin = self.__dict__.get("_twin")
        if twin is None:
            twin = self.__dict__["_twin"] = _twin(self)
        return twin(*args, **kws)


def _copy(f: Any) -> Any:
    """A copy of the Python function ``f`` under its own qualified name (so its own cache
    entries)."""
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__,
                           f.__closure__)
    g.__kwdefaults__ = f.__kwdefaults__
    g.__qualname__ = f.__qualname__ + _TWIN_SUFFIX
    g.__module__ = f.__module__
    g.__doc__ = f.__doc__
    return g


def _twin(law: _Law) -> Any:
    """The law compiled with its Python entry point: a copy of the function under its own
    qualified name (so its own cache entries), with the law's options."""
    defaulted = law.__dict__.get("_defaulted", ())
    options = {k: v for k, v in law.targetoptions.items()
               if k not in _NO_ENTRY and k != "nopython" and k not in defaulted}
    return njit(cache=not isinstance(law._cache, NullCache), **options)(_copy(law.py_func))


class _Inlined:
    """A function that compiled callers inline through LLVM (:func:`inlined`); a call from
    Python runs its twin, compiled with the same options and cached."""

    def __init__(self, py_func: Callable[..., Any], options: dict[str, Any]) -> None:
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        self.options = options

    def __call__(self, *args: Any, **kws: Any) -> Any:
        twin = self.__dict__.get("_twin")
        if twin is None:
            twin = self.__dict__["_twin"] = njit(cache=True, **self.options)(
                _copy(self.py_func))
        return twin(*args, **kws)

    def __repr__(self) -> str:
        return f"<inlined {self.__module__}.{self.__qualname__}>"


def inlined(*, python: dict[str, Any] | None = None,
            **options: Any) -> Callable[[Callable[..., Any]], Any]:
    """Decorator: a function that compiled code calls, inlined into its callers by LLVM.

    The function is compiled, on its first use from compiled code with a given set of
    flags, with ``options`` (``error_model``, ``fastmath``: an option not given is the
    caller's, as for numba's ``inline="always"``, so one function serves a fastmath caller
    and an IEEE one, each its own code), once for all the call sites of that compile, and
    marked ``alwaysinline``: LLVM puts it into each call site (and a loop around it still
    vectorises). numba's ``inline="always"`` does the same but at its IR level, where each
    call site is typed and lowered anew (module docstring; measured on the tick kernel's
    first compile: its laws, Philox's rounds and the lane helpers inlined that way cost
    about a fifth of it). A call from Python runs a twin, compiled with ``options`` and
    then ``python``.

    Under ``NUMBA_DISABLE_JIT=1`` the function is returned as it is.

    Parameters
    ----------
    python : dict, optional
        jit options of the Python twin only (a law whose compiled callers' flags are its
        own, as under ``inline="always"``, called from Python as it always was).
    **options
        numba jit options (not ``inline``, ``cache``).
    """
    def decorate(py_func: Callable[..., Any]) -> Any:
        if numba.config.DISABLE_JIT:
            return py_func
        from numba.extending import overload

        law = _Inlined(py_func, {**options, **(python or {})})

        def typer(*args: Any, **kws: Any) -> Any:
            return py_func

        typer.__signature__ = inspect.signature(py_func)    # (numba compares the two)
        # (no machine code of its own either: _LinkOnlyLibrary)
        overload(law, jit_options={"forceinline": True, **_NO_ENTRY,
                                   "pipeline_class": _LinkOnly, **options})(typer)
        return law

    return decorate


def compiled_callers(namespace: dict[str, Any], *, entries: Iterable[str] = ()) -> None:
    """Compile the laws of a module's ``namespace`` without a Python entry point.

    Every numba function defined there and not yet compiled is marked, except
    ``entries``: the functions Python calls to run a kernel (those keep their wrappers,
    compiled once with them). All of them compile under their file lock
    (:func:`cache_lock`). Call it at the end of the module.

    Parameters
    ----------
    namespace : dict
        The module's ``globals()``.
    entries : iterable of str
        Names of the kernel entry points called from Python.
    """
    keep = set(entries)
    for name, obj in list(namespace.items()):
        if type(obj) is not CPUDispatcher or obj.signatures:
            continue
        home = obj.py_func.__module__
        if home != namespace.get("__name__") and home.startswith("twipkit.sim.engine."):
            continue        # imported from another engine module: its own to mark
        if type(obj._compiler) is _FunctionCompiler:
            obj._compiler.__class__ = _FastFlagsCompiler
        if name in keep:
            # called from Python only: its CPython wrapper, not the C one (a C entry point
            # unboxes nothing but is lowered, optimised and code-generated too: for the
            # tick kernel's 90 arguments, measured, a tenth of its machine code)
            obj.targetoptions["no_cfunc_wrapper"] = True
            obj.__class__ = _Entry
            continue
        obj.targetoptions.update(_NO_ENTRY)     # read by the compiler at each compile
        obj._compiler.pipeline_class = _LinkOnly    # (no machine code of its own)
        # an option not given is the caller's (numba's flags stack), and numba's cache
        # keeps one entry per signature whatever the options: a law first compiled inside
        # a forceinline caller (an `inlined` function, a piece of tick_range) would be
        # inlined itself, and under the kernels' error model, where the background process
        # compiling it on its own would give it neither (numba's default error model,
        # "python": a check and a raise at every division); its cached code would depend
        # on which process compiled it first. So a law not saying takes the kernels' (all
        # of them "numpy"); its Python twin keeps numba's defaults (_twin)
        for key, value in _LAW_DEFAULTS.items():
            if key not in obj.targetoptions:
                obj.targetoptions[key] = value
                obj.__dict__.setdefault("_defaulted", set()).add(key)
        obj.__class__ = _Law
