"""The engine's numba cache goes stale when any engine source changes, not only the
function's own file (twipkit.sim.engine.freshness).

numba's own stamp is the function's file's modification time and size; a kernel carries
code inlined from other files, so an edit of one of those must make the cache stale too.
Each case runs a small cached law (``laws._mod``, called from Python: its twin compiles in
well under a second) in a fresh process on a copy of the package, and reads numba's own
counts of cache hits and misses.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import twipkit
from twipkit.sim.engine import freshness

PACKAGE = Path(twipkit.__file__).resolve().parent

_RUN = """
import json
from twipkit.sim.engine import laws
assert laws._mod(7.5, 2.0) == 1.5
twin = laws._mod.__dict__["_twin"]
print(json.dumps({"hits": sum(twin.stats.cache_hits.values()),
                  "misses": sum(twin.stats.cache_misses.values())}))
"""


@pytest.fixture()
def copy(tmp_path: Path) -> Path:
    """A copy of the twipkit package (no caches) under tmp_path/src."""
    shutil.copytree(PACKAGE, tmp_path / "src" / "twipkit",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return tmp_path


def _run(root: Path) -> dict[str, int]:
    env = {**os.environ, "PYTHONPATH": str(root / "src"),
           "NUMBA_CACHE_DIR": str(root / "cache"), "TWIPKIT_PRECOMPILE": "0"}
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", _RUN], env=env, capture_output=True,
                         text=True, check=True, cwd=root).stdout
    return json.loads(out.splitlines()[-1])


def _append(path: Path, text: str) -> None:
    with path.open("a") as f:
        f.write(text)


def test_an_edit_of_another_engine_file_makes_the_cache_stale(copy):
    assert _run(copy) == {"hits": 0, "misses": 1}        # cold: compiled and stored
    assert _run(copy) == {"hits": 1, "misses": 0}        # loaded from the cache
    # laws._mod lives in laws.py; elementary.py is another file of the engine (the kernels
    # inline its functions): numba's own stamp would not see this edit
    _append(copy / "src" / "twipkit" / "sim" / "engine" / "elementary.py", "\n# edited\n")
    assert _run(copy) == {"hits": 0, "misses": 1}
    assert _run(copy) == {"hits": 1, "misses": 0}
    # so does an edit of the generated equations of motion, which the kernels compile in
    _append(copy / "src" / "twipkit" / "model" / "generated" / "torque.py", "\n# edited\n")
    assert _run(copy) == {"hits": 0, "misses": 1}


def test_an_edit_outside_the_engine_keeps_the_cache(copy):
    assert _run(copy)["misses"] == 1
    _append(copy / "src" / "twipkit" / "cli.py", "\n# edited\n")
    assert _run(copy) == {"hits": 1, "misses": 0}


def test_the_digest_covers_every_engine_source_file():
    """The stamp reads every .py file of the two folders: the engine package and the
    generated model (the folders the compiled code is made from)."""
    assert freshness.ENGINE_SOURCE_DIRS == (str(PACKAGE / "sim" / "engine"),
                                            str(PACKAGE / "model" / "generated"))
    import hashlib

    digest = hashlib.sha256()
    for folder in freshness.ENGINE_SOURCE_DIRS:
        for path in sorted(Path(folder).glob("*.py")):
            digest.update(f"{Path(folder).name}/{path.name}\0".encode())
            digest.update(path.read_bytes())
    assert freshness.sources_digest() == digest.hexdigest()
