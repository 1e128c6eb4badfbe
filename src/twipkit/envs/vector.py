"""A native vector environment: N robots stepped in one call of the engine's Stepper."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from twipkit.envs.core import OBS_BOUND as _BIG
from twipkit.envs.core import TwipBatch

__all__ = ["TwipVectorEnv"]


class TwipVectorEnv(VectorEnv):
    """``num_envs`` robots of one scenario, one ``Stepper`` call per step.

    The observations, actions, rewards and episode ends are those of ``twipkit/Balance-v0``
    or ``twipkit/Drive-v0`` (``task``). Autoreset is Gymnasium's next-step mode: a robot
    whose episode ended is reset by the following ``step`` (which returns its first
    observation, reward 0, not terminated). All robots share the batch's clock: a scenario's
    timed ``[[disturbance]]`` acts at the batch time, not the robot's episode time. A reset
    robot starts afresh (actuator lag, sensor filters and bias, delay line: the engine's
    ``Stepper.reset_robots``), its sensors sampled again at its new state.

    The same ``seed`` gives the same episodes (every draw comes from one generator seeded at
    ``reset``).

    Parameters
    ----------
    num_envs : int
        Robots N.
    task : {"balance", "drive"}
    scenario, observation, max_command
        As for the single environments.
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.NEXT_STEP,
                                          "render_modes": []}

    def __init__(self, num_envs: int, *, task: str = "balance", scenario: Any = None,
                 observation: str = "state", max_command: float | None = None) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or \
                num_envs < 1:
            from twipkit.errors import ConfigError

            raise ConfigError(f"num_envs must be a positive integer; got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.core = TwipBatch(scenario, task, self.num_envs, observation=observation,
                              max_command=max_command)
        self.single_observation_space = spaces.Box(-_BIG, _BIG, (self.core.obs_size,),
                                                   np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space,
                                                              self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space,
                                                         self.num_envs)
        self._rng = np.random.default_rng()
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Every robot starts a new episode; ``seed`` seeds all draws from now on."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._needs_reset[:] = False
        return self.core.reset_all(self._rng), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """One tick for every robot with actions (N, 2) in [-1, 1]."""
        obs, reward, terminated, truncated = self.core.step(actions)
        again = self._needs_reset
        if again.any():
            self.core.reset_some(again, self._rng)
            obs = self.core.observe()
            reward = np.where(again, 0.0, reward)
            terminated = terminated & ~again
            truncated = truncated & ~again
        self._needs_reset = terminated | truncated
        return obs, reward.astype(np.float64, copy=False), terminated, truncated, {}
