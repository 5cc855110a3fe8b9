"""mjx_posture: biomechanic posture stabilisation on MuJoCo-MJX with multi-policy DDPG.

Public API: :func:`make_env`, :class:`PostureEnv`, :class:`EnvState`, :data:`OBS_GROUPS`,
:class:`Scenario`, :func:`rollout`.

The layers, each a subpackage that imports only those before it:

- :mod:`mjx_posture.sim`: the model, muscles, contact, physics and the standing env;
- :mod:`mjx_posture.learn`: DDPG with the modular actor (and ES, imitation, PPO);
- :mod:`mjx_posture.eval`: the paper's tests, figures, videos and motion export;
- :mod:`mjx_posture.modeltools`: offline, the MJCF generator and the OpenSim validation.

Beside them: the settings (:mod:`.config`, :mod:`.config_io`, :mod:`.sweep`), the
device mesh (:mod:`.devices`), ``metrics.csv`` writing (:mod:`.csvlog`), and the
documented commands (``python -m mjx_posture.train``, ``.evaluate``, ``.render``,
``.es``, ``.imitation``, ``.ppo``, ``.pretrained``, ``.build_model``, ``.validate``),
which only forward to their subpackage, except ``train`` (the trainer's command line).
"""

from mjx_posture import _quiet_import  # noqa: F401  (before anything imports mujoco.mjx)
from mjx_posture.sim.env import OBS_GROUPS, OBS_SIZE, ACTION_SIZE, EnvState, PostureEnv, Scenario, make_env, rollout

__all__ = ["OBS_GROUPS", "OBS_SIZE", "ACTION_SIZE", "EnvState", "PostureEnv", "Scenario",
           "make_env", "rollout"]
__version__ = "0.1.0"
