"""Gymnasium environments of twipkit robots (the optional extra ``gym``).

``import twipkit.envs`` registers ``twipkit/Balance-v0`` and ``twipkit/Drive-v0``::

    import gymnasium as gym
    import twipkit.envs  # noqa: F401
    env = gym.make("twipkit/Balance-v0", scenario="my_robot.toml", observation="sensors")

:class:`~twipkit.envs.vector.TwipVectorEnv` steps N robots in one engine call.
"""

from __future__ import annotations

import gymnasium as gym

from twipkit.envs.core import OBSERVATIONS
from twipkit.envs.single import BalanceEnv, DriveEnv, TwipEnv
from twipkit.envs.vector import TwipVectorEnv

__all__ = ["OBSERVATIONS", "BalanceEnv", "DriveEnv", "TwipEnv", "TwipVectorEnv"]

for _id, _entry in (("twipkit/Balance-v0", "twipkit.envs.single:BalanceEnv"),
                    ("twipkit/Drive-v0", "twipkit.envs.single:DriveEnv")):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry)
