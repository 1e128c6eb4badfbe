"""The robot log format: a CSV of time, commands and sensor readings, with a sidecar TOML.

A log is two files with the same stem, ``run.csv`` and ``run.toml`` (docs/robot-log.md is the
user's reference; this docstring is the same schema, briefly).

``run.csv``: a header row, then one row per sample. Lines starting with ``#`` are skipped
(a firmware banner). Columns, in any order:

============== ============================================== ====================
column         meaning                                        units (sidecar)
============== ============================================== ====================
t              sample time, strictly increasing                s, ms, us
u_left/right   the command sent to each wheel at that sample  ``[commands] unit``
enc_left/right wheel angle relative to the body, + = forward   counts, rad
gyro_pitch     body pitch rate, + = leaning forward faster     lsb, rad/s
gyro_yaw       body yaw rate about its up axis, + = left       lsb, rad/s
accel_forward  specific force along the body's forward axis   lsb, m/s^2
accel_up       specific force along the body's up axis         lsb, m/s^2
tilt           inclinometer tilt, + = forward                  lsb, rad
anything else  must be listed with unit ``ignore``             ignore
============== ============================================== ====================

``run.toml``::

    [log]
    version = 1                     # this schema
    robot = "my robot"              # optional, what it was recorded on
    notes = "..."                   # optional

    [commands]
    unit = "duty"                   # "torque" (N m), "voltage" (V) or "duty" (in [-1, 1])
    battery_voltage = 12.0          # V; required with "duty": voltage = duty * battery_voltage

    [columns]                       # every CSV column except u_left/u_right: its unit
    t = "ms"
    enc_left = "counts"
    gyro_pitch = "lsb"
    debug_phi = "ignore"

    [sensors.encoders]              # required with enc_* columns
    counts_per_rev = 1024           # counts per wheel revolution (after gearing/quadrature)
    rate_hz = 200.0                 # optional: sample rate, Hz

    [sensors.gyro]                  # required with gyro_* columns
    lsb = 1.3323e-4                 # rad/s per count; required with unit "lsb"
    full_scale = 4.3633             # rad/s, optional: readings saturate at +/- this
    rate_hz = 200.0                 # optional
    bandwidth_hz = 42.0             # optional: first-order low-pass corner, Hz

    [sensors.accelerometer]         # required with accel_* columns
    mount_height = 0.10             # m above the axle along the body's up axis (required)
    lsb = 5.9855e-4                 # m/s^2 per count; required with unit "lsb"
    full_scale = 19.62              # m/s^2, optional
    rate_hz = 200.0                 # optional

    [sensors.tilt]                  # optional with a tilt column
    lsb = 1.0e-3                    # rad per count; required with unit "lsb"
    full_scale = 0.35               # rad, optional
    rate_hz = 125.0                 # optional
    bandwidth_hz = 125.0            # optional

A raw value times its ``lsb`` (or ``2 pi / counts_per_rev`` for encoder counts) is the SI
reading. The sensor models are twipkit's own (:mod:`twipkit.sim.sensors`), so readings in a
log mean what the simulator's readings mean; :func:`write_log` writes a simulation in this
format.

:func:`read_log` checks everything before returning and raises :class:`~twipkit.errors.LogError`
with a one-line message naming the file, the key or column and row, what was expected and what
was given.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import LogError
from twipkit.io import read_toml
from twipkit.validation import check_number

__all__ = ["COMMAND_UNITS", "LOG_COLUMNS", "LOG_VERSION", "RobotLog", "read_log",
           "sidecar_path", "write_log", "write_log_arrays"]

LOG_VERSION = 1
"""The schema version this module reads and writes."""

COMMAND_UNITS: dict[str, str] = {"torque": "N m", "voltage": "V", "duty": "1"}
"""Command unit names in the sidecar and the SI unit each means."""

# log column -> (sensor table, engine measurement key, allowed units)
LOG_COLUMNS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "enc_left": ("encoders", "wheel_left", ("counts", "rad")),
    "enc_right": ("encoders", "wheel_right", ("counts", "rad")),
    "gyro_pitch": ("gyro", "gyro_pitch", ("lsb", "rad/s")),
    "gyro_yaw": ("gyro", "gyro_yaw", ("lsb", "rad/s")),
    "accel_forward": ("accelerometer", "accel_forward", ("lsb", "m/s^2")),
    "accel_up": ("accelerometer", "accel_up", ("lsb", "m/s^2")),
    "tilt": ("tilt", "tilt", ("lsb", "rad")),
}
"""Sensor columns a log may have: the sensor table describing it, the simulator's measurement
key it corresponds to, and the units it may be written in."""

_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_COMMAND_COLUMNS = ("u_left", "u_right")
# sensor table -> {key: (required?, kind)}; kind "int" or "positive" or "non_negative"
_SENSOR_KEYS: dict[str, dict[str, str]] = {
    "encoders": {"counts_per_rev": "int", "rate_hz": "positive"},
    "gyro": {"lsb": "positive", "full_scale": "positive", "rate_hz": "positive",
             "bandwidth_hz": "positive"},
    "accelerometer": {"mount_height": "non_negative", "lsb": "positive",
                      "full_scale": "positive", "rate_hz": "positive"},
    "tilt": {"lsb": "positive", "full_scale": "positive", "rate_hz": "positive",
             "bandwidth_hz": "positive"},
}
_SECTIONS = ("log", "commands", "columns", "sensors")


def sidecar_path(csv_path: str | Path) -> Path:
    """The sidecar TOML of a log CSV: same folder and stem, suffix ``.toml``."""
    return Path(csv_path).with_suffix(".toml")


@dataclass(frozen=True, eq=False)
class RobotLog:
    """A robot log read and checked, readings in SI units.

    Attributes
    ----------
    path : Path
        The CSV file.
    t : numpy.ndarray (T,)
        Sample times, s, strictly increasing (as logged: not shifted to start at 0).
    commands : numpy.ndarray (T, 2)
        The command sent to (left, right) at each sample, in :attr:`command_unit`.
    command_unit : str
        ``"torque"`` (N m), ``"voltage"`` (V) or ``"duty"`` (in [-1, 1]).
    battery_voltage : float or None
        V, for ``"duty"`` commands.
    readings : dict of str to numpy.ndarray (T,)
        Sensor readings by the simulator's measurement key (``wheel_left``, ``gyro_pitch``,
        ...), SI units (rad, rad/s, m/s^2).
    sensors : dict of str to dict
        The sidecar's sensor models (``encoders``, ``gyro``, ``accelerometer``, ``tilt``),
        SI units, only those the log's columns use.
    robot : str
        What the log was recorded on (empty if the sidecar does not say).
    notes : str
        The sidecar's notes.
    """

    path: Path
    t: np.ndarray
    commands: np.ndarray
    command_unit: str
    battery_voltage: float | None
    readings: dict[str, np.ndarray]
    sensors: dict[str, dict[str, Any]]
    robot: str = ""
    notes: str = ""
    ignored: tuple[str, ...] = field(default=())

    @property
    def n_samples(self) -> int:
        """Number of rows T."""
        return int(self.t.shape[0])

    def sample_period(self, *, jitter: float = 0.01) -> float:
        """The log's sample period, s, if it is uniform to ``jitter`` (fraction) of it.

        Raises
        ------
        LogError
            If the spacing of ``t`` varies by more than ``jitter`` times its median.
        """
        steps = np.diff(self.t)
        if steps.size == 0:
            raise LogError(f"{self.path}: a log needs at least two samples; got one")
        dt = float(np.median(steps))
        worst = int(np.argmax(np.abs(steps - dt)))
        if abs(steps[worst] - dt) > jitter * dt:
            raise LogError(f"{self.path}: samples must be evenly spaced (within "
                           f"{jitter:.0%} of {dt:g} s) to be replayed tick by tick; rows "
                           f"{worst + 2} to {worst + 3} are {steps[worst]:g} s apart")
        return dt

    def plant_input(self, input_unit: str) -> np.ndarray:
        """The commands as the robot model's input, (T, 2): N m for a torque-input robot,
        V for a robot with motors (``duty * battery_voltage`` for duty commands).

        Raises
        ------
        LogError
            If the log's command unit does not fit the robot (torques for a motor robot or
            voltages for a torque robot).
        """
        if input_unit == "N m":
            if self.command_unit != "torque":
                raise LogError(f"{self.path}: the robot's inputs are wheel torques (N m, no "
                               f"[motor] table) but the log's commands are "
                               f"{self.command_unit!r}; give the robot its [motor] table")
            return self.commands.copy()
        if self.command_unit == "torque":
            raise LogError(f"{self.path}: the robot has motors (voltage inputs) but the log's "
                           "commands are torques; use a robot file without [motor]")
        if self.command_unit == "duty":
            return self.commands * float(self.battery_voltage)  # type: ignore[arg-type]
        return self.commands.copy()

    def sensor_suite(self, *, biases: dict[str, float] | None = None) -> Any:
        """The simulator's noise-free sensors for this log's columns (the model side of a fit).

        Encoders are modelled without their quantisation (a step function has no useful
        derivative): a fit treats it as noise of variance ``q^2 / 12`` around the
        mid-step (:func:`twipkit.identify.fit`).

        Parameters
        ----------
        biases : dict, optional
            Constant biases by measurement key (``gyro_pitch``, ``gyro_yaw`` in rad/s,
            ``accel_forward``, ``accel_up`` in m/s^2).
        """
        from twipkit.sim.sensors import Accelerometer, Gyro, SensorSuite, TiltSensor, WheelEncoders

        b = biases or {}
        keys = set(self.readings)
        out = []
        if "encoders" in self.sensors:
            enc = self.sensors["encoders"]
            # 2**40 counts per turn: quantisation below 1e-11 rad, i.e. none
            out.append(WheelEncoders(rate_hz=enc.get("rate_hz"), counts_per_rev=2 ** 40))
        if keys & {"gyro_pitch", "gyro_yaw"}:
            g = self.sensors.get("gyro", {})
            out.append(Gyro(rate_hz=g.get("rate_hz"), range=g.get("full_scale"),
                            bandwidth_hz=g.get("bandwidth_hz"),
                            bias=(b.get("gyro_pitch", 0.0), b.get("gyro_yaw", 0.0))))
        if keys & {"accel_forward", "accel_up"}:
            a = self.sensors["accelerometer"]
            out.append(Accelerometer(rate_hz=a.get("rate_hz"), mount_height=a["mount_height"],
                                     range=a.get("full_scale"),
                                     bias=(b.get("accel_forward", 0.0),
                                           b.get("accel_up", 0.0))))
        if "tilt" in keys:
            ts = self.sensors.get("tilt", {})
            out.append(TiltSensor(rate_hz=ts.get("rate_hz"), resolution=0.0,
                                  bandwidth_hz=ts.get("bandwidth_hz"),
                                  range=ts.get("full_scale")))
        return SensorSuite(out)

    def resolution(self, key: str) -> float:
        """The reading's quantisation step in SI units (0 if unknown or continuous)."""
        if key in ("wheel_left", "wheel_right"):
            cpr = self.sensors.get("encoders", {}).get("counts_per_rev")
            return 2.0 * math.pi / cpr if cpr else 0.0
        table = {"gyro_pitch": "gyro", "gyro_yaw": "gyro", "accel_forward": "accelerometer",
                 "accel_up": "accelerometer", "tilt": "tilt"}[key]
        return float(self.sensors.get(table, {}).get("lsb", 0.0))

    def window(self, start: int, stop: int) -> RobotLog:
        """Rows ``start:stop`` as a log of their own (same sidecar)."""
        return RobotLog(path=self.path, t=self.t[start:stop], commands=self.commands[start:stop],
                        command_unit=self.command_unit, battery_voltage=self.battery_voltage,
                        readings={k: v[start:stop] for k, v in self.readings.items()},
                        sensors=self.sensors, robot=self.robot, notes=self.notes,
                        ignored=self.ignored)


# --------------------------------------------------------------------------- reading
def _sidecar(path: Path) -> dict[str, Any]:
    side = sidecar_path(path)
    if not side.is_file():
        raise LogError(f"{path}: no sidecar {side.name} beside it; a log needs one naming the "
                       "command unit, each column's unit and the sensor models "
                       "(docs/robot-log.md)")
    data = read_toml(side, what="log sidecar", error=LogError)
    for section in data:
        if section not in _SECTIONS:
            raise LogError(f"{side}: unknown section [{section}]; expected "
                           f"{', '.join('[' + s + ']' for s in _SECTIONS)}")
    return data


def _table(data: dict[str, Any], name: str, side: Path, *, required: bool,
           keys: tuple[str, ...] | None) -> dict[str, Any]:
    if name not in data:
        if required:
            raise LogError(f"{side}: missing section [{name}]")
        return {}
    table = data[name]
    if not isinstance(table, dict):
        raise LogError(f"{side}: [{name}] must be a table of keys; got {table!r}")
    if keys is not None:
        for key in table:
            if key not in keys:
                raise LogError(f"{side}: unknown key {name}.{key}; expected one of "
                               f"{', '.join(keys)}")
    return table


def _number(value: Any, what: str, side: Path, kind: str) -> float | int:
    """A sidecar number (twipkit.validation.check_number, naming the sidecar file)."""
    return check_number(value, what, integer=kind == "int",
                        positive=kind in ("positive", "int"),
                        non_negative=kind == "non_negative", error=LogError, where=str(side))


def _parse_csv(path: Path) -> tuple[list[str], np.ndarray, list[int]]:
    if not path.is_file():
        raise LogError(f"log file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"{path}: cannot be read ({exc})") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise LogError(f"{path}: empty; expected a header row (t, u_left, u_right, ...) and "
                       "rows of numbers")
    rows = list(csv.reader([line for _, line in lines]))
    header = [h.strip() for h in rows[0]]
    seen: set[str] = set()
    for name in header:
        if not name:
            raise LogError(f"{path}: the header has an empty column name")
        if name in seen:
            raise LogError(f"{path}: column {name!r} appears twice in the header")
        seen.add(name)
    values = np.empty((len(rows) - 1, len(header)))
    line_numbers = [n for n, _ in lines[1:]]
    for i, (row, line_no) in enumerate(zip(rows[1:], line_numbers)):
        if len(row) != len(header):
            raise LogError(f"{path}: line {line_no} has {len(row)} values; the header has "
                           f"{len(header)} columns")
        for j, cell in enumerate(row):
            try:
                values[i, j] = float(cell)
            except ValueError:
                raise LogError(f"{path}: line {line_no}, column {header[j]!r}: expected a "
                               f"number; got {cell.strip()!r}") from None
    return header, values, line_numbers


def read_log(path: str | Path) -> RobotLog:
    """Read and check a robot log (``run.csv`` + ``run.toml``; module docstring for the schema).

    Parameters
    ----------
    path : str or Path
        The CSV file; its sidecar is the ``.toml`` file with the same stem beside it.

    Returns
    -------
    RobotLog
        Time in s, commands in the logged unit, readings in SI units.

    Raises
    ------
    LogError
        A missing file or sidecar, a missing or non-monotonic ``t``, a non-number, NaN or
        infinite value, a column the sidecar does not describe, an unknown unit, key or
        section, a missing sensor model, a duty outside [-1, 1].
    """
    path = Path(path)
    side = sidecar_path(path)
    data = _sidecar(path)
    header, values, line_numbers = _parse_csv(path)

    log_t = _table(data, "log", side, required=True, keys=("version", "robot", "notes"))
    version = log_t.get("version")
    if version != LOG_VERSION:
        raise LogError(f"{side}: log.version must be {LOG_VERSION} (the schema twipkit reads); "
                       f"got {version!r}")
    for key in ("robot", "notes"):
        if key in log_t and not isinstance(log_t[key], str):
            raise LogError(f"{side}: log.{key} must be a string; got {log_t[key]!r}")

    cmd = _table(data, "commands", side, required=True, keys=("unit", "battery_voltage"))
    unit = cmd.get("unit")
    if unit not in COMMAND_UNITS:
        raise LogError(f"{side}: commands.unit must be one of "
                       f"{', '.join(repr(u) for u in COMMAND_UNITS)}; got {unit!r}")
    battery = None
    if unit == "duty":
        if "battery_voltage" not in cmd:
            raise LogError(f"{side}: commands.battery_voltage (V) is required with duty "
                           "commands (the voltage is duty * battery_voltage)")
        battery = float(_number(cmd["battery_voltage"], "commands.battery_voltage (V)", side,
                                "positive"))
    elif "battery_voltage" in cmd:
        raise LogError(f"{side}: commands.battery_voltage is only for duty commands; the "
                       f"commands are {unit!r}")

    for required in ("t", *_COMMAND_COLUMNS):
        if required not in header:
            what = "sample time (s)" if required == "t" else "command sent to that wheel"
            raise LogError(f"{path}: missing column {required!r} ({what}); its columns: "
                           f"{', '.join(header)}")
    columns = _table(data, "columns", side, required=True, keys=None)
    for name, col_unit in columns.items():
        if name in _COMMAND_COLUMNS:
            raise LogError(f"{side}: columns.{name}: the command columns take their unit from "
                           "[commands] unit; remove it here")
        if name not in header:
            raise LogError(f"{side}: columns.{name} describes a column that {path.name} does "
                           f"not have (its columns: {', '.join(header)})")
        if not isinstance(col_unit, str):
            raise LogError(f"{side}: columns.{name} must be a unit string; got {col_unit!r}")
        if name == "t":
            allowed: tuple[str, ...] = tuple(_TIME_UNITS)
        elif name in LOG_COLUMNS:
            allowed = LOG_COLUMNS[name][2]
        else:
            allowed = ("ignore",)
        if col_unit not in allowed:
            what = "a column twipkit does not read" if name not in LOG_COLUMNS and name != "t" \
                else f"column {name!r}"
            raise LogError(f"{side}: columns.{name}: unknown unit {col_unit!r} for {what}; "
                           f"expected {' or '.join(repr(a) for a in allowed)}")

    if "t" not in columns:
        raise LogError(f"{side}: missing key columns.t (the time unit: "
                       f"{', '.join(repr(u) for u in _TIME_UNITS)})")
    for name in header:
        if name not in columns and name not in _COMMAND_COLUMNS:
            known = name in LOG_COLUMNS
            hint = (f"its unit ({' or '.join(repr(a) for a in LOG_COLUMNS[name][2])})" if known
                    else "'ignore' (twipkit reads only t, u_left, u_right, "
                         f"{', '.join(LOG_COLUMNS)})")
            raise LogError(f"{path}: column {name!r} is not described in {side.name}; add "
                           f"columns.{name} = {hint}")
    if values.shape[0] < 2:
        raise LogError(f"{path}: a log needs at least two rows of samples; got "
                       f"{values.shape[0]}")

    bad = ~np.isfinite(values)
    for j, name in enumerate(header):
        if columns.get(name) == "ignore":
            continue
        if bad[:, j].any():
            i = int(np.argmax(bad[:, j]))
            raise LogError(f"{path}: line {line_numbers[i]}, column {name!r}: expected a finite "
                           f"number; got {float(values[i, j])!r}")
    col = {name: values[:, j] for j, name in enumerate(header)}
    t = col["t"] * _TIME_UNITS[columns["t"]]
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise LogError(f"{path}: column 't' must be strictly increasing; line "
                       f"{line_numbers[i + 1]} has t = {float(col['t'][i + 1])!r} after "
                       f"{float(col['t'][i])!r}")
    commands = np.column_stack([col["u_left"], col["u_right"]])
    if unit == "duty" and np.any(np.abs(commands) > 1.0):
        i, j = np.argwhere(np.abs(commands) > 1.0)[0]
        raise LogError(f"{path}: line {line_numbers[i]}, column {_COMMAND_COLUMNS[j]!r}: a "
                       f"duty must be in [-1, 1]; got {float(commands[i, j])!r}")

    sensors_in = _table(data, "sensors", side, required=False, keys=tuple(_SENSOR_KEYS))
    used = {LOG_COLUMNS[n][0] for n in header if n in LOG_COLUMNS}
    sensors: dict[str, dict[str, Any]] = {}
    for name, table in sensors_in.items():
        if not isinstance(table, dict):
            raise LogError(f"{side}: [sensors.{name}] must be a table of keys")
        spec = _SENSOR_KEYS[name]
        settings: dict[str, Any] = {}
        for key, value in table.items():
            if key not in spec:
                raise LogError(f"{side}: unknown key sensors.{name}.{key}; expected one of "
                               f"{', '.join(spec)}")
            settings[key] = _number(value, f"sensors.{name}.{key}", side, spec[key])
        if name in used:
            sensors[name] = settings
    if "encoders" in used and "counts_per_rev" not in sensors.get("encoders", {}):
        raise LogError(f"{side}: missing key sensors.encoders.counts_per_rev (the log has "
                       "encoder columns)")
    if "accelerometer" in used and "mount_height" not in sensors.get("accelerometer", {}):
        raise LogError(f"{side}: missing key sensors.accelerometer.mount_height (m above the "
                       "axle; the log has accelerometer columns)")

    readings: dict[str, np.ndarray] = {}
    for name in header:
        if name not in LOG_COLUMNS:
            continue
        table, key, _ = LOG_COLUMNS[name]
        raw = col[name]
        col_unit = columns[name]
        if col_unit == "counts":
            scale = 2.0 * math.pi / sensors["encoders"]["counts_per_rev"]
        elif col_unit == "lsb":
            lsb = sensors.get(table, {}).get("lsb")
            if lsb is None:
                raise LogError(f"{side}: columns.{name} is in 'lsb' but sensors.{table}.lsb "
                               "(SI units per count) is missing")
            scale = lsb
        else:
            scale = 1.0
        readings[key] = raw * scale
    return RobotLog(path=path, t=t, commands=commands, command_unit=unit,
                    battery_voltage=battery, readings=readings, sensors=sensors,
                    robot=str(log_t.get("robot", "")), notes=str(log_t.get("notes", "")),
                    ignored=tuple(n for n in header if columns.get(n) == "ignore"))


# --------------------------------------------------------------------------- writing
def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def _sensor_tables(result: Any) -> dict[str, dict[str, Any]]:
    """Sidecar sensor tables from a SimResult's description of its sensors."""
    out: dict[str, dict[str, Any]] = {}
    for d in result.description.get("sensors", []) or []:
        name = d.get("name")
        table: dict[str, Any] = {}
        if d.get("rate_hz") is not None:
            table["rate_hz"] = float(d["rate_hz"])
        if name == "encoders":
            table["counts_per_rev"] = int(d["counts_per_rev"])
        elif name in ("gyro", "tilt", "accelerometer"):
            if d.get("range") is not None:
                table["full_scale"] = float(d["range"])
            if d.get("bandwidth_hz") is not None:
                table["bandwidth_hz"] = float(d["bandwidth_hz"])
            if name == "accelerometer":
                table["mount_height"] = float(d["mount_height"])
        else:
            continue
        out[name] = table
    return out


def write_log(result: Any, path: str | Path, *, robot: int = 0, command_unit: str | None = None,
              battery_voltage: float | None = None, commands: str = "applied",
              notes: str = "") -> Path:
    """Write one robot of a simulation as a robot log: ``path`` (CSV) and its sidecar TOML.

    Encoder readings are written as counts (exact: the simulated encoder holds whole counts),
    every other reading in SI units at full precision.

    Parameters
    ----------
    result : SimResult
        A simulation with sensors (their readings become the log's sensor columns).
    path : str or Path
        The CSV file to write (``.csv``); the sidecar goes beside it.
    robot : int
        Which robot of the batch.
    command_unit : {"torque", "voltage", "duty"}, optional
        Default: ``"torque"`` for a torque-input robot, ``"voltage"`` for one with motors.
    battery_voltage : float, optional
        V, required with ``"duty"`` (the duty written is voltage / battery_voltage).
    commands : {"applied", "requested"}
        Write what the plant received (after delay and actuator) or what the controller
        requested.
    notes : str
        Written to ``log.notes``.

    Returns
    -------
    Path
        The CSV file.
    """
    input_unit = result.input_unit
    unit = command_unit or ("torque" if input_unit == "N m" else "voltage")
    if unit not in COMMAND_UNITS:
        raise LogError(f"command_unit must be one of {', '.join(COMMAND_UNITS)}; got {unit!r}")
    if (unit == "torque") != (input_unit == "N m"):
        raise LogError(f"command_unit {unit!r} does not fit a robot whose inputs are in "
                       f"{input_unit}")
    if commands not in ("applied", "requested"):
        raise LogError(f"commands must be 'applied' or 'requested'; got {commands!r}")
    i = result._check_robot(robot)
    n = result.trajectory_length(i)
    u = (result.commands if commands == "applied" else result.requested)[i, :n].copy()
    if unit == "duty":
        if battery_voltage is None or not battery_voltage > 0:
            raise LogError(f"duty commands need a positive battery_voltage (V); got "
                           f"{battery_voltage!r}")
        u = u / battery_voltage
        if np.any(np.abs(u) > 1.0 + 1e-12):
            raise LogError(f"the commands exceed the battery voltage {battery_voltage:g} V "
                           f"(largest {np.max(np.abs(u)) * battery_voltage:g} V)")
        u = np.clip(u, -1.0, 1.0)
    known = {v[1] for v in LOG_COLUMNS.values()}
    log = RobotLog(path=Path(path), t=result.t[:n], commands=u, command_unit=unit,
                   battery_voltage=battery_voltage if unit == "duty" else None,
                   readings={k: v[i, :n] for k, v in result.measurements.items() if k in known},
                   sensors=_sensor_tables(result),
                   robot=str(result.description.get("robot", "")), notes=notes)
    return write_log_arrays(log, path)[0]


def write_log_arrays(log: RobotLog, path: str | Path) -> list[Path]:
    """Write a :class:`RobotLog` (readings in SI) as ``path`` (CSV) and its sidecar.

    Encoder readings are written as whole counts (``round(angle / (2 pi / counts_per_rev))``),
    the rest in SI units with 17 significant digits; time in s.

    Returns
    -------
    list of Path
        The CSV file and the sidecar.
    """
    path = Path(path)
    if path.suffix != ".csv":
        raise LogError(f"a log file must end in .csv; got {str(path)!r}")
    key_to_col = {v[1]: k for k, v in LOG_COLUMNS.items()}
    cols: dict[str, np.ndarray] = {"t": log.t, "u_left": log.commands[:, 0],
                                   "u_right": log.commands[:, 1]}
    units: dict[str, str] = {"t": "s"}
    for key, values in log.readings.items():
        name = key_to_col[key]
        if key.startswith("wheel_"):
            q = 2.0 * math.pi / log.sensors["encoders"]["counts_per_rev"]
            cols[name] = np.round(values / q)
            units[name] = "counts"
        else:
            cols[name] = values
            units[name] = LOG_COLUMNS[name][2][1]
    names = list(cols)
    data = np.column_stack([cols[k] for k in names])
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for row in data:
            writer.writerow([repr(float(v)) if k not in ("enc_left", "enc_right")
                             else str(int(v)) for k, v in zip(names, row)])
    lines = ["# twipkit robot log sidecar (docs/robot-log.md)", "[log]",
             f"version = {LOG_VERSION}", f"robot = {_toml_value(log.robot)}"]
    if log.notes:
        lines.append(f"notes = {_toml_value(log.notes)}")
    lines += ["", "[commands]", f"unit = {_toml_value(log.command_unit)}"]
    if log.command_unit == "duty":
        lines.append(f"battery_voltage = {_toml_value(float(log.battery_voltage))}")  # type: ignore
    lines += ["", "[columns]"] + [f"{k} = {_toml_value(v)}" for k, v in units.items()]
    used = {LOG_COLUMNS[k][0] for k in units if k in LOG_COLUMNS}
    for name, table in log.sensors.items():
        if name not in used:
            continue
        lines += ["", f"[sensors.{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in
                                               table.items()]
    side = sidecar_path(path)
    side.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [path, side]
