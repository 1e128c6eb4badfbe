"""The batched core of the environments: one scenario, N robots on one engine ``Stepper``.

The single environments (:mod:`twipkit.envs.single`) are this core with N = 1 and the vector
environment (:mod:`twipkit.envs.vector`) is it with N robots, so observations, actions,
rewards and episode ends are written once, here.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from twipkit.errors import ConfigError
from twipkit.names import STATE_INDEX

__all__ = ["OBSERVATIONS", "TASKS", "TwipBatch", "default_scenario"]

OBSERVATIONS: tuple[str, ...] = ("state", "sensors")
"""Observation modes: the true state, or the scenario's sensor readings."""

TASKS: tuple[str, ...] = ("balance", "drive")

OBS_BOUND = float(np.finfo(np.float32).max)
"""Observation bounds: unbounded signals (position, yaw) within float32's range."""

_PHI, _V, _PSI = STATE_INDEX["phi"], STATE_INDEX["v"], STATE_INDEX["psi"]
_PHI_DOT, _PSI_DOT = STATE_INDEX["phi_dot"], STATE_INDEX["psi_dot"]

# Balance: initial states drawn uniformly in +- these (rad, rad/s, m/s): a random tilt and a
# random push (the rates a push leaves behind)
BALANCE_INITIAL = {"phi": 0.2, "phi_dot": 0.5, "v": 0.2, "psi_dot": 0.2}
# Drive: the scenario's [initial] state, the tilt perturbed by up to this (rad)
DRIVE_TILT = 0.05


def default_scenario(task: str) -> Path:
    """The packaged default scenario file of a task (``balance`` or ``drive``)."""
    return Path(str(resources.files("twipkit") / "envs" / f"{task}.toml"))


class TwipBatch:
    """N robots of one scenario, stepped together, with the task's observation and reward.

    Parameters
    ----------
    scenario : str or Path or Scenario
        The scenario (robot, sensors, actuator, disturbances, [variation], rate, duration).
    task : {"balance", "drive"}
    n : int
        Robots.
    observation : {"state", "sensors"}
    max_command : float, optional
        The command that action 1 means (N m or V); by default the scenario's torque limit
        (torque actuator) or the motor's voltage limit.
    """

    def __init__(self, scenario: Any, task: str, n: int, *, observation: str = "state",
                 max_command: float | None = None) -> None:
        from twipkit.config.assembly import (
            build_actuator,
            build_disturbances,
            build_model,
            build_plant_params,
            build_sensors,
        )
        from twipkit.sim.engine import Stepper
        from twipkit.sim.scenario import Scenario, load_scenario
        from twipkit.sim.sensors import SensorSuite

        if task not in TASKS:
            raise ConfigError(f"task must be one of {list(TASKS)}; got {task!r}")
        if observation not in OBSERVATIONS:
            raise ConfigError(f"observation must be one of {list(OBSERVATIONS)} (the true "
                              f"state or the scenario's sensor readings); got {observation!r}")
        spec = scenario if isinstance(scenario, Scenario) else load_scenario(
            default_scenario(task) if scenario is None else scenario)
        self.scenario = spec
        self.task, self.n, self.observation = task, int(n), observation
        self.model = build_model(spec)
        sensors = build_sensors(spec)
        if observation == "sensors" and not sensors:
            raise ConfigError(f"{spec.source}: observation = 'sensors' needs [sensors.*] tables "
                              f"in the scenario; it has none (or use observation = 'state')")
        params = build_plant_params(spec, self.model)
        if params is not None and params.shape[0] not in (1, self.n):
            raise ConfigError(f"{spec.source}: [variation] makes {params.shape[0]} robots; the "
                              f"environment steps {self.n} (make them agree)")
        self.max_command = self._max_command(spec, max_command)
        self.stepper = Stepper(
            self.model, None, dt=spec.dt, batch=self.n, x0=np.zeros(6),
            actuator=build_actuator(spec, self.model),
            sensors=SensorSuite(list(sensors.values())) if sensors else None,
            disturbances=build_disturbances(spec, self.model), params=params,
            substeps=spec.substeps, delay_ticks=spec.delay_ticks, fall_limit=spec.fall_limit)
        self.keys = tuple(k for s in sensors.values() for k in s.keys)
        self.max_steps = max(1, math.ceil(spec.duration / spec.dt - 1e-9))
        self.steps = np.zeros(self.n, dtype=int)
        self.follower = None
        if task == "drive":
            if spec.course is None:
                raise ConfigError(f"{spec.source}: twipkit/Drive-v0 needs a [course] table in "
                                  f"the scenario")
            from twipkit.sim.course import CourseFollower

            self.follower = CourseFollower(spec.course)
            self.follower.reset(self.n)
        self.obs_size = (6 if observation == "state" else len(self.keys)) + (
            3 if task == "drive" else 0)
        self._progress = np.zeros(self.n)       # course progress at the last step, m
        self._cross_track = np.zeros(self.n)

    @staticmethod
    def _max_command(spec: Any, given: float | None) -> float:
        if given is not None:
            if not (isinstance(given, (int, float)) and math.isfinite(given) and given > 0):
                raise ConfigError(f"max_command must be a positive number (N m or V); got "
                                  f"{given!r}")
            return float(given)
        act = spec.actuator or {}
        if act.get("torque_limit") is not None:
            return float(act["torque_limit"])
        from twipkit.config.assembly import build_model

        motor = getattr(getattr(build_model(spec), "params", None), "motor", None)
        if motor is not None:
            return float(act.get("nominal_voltage", motor.voltage_limit))
        raise ConfigError(f"{spec.source}: what action 1 means is unknown: give [actuator] "
                          f"torque_limit, a robot with a [motor] (voltage limit), or "
                          f"max_command")

    # ----------------------------------------------------------------- episodes
    def initial_states(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` initial states (module constants for the distributions)."""
        x0 = np.tile(self.scenario.initial, (count, 1))
        if self.task == "balance":
            for name, half in BALANCE_INITIAL.items():
                x0[:, STATE_INDEX[name]] += rng.uniform(-half, half, count)
        else:
            x0[:, _PHI] += rng.uniform(-DRIVE_TILT, DRIVE_TILT, count)
        return x0

    def reset_all(self, rng: np.random.Generator) -> np.ndarray:
        """Every robot back to t = 0 at a fresh initial state; the observation (N, obs)."""
        self.stepper.reset(self.initial_states(rng, self.n))
        self.steps[:] = 0
        if self.follower is not None:
            self.follower.reset(self.n)
        self._progress = np.zeros(self.n)
        obs = self.observe()
        if self.follower is not None:
            self._progress = self.follower.progress.copy()
        return obs

    def reset_some(self, mask: np.ndarray, rng: np.random.Generator) -> None:
        """The robots in ``mask`` start a new episode (the batch's clock runs on)."""
        count = int(mask.sum())
        if not count:
            return
        self.stepper.reset_robots(mask, self.initial_states(rng, count))
        self.steps[mask] = 0
        if self.follower is not None:
            self.follower.progress[mask] = 0.0
            self._progress[mask] = 0.0

    # ----------------------------------------------------------------- one step
    def commands(self, actions: Any) -> np.ndarray:
        """Actions (N, 2) in [-1, 1] (clipped) as commands in the robot's unit."""
        return self._clipped(actions) * self.max_command

    def _clipped(self, actions: Any) -> np.ndarray:
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.n, 2):
            want = "(2,)" if self.n == 1 else f"({self.n}, 2)"
            raise ConfigError(f"action must have shape {want}: (left, right) wheel commands "
                              f"in [-1, 1]; got shape {np.shape(actions)}")
        if not np.isfinite(a).all():
            raise ConfigError(f"action must be finite numbers in [-1, 1]; got {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance one tick; (observation, reward, terminated, truncated), each per robot."""
        a = self._clipped(actions)
        self.stepper.advance(a * self.max_command)
        self.steps += 1
        x = self.stepper.state
        obs = self.observe(x)
        fell = ~self.stepper.active
        effort = 0.05 * np.einsum("ij,ij->i", a, a) / 2.0       # 0.05 mean(a^2) per robot
        if self.task == "balance":
            limit = self.scenario.fall_limit
            reward = 1.0 - (x[:, _PHI] / limit) ** 2 - 0.01 * x[:, _V] ** 2 - effort
            done = fell
        else:
            gained = self.follower.progress - self._progress
            self._progress = self.follower.progress.copy()
            reward = 10.0 * gained - self._cross_track ** 2 - effort
            done = fell
            if not self.scenario.course.loop:
                done = done | (self.follower.progress >= self.scenario.course.length - 1e-3)
        reward = np.where(fell, 0.0, reward)
        truncated = (self.steps >= self.max_steps) & ~done
        return obs, reward, done, truncated

    def observe(self, state: np.ndarray | None = None) -> np.ndarray:
        """The observation (N, obs_size) at the present tick, float32 (``state``: the
        stepper's state, if the caller has it already)."""
        s = self.stepper
        if self.observation == "state":
            base = s.state if state is None else state
        else:
            readings = s.readings
            base = np.column_stack([readings[k] for k in self.keys])
        if self.follower is None:
            return _finite32(base)
        x, XY = (s.state if state is None else state), s.XY
        ref = self.follower(s.t, x, XY)      # advances progress: what the reward counts
        self._cross_track = self.scenario.course.distance_to_path(XY)
        extra = np.column_stack([ref[:, _V], ref[:, _PSI] - x[:, _PSI], self._cross_track])
        return _finite32(np.concatenate([base, extra], axis=1))


def _finite32(values: np.ndarray) -> np.ndarray:
    # a diverged robot's frozen state is finite; clip to float32's range all the same (one
    # reduction decides: NaN compares false, so it takes the slow path too)
    if np.abs(values).max(initial=0.0) <= OBS_BOUND:
        return values.astype(np.float32)
    return np.clip(np.nan_to_num(values), -OBS_BOUND, OBS_BOUND).astype(np.float32)
