"""Files in and out: TOML documents read with one wording of every error, result folders
written atomically (all of it or nothing)."""

from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from twipkit.errors import ConfigError, TwipError

__all__ = ["atomic_directory", "check_input_file", "read_toml"]


def read_toml(path: str | Path, *, what: str, error: type[TwipError] = ConfigError
              ) -> dict[str, Any]:
    """The parsed TOML document at ``path``, or ``error`` naming the file and the problem.

    Parameters
    ----------
    what : str
        What the file is, for the message ("scenario file", "robot file", "sweep file").
    """
    path = Path(path)
    check_input_file(path, what=what, error=error)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot be read ({exc})") from None


def check_input_file(path: str | Path, *, what: str, error: type[TwipError] = ConfigError
                     ) -> Path:
    """``path`` if it is a readable file, else ``error`` saying what it is instead."""
    path = Path(path)
    try:
        if path.is_dir():
            raise error(f"{what} {str(path)!r} is a folder, not a file")
        if not path.exists():
            raise error(f"{what} {str(path)!r} does not exist")
        if not path.is_file():
            raise error(f"{what} {str(path)!r} is not a regular file")
    except OSError as exc:          # a name too long, a loop of links
        raise error(f"{what} {str(path)!r} cannot be read ({exc.strerror})") from None
    return path


@contextlib.contextmanager
def atomic_directory(target: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; move it into place only on success.

    An exception or Ctrl-C inside the block removes the temporary folder and leaves any
    previous ``target`` untouched, so no half-written result is ever left behind.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        target.rename(old)
    tmp.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
