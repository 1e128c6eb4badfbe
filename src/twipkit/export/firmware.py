"""``twip export firmware``: a scenario's controller and estimator as C (and an Arduino sketch).

:func:`export_firmware` builds the scenario's controller and estimator exactly as a
simulation does (the one assembly, :mod:`twipkit.config.assembly`), writes the C library
generated from their arrays (:mod:`twipkit.export.c_library`), and for ``target="arduino"``
the sketch, its README (pin map, calibration) and the telemetry log's sidecar
(:mod:`twipkit.export.arduino`). The
output folder then holds::

    twip_controller.h, twip_controller.c   the library (C99, fixed memory)
    twip_controller.json                   what the library is: readings, params, rate ...
    twip_firmware/twip_firmware.ino        (arduino) the sketch, with a copy of the library
    README.md, telemetry.toml              (arduino) wiring, calibration, log description

Everything is checked before anything is written; the folder is written whole into a
temporary sibling and moved into place.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twipkit.errors import ConfigError
from twipkit.export.c_library import CLibrary, generate_library

if TYPE_CHECKING:
    from twipkit.control.base import Controller
    from twipkit.estimation.base import Estimator
    from twipkit.model.plant import Plant
    from twipkit.sim.scenario import Scenario

__all__ = ["TARGETS", "FirmwareLaws", "build_laws", "export_firmware", "write_library"]

TARGETS = ("c", "arduino")
PRECISIONS = ("float", "double")


@dataclass(frozen=True)
class FirmwareLaws:
    """What a scenario runs at its controller rate, built as the simulation builds it.

    Attributes
    ----------
    scenario : Scenario
    model : TwipModel or LinearPlant
        The design robot.
    controller : Controller
    estimator : Estimator or None
    sensors : dict of str to Sensor
        The fitted sensors (their models set the sketch's scaling).
    """

    scenario: Scenario
    model: Plant
    controller: Controller
    estimator: Estimator | None
    sensors: dict[str, Any]


def build_laws(scenario: str | Path | Scenario) -> FirmwareLaws:
    """The controller, estimator and sensors of a scenario (path or Scenario), built by the
    one assembly (:mod:`twipkit.config.assembly`) exactly as a simulation builds them."""
    from twipkit.config.assembly import (
        build_controller,
        build_estimator,
        build_model,
        build_sensors,
    )
    from twipkit.sim.scenario import Scenario, load_scenario

    spec = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    model = build_model(spec)
    sensors = build_sensors(spec)
    controller = build_controller(spec, model)
    estimator = build_estimator(spec, model, sensors)
    return FirmwareLaws(scenario=spec, model=model, controller=controller, estimator=estimator,
                        sensors=sensors)


def library_for(laws: FirmwareLaws, precision: str) -> CLibrary:
    """The C library of a scenario's laws (errors name the scenario file)."""
    spec = laws.scenario
    try:
        return generate_library(
            controller=laws.controller, estimator=laws.estimator, precision=precision,
            title=f"scenario {spec.name!r} ({spec.source}), robot {laws.model.name!r}",
            input_unit=laws.model.input_unit)
    except ConfigError as exc:
        raise ConfigError(f"{spec.source}: cannot export: {exc}") from None


def write_library(lib: CLibrary, folder: Path) -> None:
    """Write ``twip_controller.h/.c/.json`` into ``folder`` (which must exist)."""
    lib.write(folder)


def check_out_folder(out: Path) -> None:
    """The output folder must be a folder or not exist (never a file)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: expected a folder (it is replaced), but a file of that "
                          "name exists")


def export_firmware(scenario: str | Path, out: str | Path, *, target: str = "c",
                    precision: str = "float", measure: bool = False) -> dict[str, Any]:
    """Export a scenario's controller and estimator (module docstring for the layout).

    Parameters
    ----------
    scenario : str or Path
        Scenario TOML file.
    out : str or Path
        Output folder, replaced whole (must not be a file).
    target : {"c", "arduino"}
        The C library alone, or with the Arduino sketch for the MPU-6050 + encoder robot.
    precision : {"float", "double"}
        ``twip_real`` of the library (an ATmega328P has 32-bit doubles: use float there).
    measure : bool
        Also build the library for the ATmega328P and run it in simavr on readings recorded
        from the scenario (:func:`twipkit.export.pil.measure_budget`): flash, RAM, cycles
        per step against the budget, under ``budget`` (skipped, with the reason, when the
        AVR tools are missing).

    Returns
    -------
    dict
        The manifest written as ``twip_controller.json`` plus ``files`` (written paths).

    Raises
    ------
    ConfigError
        Unknown target or precision, an output path that is a file, a design with no C form,
        or (arduino) a scenario whose sensors the sketch's hardware does not have.
    """
    out = Path(out)
    if target not in TARGETS:
        raise ConfigError(f"--target: expected one of {', '.join(TARGETS)}; got {target!r}")
    if precision not in PRECISIONS:
        raise ConfigError(f"--precision: expected one of {', '.join(PRECISIONS)}; got "
                          f"{precision!r}")
    check_out_folder(out)
    laws = build_laws(scenario)
    lib = library_for(laws, precision)
    sketch = None
    if target == "arduino":
        from twipkit.export.arduino import arduino_files

        sketch = arduino_files(laws, lib)        # raises before anything is written
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        write_library(lib, tmp)
        if sketch is not None:
            for rel, text in sketch.items():
                path = tmp / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    report: dict[str, Any] = {**lib.manifest, "target": target, "files": files}
    if measure:
        from twipkit.export.pil import measure_budget

        float_lib = lib if precision == "float" else library_for(laws, "float")
        report["budget"] = measure_budget(laws, out, float_lib)
    return report
