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
"""

from __future__ import annotations

import types
from collections.abc import Iterable
from typing import Any

from numba import njit
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

__all__ = ["compiled_callers"]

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


def _twin(law: _Law) -> Any:
    """The law compiled with its Python entry point: a copy of the function under its own
    qualified name (so its own cache entries), with the law's options."""
    f = law.py_func
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__,
                           f.__closure__)
    g.__kwdefaults__ = f.__kwdefaults__
    g.__qualname__ = f.__qualname__ + _TWIN_SUFFIX
    g.__module__ = f.__module__
    g.__doc__ = f.__doc__
    options = {k: v for k, v in law.targetoptions.items()
               if k not in _NO_ENTRY and k != "nopython"}
    return njit(cache=not isinstance(law._cache, NullCache), **options)(g)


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
