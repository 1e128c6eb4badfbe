"""Software in the loop: an exported C library as the controller and estimator of a simulation.

:class:`FirmwareLibrary` loads a host build of ``twip_controller.c`` (ctypes) and keeps one
``twip_state`` per robot. :func:`firmware_laws` wraps it as the engine's two per-tick laws --
an :class:`~twipkit.estimation.base.Estimator` that hands the simulated sensors' readings to
``twip_update_estimate`` and a :class:`~twipkit.control.base.Controller` that calls
``twip_control`` -- so the engine's own tick loop runs the C code (no second loop): its
commands drive the simulated actuators. With ``shadow``, the scenario's own laws are run
on the engine beside it (:func:`run_with_firmware`): a :class:`~twipkit.sim.engine.Stepper`
of the same scenario driven by the C library's commands, so its plant, its sensors' readings
and the held command are those the C code saw, tick by tick, and :class:`LoopRecord` keeps
both commands and both estimates for comparison.

With no estimator in the scenario (ideal sensing) the controller's observation -- the true
state -- is the library's reading.
"""

from __future__ import annotations

import ctypes
import json
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twipkit.control.base import Controller, check_step_arrays
from twipkit.errors import ConfigError
from twipkit.estimation.base import Estimator, check_command, check_measurements
from twipkit.export.toolchain import build_host_library

if TYPE_CHECKING:  # annotations only
    from twipkit.model.plant import Plant

__all__ = ["FirmwareLibrary", "LoopRecord", "firmware_laws", "load_exported", "run_with_firmware"]


class FirmwareLibrary:
    """A compiled ``twip_controller`` shared library and one state per robot.

    Parameters
    ----------
    library : Path
        The shared library (:func:`~twipkit.export.toolchain.build_host_library`).
    manifest : dict
        ``twip_controller.json`` of the export.
    """

    def __init__(self, library: Path, manifest: Mapping[str, Any]) -> None:
        self.manifest = dict(manifest)
        self.precision = manifest["precision"]
        self.dtype = np.float32 if self.precision == "float" else np.float64
        self.readings = tuple(r["name"] for r in manifest["readings"])
        self.dt = float(manifest["dt"])
        self._lib = ctypes.CDLL(str(library))
        real = ctypes.c_float if self.precision == "float" else ctypes.c_double
        ptr = ctypes.c_void_p
        for name, args in (("twip_init", [ptr]), ("twip_update_estimate", [ptr, ptr]),
                           ("twip_control", [ptr, ptr, ptr]),
                           ("twip_step", [ptr, ptr, ptr, ptr])):
            fn = getattr(self._lib, name)
            fn.argtypes, fn.restype = args, None
        self._lib.twip_set_param.argtypes = [ptr, ctypes.c_uint, real]
        self._lib.twip_set_param.restype = ctypes.c_int
        self._lib.twip_state_size.restype = ctypes.c_uint
        self.state_size = int(self._lib.twip_state_size())
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        """``twip_init`` for ``batch`` robots."""
        self.batch = int(batch)
        self._states = np.zeros(self.batch * self.state_size + 16, dtype=np.uint8)
        base = self._states.ctypes.data
        self._base = base + (-base) % 16
        for i in range(self.batch):
            self._lib.twip_init(self._ptr(i))

    def _ptr(self, i: int) -> int:
        return self._base + i * self.state_size

    def _view(self, i: int, start: int, count: int) -> np.ndarray:
        item = np.dtype(self.dtype).itemsize
        raw = (ctypes.c_char * (count * item)).from_address(self._ptr(i) + start * item)
        return np.frombuffer(raw, dtype=self.dtype).astype(float)

    def update_estimate(self, readings: np.ndarray) -> np.ndarray:
        """``twip_update_estimate`` for every robot; readings (N, n_readings) -> xhat (N, 6)."""
        r = np.ascontiguousarray(readings, dtype=self.dtype)
        out = np.empty((self.batch, 6))
        for i in range(self.batch):
            self._lib.twip_update_estimate(self._ptr(i), r[i].ctypes.data)
            out[i] = self._view(i, 0, 6)         # xhat is the struct's first member
        return out

    def control(self, reference: np.ndarray) -> np.ndarray:
        """``twip_control`` for every robot; reference (N, 6) -> command (N, 2)."""
        ref = np.ascontiguousarray(reference, dtype=self.dtype)
        u = np.zeros((self.batch, 2), dtype=self.dtype)
        for i in range(self.batch):
            self._lib.twip_control(self._ptr(i), ref[i].ctypes.data, u[i].ctypes.data)
        return u.astype(float)

    def step(self, readings: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``twip_step`` for every robot: (N, n_readings), (N, 6) -> (N, 2)."""
        r = np.ascontiguousarray(readings, dtype=self.dtype)
        ref = np.ascontiguousarray(reference, dtype=self.dtype)
        u = np.zeros((self.batch, 2), dtype=self.dtype)
        for i in range(self.batch):
            self._lib.twip_step(self._ptr(i), r[i].ctypes.data, ref[i].ctypes.data,
                                u[i].ctypes.data)
        return u.astype(float)

    def set_param(self, index: int, value: float, robot: int = 0) -> bool:
        """``twip_set_param``: True if the library accepted the value."""
        return bool(self._lib.twip_set_param(self._ptr(robot), int(index), float(value)))


def load_exported(folder: str | Path, build_dir: Path | None = None) -> FirmwareLibrary:
    """Compile (host gcc) and load an exported folder's library.

    Raises
    ------
    ConfigError
        The folder holds no export (``twip_controller.json`` / ``.c``), or gcc is missing.
    """
    folder = Path(folder)
    manifest_path = folder / "twip_controller.json"
    if not folder.is_dir() or not manifest_path.is_file() or \
            not (folder / "twip_controller.c").is_file():
        raise ConfigError(f"--controller-from {folder}: expected a folder written by `twip "
                          "export firmware` (twip_controller.c and twip_controller.json)")
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != "twipkit-firmware-1":
        raise ConfigError(f"{manifest_path}: not a twipkit firmware manifest (format "
                          f"{manifest.get('format')!r})")
    build = Path(tempfile.mkdtemp(prefix="twip-sil-")) if build_dir is None else build_dir
    return FirmwareLibrary(build_host_library(folder, build), manifest)


@dataclass
class LoopRecord:
    """Per-tick record of a run with the C library in the loop (lists of (N, k) arrays).

    ``readings``: what the C library was given (the library's readings, or the true state
    without an estimator); ``c_command``, ``c_estimate``: its outputs. With a shadow run
    (:func:`run_with_firmware`): ``py_command``, ``py_estimate``, the scenario's own laws on
    the engine, and ``py_readings``, what they were given (equal to ``readings`` when the
    shadow's plant follows the C run's, as it should). ``c_sync``: the C controller's state
    where the manifest names it (the Q-parameterised controller's).
    """

    t: list[float] = field(default_factory=list)
    c_command: list[np.ndarray] = field(default_factory=list)
    py_command: list[np.ndarray] = field(default_factory=list)
    c_estimate: list[np.ndarray] = field(default_factory=list)
    py_estimate: list[np.ndarray] = field(default_factory=list)
    readings: list[np.ndarray] = field(default_factory=list)
    py_readings: list[np.ndarray] = field(default_factory=list)
    c_sync: list[np.ndarray] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """The record as arrays of shape (ticks, N, k)."""
        return {k: np.asarray(getattr(self, k)) for k in
                ("t", "c_command", "py_command", "c_estimate", "py_estimate", "readings",
                 "py_readings")
                if getattr(self, k)}


class _Session:
    def __init__(self, lib: FirmwareLibrary, has_estimator: bool) -> None:
        self.lib = lib
        self.has_estimator = has_estimator
        self.record = LoopRecord()
        self._last = np.zeros((1, 2))

    def reset(self, batch: int) -> None:
        self.lib.reset(batch)
        self.record = LoopRecord()
        self._last = np.zeros((batch, 2))

    def estimate(self, t: float, measurements: Mapping[str, np.ndarray],
                 command: np.ndarray | None) -> np.ndarray:
        m = check_measurements(measurements, self.lib.readings, self.lib.batch)
        held = check_command(command, self.lib.batch)
        if self.lib.manifest.get("uses_previous_command") and not np.array_equal(
                held, self._last):
            raise ConfigError("the exported observer uses the command it computed last tick; "
                              "the simulation held another one (a computation delay "
                              "[scenario] delay_ticks > 0 has no C form here)")
        readings = np.stack([m[name] for name in self.lib.readings], axis=1)
        self.record.t.append(t)
        self.record.readings.append(readings)
        xhat = self.lib.update_estimate(readings)
        self.record.c_estimate.append(xhat)
        return xhat

    def control(self, t: float, observation: np.ndarray, reference: np.ndarray) -> np.ndarray:
        obs, ref = check_step_arrays(observation, reference, self.lib.batch)
        if not self.has_estimator:
            self.record.t.append(t)
            self.record.readings.append(obs.copy())
            self.lib.update_estimate(obs)
        u = self.lib.control(ref)
        self.record.c_command.append(u)
        if self.lib.manifest.get("sync") is not None:
            where = self.lib.manifest["sync"]
            self.record.c_sync.append(np.stack([self.lib._view(i, where["offset"],
                                                               where["size"])
                                                for i in range(self.lib.batch)]))
        self._last = u
        return u


class _FirmwareEstimator(Estimator):
    kind = "firmware"

    def __init__(self, session: _Session) -> None:
        super().__init__(dt=session.lib.dt)
        self._session = session

    @property
    def required_measurements(self) -> tuple[str, ...]:
        return self._session.lib.readings

    def reset(self, batch: int = 1) -> None:
        super().reset(batch)
        self._session.reset(batch)

    def update(self, t: float, measurements: Mapping[str, np.ndarray],
               command: np.ndarray | None) -> np.ndarray:
        return self._session.estimate(t, measurements, command)

    def describe(self) -> dict[str, Any]:
        return {"kind": "firmware", "dt": self.dt, "library": self._session.lib.manifest}


class _FirmwareController(Controller):
    kind = "firmware"

    def __init__(self, session: _Session) -> None:
        super().__init__(dt=session.lib.dt)
        self._session = session

    def reset(self, batch: int = 1) -> None:
        super().reset(batch)
        if not self._session.has_estimator:
            self._session.reset(batch)

    def step(self, t: float, observation: np.ndarray, reference: np.ndarray) -> np.ndarray:
        return self._session.control(t, observation, reference)

    def describe(self) -> dict[str, Any]:
        return {"kind": "firmware", "dt": self.dt,
                "library": {k: v for k, v in self._session.lib.manifest.items()
                            if k in ("title", "controller", "estimator", "precision")}}


def firmware_laws(lib: FirmwareLibrary, *, has_estimator: bool
                  ) -> tuple[Controller, Estimator | None, LoopRecord]:
    """The engine laws that run ``lib``: (controller, estimator or None, its record).

    The record is replaced at every reset; after a run read ``controller.session.record``.
    """
    session = _Session(lib, has_estimator)
    controller = _FirmwareController(session)
    estimator = _FirmwareEstimator(session) if has_estimator else None
    controller.session = session  # type: ignore[attr-defined]
    return controller, estimator, session.record


def run_with_firmware(scenario: Any, lib: FirmwareLibrary, *, shadow: bool = False,
                      sync: bool = False, progress: Any = None) -> tuple[Any, LoopRecord]:
    """Run a scenario with ``lib`` as its controller and estimator (engine loop, its sensors,
    actuators, disturbances).

    ``shadow``: the scenario's own controller and estimator are then run on the engine on
    what the C code saw: a :class:`~twipkit.sim.engine.Stepper` of the same scenario (same
    plant, sensors and noise streams, actuator, disturbances) advanced tick by tick with the
    C library's commands, asked at each tick for its estimate and its controller's command
    (``py_estimate``, ``py_command`` in the record; ``py_readings`` what they were given).
    ``sync``: after each tick the shadow controller's state is set to the C library's (only
    for controllers whose manifest names it: the Q-parameterised one), so each tick compares
    the law itself, not rounding amplified by the controller's unstable modes.

    Returns the :class:`~twipkit.sim.result.SimResult` and the :class:`LoopRecord`.
    """
    from twipkit.config.assembly import assemble

    made: dict[str, Any] = {}

    def laws(model: Plant, controller: Any, estimator: Any) -> tuple[Any, Any]:
        if not np.isclose(controller.dt, lib.dt, rtol=1e-12, atol=0):
            raise ConfigError(f"the exported library runs every {lib.dt} s; the scenario's "
                              f"controller every {controller.dt} s")
        if (estimator is None) != (lib.manifest["estimator_kind"] == "none"):
            raise ConfigError("the exported library and the scenario disagree on the "
                              f"estimator: library {lib.manifest['estimator']}, scenario "
                              f"{'none' if estimator is None else estimator.kind}")
        c, e, _ = firmware_laws(lib, has_estimator=estimator is not None)
        made.update(controller=c, py=(controller, estimator))
        return c, e

    inputs = assemble(scenario, laws=laws)
    result = inputs.simulate(progress=progress)
    record = made["controller"].session.record
    if shadow:
        _shadow(inputs, lib, *made["py"], record,
                sync=sync and lib.manifest.get("sync") is not None)
    return result, record


def _shadow(inputs: Any, lib: FirmwareLibrary, controller: Any, estimator: Any,
            record: LoopRecord, *, sync: bool) -> None:
    """The scenario's own laws on the engine, fed the C run's commands (run_with_firmware)."""
    from twipkit.sim.engine import Stepper

    kw = inputs.engine_kwargs()
    stepper = Stepper(inputs.model, controller, x0=kw["x0"], actuator=kw["actuator"],
                      sensors=kw["sensors"], estimator=estimator,
                      disturbances=kw["disturbances"], params=kw["params"],
                      substeps=kw["substeps"], delay_ticks=kw["delay_ticks"],
                      fall_limit=kw["fall_limit"], reference=kw["reference"])
    ticks = len(record.c_command)
    for k in range(ticks):
        if estimator is not None:
            readings = stepper.readings
            record.py_readings.append(np.stack([readings[key] for key in lib.readings],
                                               axis=1))
            record.py_estimate.append(stepper.estimate)
        else:
            record.py_readings.append(stepper.state)
        record.py_command.append(stepper.command())
        if sync:
            # the shadow continues from the C controller's state (the compiled state-space
            # controller's state row is xk, then its first-tick flag)
            cst = stepper._s.state["cst"]
            cst[:, :record.c_sync[k].shape[1]] = record.c_sync[k]
        if k + 1 < ticks:
            stepper.advance(commands=record.c_command[k])
