"""cuav_env: the PyBullet counter-UAV pursuit simulator and its Gymnasium environment.

Importing this package registers ``CUAVPursuit-v0`` (one observer). Several observers, one per target, are
:class:`cuav_env.envs.team.TeamPursuitEnv`, a PettingZoo ``ParallelEnv``.
"""

import gymnasium as gym

ENV_ID = "CUAVPursuit-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="cuav_env.envs.pursuit:PursuitEnv",
        max_episode_steps=1800,  # 60 s of flight at the default 30 Hz control rate
    )

__all__ = ["ENV_ID"]
