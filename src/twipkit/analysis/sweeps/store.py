"""Sweep results on disk: one Parquet file per chunk, written whole or not at all.

Chunks are Parquet (pyarrow, the optional ``sweep`` extra): typed columns, compressed, the
sweep's hash in each file's metadata, readable as one dataset by pandas, polars, DuckDB or
dask (``pandas.read_parquet("DIR/chunks")``). A file is written to a temporary name and
renamed, so a kill never leaves a half chunk: a resumed run reads the finished chunks'
metadata, checks the hash, and computes only the runs no chunk holds.
"""

from __future__ import annotations

import json
import os
import re
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import ConfigError

__all__ = ["finished_chunks", "load_results", "load_roa_results", "todo", "write_chunk"]

_CHUNK_RE = re.compile(r"^(runs|items)-(\d+)-(\d+)\.parquet$")


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ConfigError("sweeps write Parquet chunks and need pyarrow: pip install "
                          "'twipkit[sweep]'") from None
    return pa, pq


def write_chunk(folder: Path, part: str, first: int, end: int, cols: Mapping[str, Any],
                 digest: str) -> Path:
    pa, pq = _pyarrow()
    table = pa.table(dict(cols))
    meta = {b"twipkit.sweep_hash": digest.encode(), b"twipkit.first": str(first).encode(),
            b"twipkit.end": str(end).encode()}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
    prefix = "runs" if part == "runs" else "items"
    path = folder / f"{prefix}-{first:07d}-{end:07d}.parquet"
    tmp = folder / f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, path)      # atomic: a chunk is whole or absent
    return path


def finished_chunks(folder: Path, digest: str, total: int, rows_per_item: int
              ) -> tuple[list[tuple[int, int, Path]], int]:
    """Finished chunk files that match ``digest``: (first, end, path) and the number of
    unreadable ones (to be recomputed)."""
    _pa, pq = _pyarrow()
    done, broken = [], 0
    if not folder.is_dir():
        return done, broken
    for path in sorted(folder.iterdir()):
        match = _CHUNK_RE.match(path.name)
        if path.name.endswith(".tmp"):
            path.unlink(missing_ok=True)     # left by a kill mid-write
            continue
        if not match:
            continue
        first, end = int(match.group(2)), int(match.group(3))
        try:
            meta = pq.read_metadata(path)
            stored = (meta.metadata or {}).get(b"twipkit.sweep_hash", b"").decode()
            rows = meta.num_rows
        except Exception:   # any unreadable file is simply not finished
            broken += 1
            path.unlink(missing_ok=True)
            continue
        if stored != digest:
            raise ConfigError(f"{path} belongs to another sweep (hash {stored[:12]}, this "
                              f"one {digest[:12]}): resume needs the same sweep file; use "
                              "another --out or remove the folder")
        if rows != (end - first) * rows_per_item:
            broken += 1
            path.unlink(missing_ok=True)
            continue
        done.append((first, end, path))
    return done, broken


def todo(done: Sequence[tuple[int, int, Path]], total: int, chunk: int
          ) -> list[tuple[int, int]]:
    covered = np.zeros(total, dtype=bool)
    for first, end, _ in done:
        covered[first:min(end, total)] = True
    out = []
    i = 0
    while i < total:
        if covered[i]:
            i += 1
            continue
        j = i
        while j < total and not covered[j] and j - i < chunk:
            j += 1
        out.append((i, j))
        i = j
    return out


def _read(folder: Path, digest: str, total: int, key: str, names: Sequence[str]) -> Any:
    pa, pq = _pyarrow()
    files = sorted(p for p in folder.glob("*.parquet") if _CHUNK_RE.match(p.name))
    tables = []
    for path in files:
        table = pq.read_table(path)
        if (table.schema.metadata or {}).get(b"twipkit.sweep_hash", b"").decode() != digest:
            raise ConfigError(f"{path} belongs to another sweep")
        tables.append(table.replace_schema_metadata(None))
    if not tables:
        raise ConfigError(f"{folder}: no finished chunks")
    table = pa.concat_tables(tables)
    import pyarrow.compute as pc

    table = table.filter(pc.less(table[key], total))
    order = {n: i for i, n in enumerate(names)}
    ctrl = np.array([order[c] for c in table["controller"].to_pylist()])
    items = table[key].to_numpy()
    index = np.lexsort((ctrl, items))
    table = table.take(pa.array(index))
    # drop duplicates (overlapping chunks): keep the first row of each (item, controller)
    pairs = items[index] * len(names) + ctrl[index]
    keep = np.concatenate([[True], pairs[1:] != pairs[:-1]]) if len(pairs) else pairs
    return table.filter(pa.array(keep))


def load_results(out_dir: str | Path, spec: Any = None) -> Any:
    """The Monte Carlo table of a sweep folder, one row per (run, controller), sorted.

    Parameters
    ----------
    out_dir : path
        The sweep's folder.
    spec : SweepSpec, optional
        Check the chunks against it (default: the folder's spec.json).

    Returns
    -------
    pyarrow.Table
    """
    out = Path(out_dir)
    digest, total, names = _folder_identity(out, spec)
    return _read(out / "chunks", digest, total, "run", names)


def load_roa_results(out_dir: str | Path, spec: Any = None) -> Any:
    """The region-of-attraction table of a sweep folder (pyarrow.Table), sorted."""
    out = Path(out_dir)
    info = json.loads((out / "spec.json").read_text()) if spec is None else None
    digest = spec.roa_hash if spec is not None else info["roa_hash"]
    total = spec.roa.items if spec is not None else info["spec"]["roa_items"]
    names = spec.controller_names if spec is not None else tuple(
        c["name"] for c in info["spec"]["controllers"])
    return _read(out / "roa", digest, total, "item", names)


def _folder_identity(out: Path, spec: Any = None) -> tuple[str, int, tuple[str, ...]]:
    if spec is not None:
        return spec.hash, spec.runs, spec.controller_names
    info_path = out / "spec.json"
    if not info_path.is_file():
        raise ConfigError(f"{out} is not a sweep folder (no spec.json)")
    info = json.loads(info_path.read_text(encoding="utf-8"))
    return (info["hash"], info["spec"]["runs"],
            tuple(c["name"] for c in info["spec"]["controllers"]))


