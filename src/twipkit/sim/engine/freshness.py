"""When the engine's cached machine code is fresh: one stamp over all its sources.

numba keeps a cached function while its own file keeps its modification time and size.
A kernel, though, carries machine code from other files: it inlines the laws of
``laws.py``, ``compiled.py``, ``elementary.py`` and ``rng.py`` and the generated equations
of ``model/generated/``. With numba's stamp alone, an edit of ``laws.py`` only (a
``git pull`` into an editable install, a local change) leaves ``kernel.py``'s cached code in
use, running the old law: numbers silently different from the source.

So every cached numba function defined in ``twipkit/sim/engine/`` or
``twipkit/model/generated/`` is stamped instead with the SHA-256 digest of the contents of
all the ``.py`` files in those two folders (:func:`sources_digest`): a change to any of them
makes every engine function's cache stale, and numba compiles it again on its next use (a
cold first run). Where the cache lives is numba's choice as before (``NUMBA_CACHE_DIR``,
``__pycache__`` beside the sources, or the per-user cache); only the stamp differs. Other
numba functions, twipkit's or not, keep numba's own stamp.

The stamp is installed when :mod:`twipkit.sim.engine` is first imported, before any engine
function is defined (the package imports this module first).
"""

from __future__ import annotations

import functools
import hashlib
import os
from typing import Any

from numba.core import caching

__all__ = ["ENGINE_SOURCE_DIRS", "sources_digest"]

_PACKAGE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENGINE_SOURCE_DIRS = (os.path.join(_PACKAGE, "sim", "engine"),
                      os.path.join(_PACKAGE, "model", "generated"))
"""The folders whose ``.py`` files the engine's compiled code is made from."""


@functools.cache
def sources_digest() -> str:
    """SHA-256 (hex) of the names and contents of every ``.py`` file in
    :data:`ENGINE_SOURCE_DIRS`, in sorted order; read once per process."""
    digest = hashlib.sha256()
    for folder in ENGINE_SOURCE_DIRS:
        for name in sorted(os.listdir(folder)):
            if name.endswith(".py"):
                digest.update(f"{os.path.basename(folder)}/{name}\0".encode())
                with open(os.path.join(folder, name), "rb") as f:
                    digest.update(f.read())
    return digest.hexdigest()


class _Stamped:
    """numba's own locator for the function, with the engine's stamp."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def get_source_stamp(self) -> tuple[str, str]:
        return ("twipkit engine sources", sources_digest())


class EngineSourcesLocator:
    """A numba cache locator for functions defined in the engine's source folders: numba's
    usual locator (the first of its own that takes the function), stamped with
    :func:`sources_digest`; None (the next locator's turn) for any other file."""

    _numba_locators: tuple[type, ...] = ()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if os.path.dirname(os.path.abspath(py_file)) not in ENGINE_SOURCE_DIRS:
            return None
        for locator_class in cls._numba_locators:
            locator = locator_class.from_function(py_func, py_file)
            if locator is not None:
                return _Stamped(locator)
        return None


def install() -> None:
    """Put :class:`EngineSourcesLocator` first in numba's list of cache locators (once)."""
    locators = caching.CacheImpl._locator_classes
    if EngineSourcesLocator not in locators:
        EngineSourcesLocator._numba_locators = tuple(locators)
        locators.insert(0, EngineSourcesLocator)


install()
