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

Under ``NUMBA_DISABLE_JIT=1`` the laws are plain Python functions and nothing is marked.

:func:`inlined` is how a small function (an elementary function, a piece of a law) goes
into the loops of its compiled callers: compiled once per set of caller flags and handed to
LLVM to inline (``alwaysinline``), where numba's own ``inline="always"`` copies the
function's numba IR into every call site and types and lowers each copy again (measured on
the tick loop's first compile: the nine call sites of ``sincos`` and the three of
``atan2``/``log_pos``/``sincos_turns53`` cost about 4 s of CPU of 27; the same machine
code either way, so the same numbers).
"""

from __future__ import annotations

import functools
import inspect
import types
from collections.abc import Callable, Iterable
from typing import Any

import numba
from numba import njit
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

__all__ = ["compiled_callers", "inlined"]

_NO_ENTRY = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}
_TWIN_SUFFIX = "__from_python"


class _Law(CPUDispatcher):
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
    options = {k: v for k, v in law.targetoptions.items()
               if k not in _NO_ENTRY and k != "nopython"}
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


def inlined(**options: Any) -> Callable[[Callable[..., Any]], Any]:
    """Decorator: a function that compiled code calls, inlined into its callers by LLVM.

    The function is compiled, on its first use from compiled code with a given set of
    flags, with ``options`` (``error_model``, ``fastmath``: an option not given is the
    caller's, as for numba's ``inline="always"``, so one function serves a fastmath caller
    and an IEEE one, each its own code), once for all the call sites of that compile, and
    marked ``alwaysinline``: LLVM puts it into each call site (and a loop around it still
    vectorises). numba's ``inline="always"`` does the same but at its IR level, where each
    call site is typed and lowered anew (module docstring). A call from Python runs a
    twin, compiled with ``options``.

    Under ``NUMBA_DISABLE_JIT=1`` the function is returned as it is.

    Parameters
    ----------
    **options
        numba jit options (not ``inline``, ``cache``).
    """
    def decorate(py_func: Callable[..., Any]) -> Any:
        if numba.config.DISABLE_JIT:
            return py_func
        from numba.extending import overload

        law = _Inlined(py_func, dict(options))

        def typer(*args: Any, **kws: Any) -> Any:
            return py_func

        typer.__signature__ = inspect.signature(py_func)    # (numba compares the two)
        overload(law, jit_options={"forceinline": True, **_NO_ENTRY, **options})(typer)
        return law

    return decorate


def compiled_callers(namespace: dict[str, Any], *, entries: Iterable[str] = ()) -> None:
    """Compile the laws of a module's ``namespace`` without a Python entry point.

    Every numba function defined there and not yet compiled is marked, except
    ``entries``: the functions Python calls to run a kernel (those keep their wrappers,
    compiled once with them). Call it at the end of the module.

    Parameters
    ----------
    namespace : dict
        The module's ``globals()``.
    entries : iterable of str
        Names of the kernel entry points called from Python.
    """
    keep = set(entries)
    for name, obj in list(namespace.items()):
        if type(obj) is not CPUDispatcher or name in keep or obj.signatures:
            continue
        home = obj.py_func.__module__
        if home != namespace.get("__name__") and home.startswith("twipkit.sim.engine."):
            continue        # imported from another engine module: its own to mark
        obj.targetoptions.update(_NO_ENTRY)     # read by the compiler at each compile
        obj.__class__ = _Law
