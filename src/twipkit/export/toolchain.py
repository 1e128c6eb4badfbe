"""Compilers and the AVR simulator the firmware export uses: host gcc, avr-gcc, simavr.

Each tool is optional: :func:`missing_tools` names what is not installed (Debian packages
``gcc``, ``gcc-avr``, ``avr-libc``, ``simavr``), and the functions raise
:class:`~twipkit.errors.ConfigError` naming the missing tool rather than failing obscurely.
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from twipkit.errors import ConfigError

__all__ = ["AVR_CLOCK_HZ", "HOST_FLAGS", "avr_size", "build_avr", "build_host_library",
           "missing_tools", "run_simavr"]

HOST_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
              "-ffp-contract=off")
"""Host build flags: strict C99, and no fused multiply-add (the engine rounds each product)."""
AVR_CLOCK_HZ = 16_000_000
"""The ATmega328P's clock on an Arduino UNO, Hz."""

_TOOLS = {"gcc": "gcc", "avr-gcc": "gcc-avr", "avr-g++": "gcc-avr", "avr-size": "binutils-avr",
          "simavr": "simavr"}


def missing_tools(names: Sequence[str]) -> list[str]:
    """Those of ``names`` (``gcc``, ``avr-gcc``, ``avr-g++``, ``avr-size``, ``simavr``) that
    are not on PATH, each with its Debian package."""
    return [f"{n} (apt-get install {_TOOLS.get(n, n)})" for n in names if shutil.which(n) is None]


def _run(cmd: Sequence[str], what: str, timeout: float = 120.0) -> str:
    gone = missing_tools([cmd[0]])
    if gone:
        raise ConfigError(f"{what} needs {gone[0]}")
    proc = subprocess.run(list(cmd), capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        first = [ln[:200] for ln in proc.stderr.strip().splitlines()[:6]]
        raise ConfigError(f"{what} failed ({' '.join(cmd[:3])} ...): {' | '.join(first)}")
    return proc.stdout + proc.stderr


def build_host_library(source_dir: Path, build_dir: Path) -> Path:
    """Compile ``twip_controller.c`` into a shared library with the host gcc (HOST_FLAGS)."""
    build_dir.mkdir(parents=True, exist_ok=True)
    out = build_dir / "libtwip_controller.so"
    _run(["gcc", *HOST_FLAGS, "-fPIC", "-shared", "-o", str(out),
          str(source_dir / "twip_controller.c"), "-lm"], "the host build of the C library")
    return out


def build_avr(sources: Sequence[Path], out: Path, *, include: Sequence[Path] = (),
              extra: Sequence[str] = (), cxx: bool = False, strict: bool = True,
              link_only: bool = False) -> Path:
    """Compile (and link) for the ATmega328P with ``-Os`` (``avr-g++`` for C++).

    ``strict``: ``-Wall -Wextra -Werror`` (and ``-std=c99`` for C); off for third-party
    sources (the Arduino core). ``link_only``: link the given objects.
    """
    tool = "avr-g++" if cxx else "avr-gcc"
    base = ["-Os", "-mmcu=atmega328p", "-DF_CPU=16000000UL"]
    if link_only:
        flags = base
    elif strict:
        flags = [*base, "-Wall", "-Wextra", "-Werror"] + ([] if cxx else ["-std=c99"])
    else:
        flags = base + ([] if cxx else ["-std=gnu11"])
    extra = [e for e in extra if not (strict and e == "-Wno-error")]
    cmd = [tool, *flags, *[f"-I{p}" for p in include], *extra, "-o", str(out),
           *[str(s) for s in sources]]
    if "-c" not in extra:
        cmd.append("-lm")
    _run(cmd, f"the AVR build ({tool} {Path(sources[0]).name})")
    return out


def avr_size(elf: Path) -> dict[str, int]:
    """Flash (text + data) and static RAM (data + bss) of an AVR ELF, bytes (avr-size)."""
    text = _run(["avr-size", str(elf)], "avr-size")
    line = next(ln for ln in text.splitlines() if ln.strip() and ln.split()[0].isdigit())
    t, d, b = (int(v) for v in line.split()[:3])
    return {"text": t, "data": d, "bss": b, "flash": t + d, "ram": d + b}


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def run_simavr(elf: Path, *, timeout: float = 300.0) -> list[str]:
    """Run an ATmega328P ELF in simavr at 16 MHz until it sleeps with interrupts off; returns
    the lines it wrote to UART0 (simavr echoes them on stderr)."""
    gone = missing_tools(["simavr"])
    if gone:
        raise ConfigError(f"processor-in-the-loop runs need {gone[0]}")
    proc = subprocess.run(["simavr", "-m", "atmega328p", "-f", str(AVR_CLOCK_HZ), str(elf)],
                          capture_output=True, text=True, timeout=timeout)
    text = _ANSI.sub("", proc.stderr + proc.stdout)
    # simavr prints each UART line with the newline shown as '.'
    return [ln.rstrip(".").strip() for ln in text.splitlines()]


def hex_to_float32(word: str) -> float:
    """An IEEE-754 single written as 8 hex digits (the PIL harness's output) as a float."""
    return float(np.float32(struct.unpack(">f", bytes.fromhex(word))[0]))
