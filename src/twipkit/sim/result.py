"""The result of a closed-loop simulation: :class:`SimResult`."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import INPUT_NAMES, STATE_INDEX, STATE_NAMES

__all__ = ["CSV_COLUMNS", "STATUSES", "SimResult"]

CSV_COLUMNS: tuple[str, ...] = ("t", *STATE_NAMES, "X", "Y", "u_left", "u_right")
"""Leading columns of ``trajectory.csv`` (DESIGN.md); measured/estimated signals follow."""

STATUSES: tuple[str, ...] = ("ok", "fallen", "diverged")
"""Per-robot run status: ran to the end, |phi| passed the fall limit, state not finite."""


@dataclass(frozen=True, eq=False)   # arrays inside: compare fields explicitly
class SimResult:
    """A simulated run of N robots, sampled at controller ticks.

    Sample ``k`` is taken at tick time ``t[k]`` (s): the state there, what the sensors,
    estimator and controller produced at that tick, and the input the plant then received.

    Attributes
    ----------
    t : numpy.ndarray (T,)
        Sample times, s.
    states : numpy.ndarray (N, T, 6)
        True state, ``STATE_NAMES`` order, SI units. After a robot's ``end_time`` its state is
        frozen at the value that ended the run (the last finite one for ``"diverged"``).
    X, Y : numpy.ndarray (N, T)
        World position of the axle midpoint, m (``X' = v cos psi``, ``Y' = v sin psi``).
    commands : numpy.ndarray (N, T, 2)
        Input the plant received right after the tick (after delay and actuator), robot input
        unit (N m or V).
    requested : numpy.ndarray (N, T, 2)
        The controller's output at the tick (before delay and actuator).
    references : numpy.ndarray (N, T, 6)
        The reference given to the controller at the tick.
    measurements : dict of str to numpy.ndarray (N, T)
        Held sensor readings at each tick, by measurement key.
    estimates : dict of str to numpy.ndarray (N, T)
        The estimator's output by state name (empty without an estimator).
    status : tuple of str
        Per robot: ``"ok"``, ``"fallen"`` or ``"diverged"``.
    end_time : numpy.ndarray (N,)
        When each run ended, s: the final time for ``"ok"``, else the end of the integration
        substep in which the robot fell or diverged.
    end_index : numpy.ndarray (N,) of int
        First sample index at which the robot is frozen (``T - 1`` for ``"ok"``): samples
        ``0 .. end_index`` are its trajectory.
    input_unit : str
        ``"N m"`` or ``"V"``.
    dt : float
        Controller period, s (sample spacing times ``record_every``: see ``record_every``).
    record_every : int
        Ticks per recorded sample.
    substeps : int
        RK4 substeps per tick (0 for the adaptive reference).
    fall_limit : float
        |phi| beyond which a robot counted as fallen, rad.
    description : dict
        JSON-ready description of the scenario, controller, estimator, sensors, actuator.
    kernel : str
        Which of the engine's kernels ran: ``"compiled"`` (the tick kernel), with
        ``"+python controller"`` / ``"+python estimator"`` / ``"+python reference"`` for
        laws of one's own run in Python between ticks, or ``"compiled laws+solve_ivp ..."``
        (:func:`twipkit.sim.engine.simulate`, :func:`~twipkit.sim.engine.simulate_reference`).
    """

    t: np.ndarray
    states: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    commands: np.ndarray
    requested: np.ndarray
    references: np.ndarray
    measurements: dict[str, np.ndarray]
    estimates: dict[str, np.ndarray]
    status: tuple[str, ...]
    end_time: np.ndarray
    end_index: np.ndarray
    input_unit: str
    dt: float
    record_every: int = 1
    substeps: int = 1
    fall_limit: float = float(np.deg2rad(80.0))
    description: dict[str, Any] = field(default_factory=dict)
    kernel: str = "compiled"

    # ----------------------------------------------------------------- basic facts
    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return int(self.states.shape[0])

    @property
    def ok(self) -> np.ndarray:
        """(N,) bool: the run reached the final time."""
        return np.array([s == "ok" for s in self.status])

    @property
    def fallen(self) -> np.ndarray:
        """(N,) bool: the robot fell."""
        return np.array([s == "fallen" for s in self.status])

    @property
    def diverged(self) -> np.ndarray:
        """(N,) bool: the state stopped being finite."""
        return np.array([s == "diverged" for s in self.status])

    def state(self, name: str) -> np.ndarray:
        """One state's trajectory, (N, T), by name (``"phi"``, ...)."""
        if name not in STATE_INDEX:
            raise ConfigError(f"unknown state {name!r}; expected one of {list(STATE_NAMES)}")
        return self.states[:, :, STATE_INDEX[name]]

    def _check_robot(self, robot: int) -> int:
        if isinstance(robot, bool) or not isinstance(robot, (int, np.integer)) or not (
                -self.n_robots <= robot < self.n_robots):
            raise ConfigError(f"robot must be an index from 0 to {self.n_robots - 1}; got "
                              f"{robot!r}")
        return int(robot) % self.n_robots

    def robot(self, i: int) -> SimResult:
        """The result of robot ``i`` alone (N = 1), full length (frozen tail included)."""
        i = self._check_robot(i)
        sl = slice(i, i + 1)
        return SimResult(
            t=self.t, states=self.states[sl], X=self.X[sl], Y=self.Y[sl],
            commands=self.commands[sl], requested=self.requested[sl],
            references=self.references[sl],
            measurements={k: v[sl] for k, v in self.measurements.items()},
            estimates={k: v[sl] for k, v in self.estimates.items()},
            status=(self.status[i],), end_time=self.end_time[sl],
            end_index=self.end_index[sl], input_unit=self.input_unit, dt=self.dt,
            record_every=self.record_every, substeps=self.substeps,
            fall_limit=self.fall_limit, description=self.description, kernel=self.kernel)

    def trajectory_length(self, robot: int = 0) -> int:
        """Number of samples of robot ``robot``'s own trajectory (``end_index + 1``)."""
        return int(self.end_index[self._check_robot(robot)]) + 1

    # ----------------------------------------------------------------- export
    def columns(self, robot: int = 0) -> dict[str, np.ndarray]:
        """The CSV columns of one robot up to its end, name -> (T_i,) array.

        ``t, x, v, psi, psi_dot, phi, phi_dot, X, Y, u_left, u_right`` (:data:`CSV_COLUMNS`),
        then every measurement key, then ``est_<state>`` for each estimated state, then
        ``req_left, req_right`` (the controller's requested command).
        """
        i = self._check_robot(robot)
        n = self.trajectory_length(i)
        cols: dict[str, np.ndarray] = {"t": self.t[:n]}
        for k, name in enumerate(STATE_NAMES):
            cols[name] = self.states[i, :n, k]
        cols["X"] = self.X[i, :n]
        cols["Y"] = self.Y[i, :n]
        for k, name in enumerate(INPUT_NAMES):
            cols[f"u_{name}"] = self.commands[i, :n, k]
        for key, values in self.measurements.items():
            cols[key] = values[i, :n]
        for key, values in self.estimates.items():
            cols[f"est_{key}"] = values[i, :n]
        for k, name in enumerate(INPUT_NAMES):
            cols[f"req_{name}"] = self.requested[i, :n, k]
        return cols

    def to_csv(self, path: str | Path, robot: int = 0) -> Path:
        """Write one robot's trajectory as CSV (columns: :meth:`columns`); returns the path.

        Values are written with ``repr`` precision (17 significant digits), SI units.
        """
        cols = self.columns(robot)
        path = Path(path)
        names = list(cols)
        data = np.column_stack([cols[k] for k in names])
        with path.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(names)
            for row in data:
                writer.writerow([repr(float(v)) for v in row])
        return path

    def summary(self) -> dict[str, Any]:
        """JSON-ready per-robot status, end time and final state."""
        return {
            "n_robots": self.n_robots,
            "status": list(self.status),
            "end_time": [float(v) for v in self.end_time],
            "final_state": [dict(zip(STATE_NAMES, self.states[i, self.end_index[i]].tolist()))
                            for i in range(self.n_robots)],
        }
