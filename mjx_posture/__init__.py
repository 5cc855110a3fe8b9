"""mjx_posture: biomechanic posture stabilisation on MuJoCo-MJX with multi-policy DDPG.

Public API: :func:`make_env`, :class:`PostureEnv`, :class:`EnvState`, :data:`OBS_GROUPS`,
:func:`rollout`.
"""

from mjx_posture import _quiet_import  # noqa: F401  (before anything imports mujoco.mjx)
from mjx_posture.env import OBS_GROUPS, OBS_SIZE, ACTION_SIZE, EnvState, PostureEnv, Scenario, make_env, rollout

__all__ = ["OBS_GROUPS", "OBS_SIZE", "ACTION_SIZE", "EnvState", "PostureEnv", "Scenario",
           "make_env", "rollout"]
__version__ = "0.1.0"
