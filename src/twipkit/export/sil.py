"""Software in the loop: an exported C library as the controller and estimator of a simulation.

:class:`FirmwareLibrary` loads a host build of ``twip_controller.c`` (ctypes) and keeps one
``twip_state`` per robot. :func:`firmware_laws` wraps it as the engine's two per-tick laws --
an :class:`~twipkit.estimation.base.Estimator` that hands the simulated sensors' readings to
``twip_update_estimate`` and a :class:`~twipkit.control.base.Controller` that calls
``twip_control`` -- so the engine's own tick loop runs the C code (no second loop): its
commands drive the simulated actuators. With ``shadow`` (the scenario's Python laws), every
tick also runs the Python estimator and controller on the same readings and the same held
command, and :class:`LoopRecord` keeps both commands and both estimates for comparison.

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
    """Per-tick record of a run with the C library in the loop (lists of (N, k) arrays)."""

    t: list[float] = field(default_factory=list)
    c_command: list[np.ndarray] = field(default_factory=list)
    py_command: list[np.ndarray] = field(default_factory=list)
    c_estimate: list[np.ndarray] = field(default_factory=list)
    py_estimate: list[np.ndarray] = field(default_factory=list)
    readings: list[np.ndarray] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """The record as arrays of shape (ticks, N, k)."""
        return {k: np.asarray(getattr(self, k)) for k in
                ("t", "c_command", "py_command", "c_estimate", "py_estimate", "readings")
                if getattr(self, k)}


class _Session:
    def __init__(self, lib: FirmwareLibrary, shadow: tuple[Any, Any] | None,
                 has_estimator: bool, sync: bool = False) -> None:
        self.sync = sync and lib.manifest.get("sync") is not None
        self.lib = lib
        self.shadow = shadow
        self.has_estimator = has_estimator
        self.record = LoopRecord()
        self._py_estimate: np.ndarray | None = None
        self._last = np.zeros((1, 2))

    def reset(self, batch: int) -> None:
        self.lib.reset(batch)
        self.record = LoopRecord()
        self._last = np.zeros((batch, 2))
        if self.shadow is not None:
            controller, estimator = self.shadow
            controller.reset(batch)
            if estimator is not None:
                estimator.reset(batch)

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
        if self.shadow is not None and self.shadow[1] is not None:
            self._py_estimate = np.asarray(self.shadow[1].update(t, measurements, held),
                                           dtype=float)
            self.record.py_estimate.append(self._py_estimate)
        return xhat

    def control(self, t: float, observation: np.ndarray, reference: np.ndarray) -> np.ndarray:
        obs, ref = check_step_arrays(observation, reference, self.lib.batch)
        if not self.has_estimator:
            self.record.t.append(t)
            self.record.readings.append(obs.copy())
            self.lib.update_estimate(obs)
            self._py_estimate = obs
        u = self.lib.control(ref)
        self.record.c_command.append(u)
        if self.shadow is not None:
            self.record.py_command.append(np.asarray(
                self.shadow[0].step(t, self._py_estimate, ref), dtype=float))
            if self.sync:
                # the Python controller continues from the C state: each tick compares the
                # law itself, not rounding amplified by the controller's unstable modes
                where = self.lib.manifest["sync"]
                for i in range(self.lib.batch):
                    self.shadow[0]._xk[i] = self.lib._view(i, where["offset"], where["size"])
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


def firmware_laws(lib: FirmwareLibrary, *, has_estimator: bool,
                  shadow: tuple[Any, Any] | None = None, sync: bool = False
                  ) -> tuple[Controller, Estimator | None, LoopRecord]:
    """The engine laws that run ``lib``: (controller, estimator or None, its record).

    ``sync``: after each tick, the shadow controller's internal state is set to the C
    library's (only for controllers whose manifest names it: the Q-parameterised one). The
    record is replaced at every reset; after a run read ``controller.session.record``.
    """
    session = _Session(lib, shadow, has_estimator, sync)
    controller = _FirmwareController(session)
    estimator = _FirmwareEstimator(session) if has_estimator else None
    controller.session = session  # type: ignore[attr-defined]
    return controller, estimator, session.record


def run_with_firmware(scenario: Any, lib: FirmwareLibrary, *, shadow: bool = False,
                      sync: bool = False, progress: Any = None) -> tuple[Any, LoopRecord]:
    """Run a scenario with ``lib`` as its controller and estimator (engine loop, its sensors,
    actuators, disturbances); ``shadow`` also runs the Python laws on the same readings.

    Returns the :class:`~twipkit.sim.result.SimResult` and the :class:`LoopRecord`.
    """
    from twipkit.config.assembly import run_scenario

    made: dict[str, Any] = {}

    def laws(model: Plant, controller: Any, estimator: Any) -> tuple[Any, Any]:
        if not np.isclose(controller.dt, lib.dt, rtol=1e-12, atol=0):
            raise ConfigError(f"the exported library runs every {lib.dt} s; the scenario's "
                              f"controller every {controller.dt} s")
        if (estimator is None) != (lib.manifest["estimator_kind"] == "none"):
            raise ConfigError("the exported library and the scenario disagree on the "
                              f"estimator: library {lib.manifest['estimator']}, scenario "
                              f"{'none' if estimator is None else estimator.kind}")
        c, e, _ = firmware_laws(lib, has_estimator=estimator is not None,
                                shadow=(controller, estimator) if shadow else None,
                                sync=sync)
        made["controller"] = c
        return c, e

    result = run_scenario(scenario, progress=progress, laws=laws)
    return result, made["controller"].session.record
