"""The single-robot environments ``twipkit/Balance-v0`` and ``twipkit/Drive-v0``."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from twipkit.envs.core import OBS_BOUND as _BIG
from twipkit.envs.core import TwipBatch
from twipkit.errors import ConfigError

__all__ = ["BalanceEnv", "DriveEnv", "TwipEnv"]


class TwipEnv(gym.Env):
    """A TWIP robot of a twipkit scenario as a Gymnasium environment (one robot).

    See :class:`BalanceEnv` and :class:`DriveEnv` for the tasks.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    task = "balance"

    def __init__(self, scenario: Any = None, *, observation: str = "state",
                 max_command: float | None = None) -> None:
        self.core = TwipBatch(scenario, self.task, 1, observation=observation,
                              max_command=max_command)
        self.observation_space = spaces.Box(-_BIG, _BIG, (self.core.obs_size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.dt = self.core.scenario.dt

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new episode from a random initial state (``seed`` seeds the draws)."""
        super().reset(seed=seed)
        obs = self.core.reset_all(self.np_random)
        return obs[0], self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control tick with wheel commands ``action`` (2,) in [-1, 1]."""
        a = np.asarray(action)
        if a.shape != (2,):
            raise ConfigError(f"action must have shape (2,): (left, right) wheel commands in "
                              f"[-1, 1]; got shape {a.shape}")
        obs, reward, terminated, truncated = self.core.step(a.reshape(1, 2))
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), self._info()

    def _info(self) -> dict[str, Any]:
        s = self.core.stepper
        return {"t": s.t, "state": s.state[0], "XY": s.XY[0], "status": str(s.status[0])}


class BalanceEnv(TwipEnv):
    """``twipkit/Balance-v0``: recover and hold upright from random tilts and pushes.

    ## Description
    A two-wheeled inverted pendulum robot from a twipkit scenario file (robot, sensors,
    actuator, disturbances, rate; by default Muhammad et al. 2013's robot at 100 Hz behind a
    10 N m torque limit) starts tilted and moving, and must balance. The plant is twipkit's
    nonlinear model on its engine (RK4 between ticks, commands held over each tick).

    ## Action space
    ``Box(-1, 1, (2,), float32)``: left and right wheel commands as fractions of
    ``max_command`` -- wheel torque (N m) for a torque robot (default: the scenario's
    ``[actuator] torque_limit``), motor voltage (V) for a robot with motors (default: its
    voltage limit). Values outside [-1, 1] are clipped.

    ## Observation space
    ``Box(-3.4e38, 3.4e38, (6,), float32)`` (unbounded: float32's range) with
    ``observation="state"``: the true state ``x`` (m), ``v`` (m/s), ``psi`` (rad),
    ``psi_dot`` (rad/s), ``phi`` (rad, tilt, positive forward), ``phi_dot`` (rad/s). With
    ``observation="sensors"``: the scenario's sensor readings, in the order of its sensors'
    keys (e.g. ``accel_forward, accel_up`` m/s^2, ``gyro_pitch, gyro_yaw`` rad/s,
    ``wheel_left, wheel_right`` rad from the encoders), as the robot would measure them.

    ## Rewards
    Each step: ``1 - (phi / fall_limit)^2 - 0.01 v^2 - 0.05 mean(action^2)`` (staying up,
    upright, still and gently); 0 on the step the robot falls.

    ## Starting state
    The scenario's ``[initial]`` state plus uniform draws in +-0.2 rad tilt, +-0.5 rad/s
    tilt rate, +-0.2 m/s speed and +-0.2 rad/s yaw rate (a tilt and a push). The scenario's
    ``[[disturbance]]`` pushes act at their times.

    ## Episode end
    Terminated when the robot falls (|phi| beyond the scenario's fall limit, 80 deg by
    default) or its state diverges; truncated at the scenario's duration (10 s: 1,000 steps).

    ## Arguments
    ``gymnasium.make("twipkit/Balance-v0", scenario=None, observation="state",
    max_command=None)``; ``scenario`` a path to a scenario TOML file.
    """

    task = "balance"


class DriveEnv(TwipEnv):
    """``twipkit/Drive-v0``: balance while following a course of waypoints.

    ## Description
    As ``twipkit/Balance-v0``, on a scenario with a ``[course]`` table (by default a 4 m x
    2 m figure-eight at 0.5 m/s, 50 Hz). twipkit's pure-pursuit follower tracks the robot's
    progress along the course and the speed and heading it should have now.

    ## Action space
    As ``twipkit/Balance-v0``.

    ## Observation space
    ``Box(-3.4e38, 3.4e38, (9,), float32)`` with ``observation="state"``: the six states, then the
    follower's speed reference (m/s), the heading error ``psi_ref - psi`` (rad) and the
    distance to the course (m). With ``"sensors"``: the readings, then those three.

    ## Rewards
    Each step: ``10 * progress along the course (m) - (distance to the course, m)^2 - 0.05
    mean(action^2)``; 0 on the step the robot falls.

    ## Starting state
    The scenario's ``[initial]`` state (facing along the first leg), tilt perturbed by up to
    +-0.05 rad.

    ## Episode end
    Terminated on a fall, or at the end of an open course; truncated at the scenario's
    duration (30 s: 1,500 steps).

    ## Arguments
    ``gymnasium.make("twipkit/Drive-v0", scenario=None, observation="state",
    max_command=None)``.
    """

    task = "drive"
