"""Files in and out: TOML documents read with one wording of every error, result folders
written atomically (all of it or nothing)."""

from __future__ import annotations

import contextlib
import os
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

__all__ = ["atomic_directory", "check_input_file", "check_output_dir", "read_toml",
           "user_mode_dir"]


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


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def user_mode_dir(path: str | Path) -> Path:
    """Create the folder ``path`` (and parents) with the user's umask, as ``mkdir`` would."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _chmod_user(path: Path) -> None:
    """Give a folder made by :func:`tempfile.mkdtemp` (always 0700) the user's umask."""
    os.chmod(path, 0o777 & ~_umask())


def check_output_dir(path: str | Path, *, what: str = "--out", allow_existing: bool = True,
                     error: type[TwipError] = ConfigError) -> Path:
    """``path`` if a result folder can be written there, else ``error``, before any work.

    Refused: an existing file (not a folder); a parent that is a file; a name longer than
    the file system allows; a folder (or its nearest existing parent) this user cannot
    write; with ``allow_existing=False``, an existing folder.
    """
    path = Path(path)
    text = str(path)
    try:
        limit = os.pathconf(_nearest_existing(path), "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            raise error(f"{what} {text!r}: the name {part[:24]!r}... is {len(part)} "
                        f"characters; the file system allows {limit}")
    try:
        if path.exists() and not path.is_dir():
            raise error(f"{what} {text!r} is a file; expected a folder (or a new name)")
        if path.is_dir() and not allow_existing:
            raise error(f"{what} {text!r} exists; expected a new folder")
        for parent in path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise error(f"{what} {text!r}: {str(parent)!r} is a file, not a folder")
                break
        target = path if path.is_dir() else _nearest_existing(path)
        if not os.access(target, os.W_OK | os.X_OK):
            raise error(f"{what} {text!r}: no permission to write in {str(target)!r}")
    except OSError as exc:
        raise error(f"{what} {text!r}: cannot be used ({exc.strerror})") from None
    return path


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        try:
            if candidate.exists():
                return candidate
        except OSError:
            continue
    return Path(".")


@contextlib.contextmanager
def atomic_directory(target: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; move it into place only on success.

    An exception or Ctrl-C inside the block removes the temporary folder and leaves any
    previous ``target`` untouched, so no half-written result is ever left behind.
    """
    target = check_output_dir(target, what="output folder")
    created = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    _chmod_user(tmp)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for parent in created:          # nothing left behind by a failed command
            with contextlib.suppress(OSError):
                parent.rmdir()
        raise
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        target.rename(old)
    tmp.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
