"""Our standing env behind Brax's ``Env`` interface (needs the optional extra ``brax``).

    from mjx_posture.learn.brax_env import BraxPostureEnv
    env = BraxPostureEnv(drop_height={"uniform": [0.0, 0.04]})   # make_env's overrides
    state = jax.jit(env.reset)(key); state = jax.jit(env.step)(state, action)

so Brax's trainers (``brax.training.agents.ppo.train``) and its wrappers (episode limit,
auto-reset, vmap) run on it, and users of Brax and MuJoCo Playground can try the task
with their own code. The wrapped :class:`mjx_posture.sim.env.EnvState` is the
``pipeline_state``.

* Actions are Brax's, in [-1, 1] (its tanh-squashed policies); the excitation of each
  muscle is ``(action + 1) / 2``.
* Episodes end on a fall or a broken state, as in the env. The time limit belongs to
  Brax's ``EpisodeWrapper`` (``episode_length``), which marks it as a truncation: the
  wrapped env's own ``time_limit`` is set beyond it.
* ``metrics`` are per step, so that Brax's episode sums mean something: ``standing_s``
  sums to the standing time (the env's ``standing_time``: the falling step included, the
  step that broke not), ``fell`` and ``broken`` count how episodes ended. A broken
  state (non-finite or implausible) ends its episode like a fall and is then reset by
  Brax's auto-reset: ``broken`` is how it is counted and reported (``eval/episode_broken``
  must be 0), never standing time.
"""

from __future__ import annotations

import jax.numpy as jnp

try:
    from brax.envs.base import Env, State
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("mjx_posture.learn.brax_env needs Brax: pip install 'mjx_posture[brax]'") from e

from mjx_posture.sim.env import ACTION_SIZE, make_env
from mjx_posture.sim.observation import OBS_SIZE

BEYOND_ANY_EPISODE = 1e6  # s: the wrapped env never truncates by itself


def excitation(action):
    """Brax action in [-1, 1] -> excitation in [0, 1]."""
    return 0.5 * (jnp.asarray(action) + 1.0)


class BraxPostureEnv(Env):
    """:class:`mjx_posture.sim.env.PostureEnv` as a ``brax.envs.base.Env``."""

    def __init__(self, config=None, **overrides):
        overrides["time_limit"] = BEYOND_ANY_EPISODE
        self.env = make_env(config, **overrides)

    def reset(self, rng) -> State:
        s = self.env.reset(rng)
        z = jnp.zeros(())
        return State(pipeline_state=s, obs=s.obs, reward=z, done=z,
                     metrics=dict(standing_s=z, fell=z, broken=z))

    def step(self, state: State, action) -> State:
        s = self.env.step(state.pipeline_state, excitation(action))
        broken = ((s.info["nonfinite"] + s.info["implausible"]) > 0).astype(jnp.float32)
        ended = s.info["terminated"]
        # Brax's wrappers may have added metrics of their own: keep them.
        metrics = dict(state.metrics, standing_s=(1.0 - ended * broken) * self.env.dt,
                       fell=ended * (1.0 - broken), broken=ended * broken)
        return state.replace(pipeline_state=s, obs=s.obs, reward=s.reward, done=s.done,
                             metrics=metrics)

    @property
    def observation_size(self) -> int:
        return OBS_SIZE

    @property
    def action_size(self) -> int:
        return ACTION_SIZE

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        return self.env.dt
