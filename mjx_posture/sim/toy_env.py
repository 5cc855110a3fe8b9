"""A tiny continuous-control task with the posture env's interface, for testing learners.

``PointReach``: a point in the plane moves with velocity ``2 (a - 0.5)`` (actions in
[0, 1]^2); reward ``1 - |x|^2`` per step, episodes of ``horizon`` steps from a random
start in [-1, 1]^2, or ending early ("a fall", terminal) when it leaves [-2, 2]^2.
A good policy steers to the origin and keeps returns near ``horizon``; a random one
wanders. Observation groups: position and (last) action, so the modular actor has two
observers.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_posture.sim.env import EnvState


class PointReach:
    observation_size = 4
    action_size = 2
    obs_groups = {"position": slice(0, 2), "last_action": slice(2, 4)}

    def __init__(self, horizon: int = 50, dt: float = 0.1, auto_reset: bool = True):
        self.horizon = horizon
        self.dt = dt
        self.auto_reset = auto_reset
        self.reset = jax.jit(self._reset)
        self.step = jax.jit(self._step)

    def _obs(self, x, a):
        return jnp.concatenate([x, a])

    def _reset(self, key):
        k1, k2 = jax.random.split(key)
        x = jax.random.uniform(k1, (2,), minval=-1.0, maxval=1.0)
        z = jnp.zeros(())
        obs = self._obs(x, jnp.full((2,), 0.5))
        info = dict(key=k2, steps=jnp.zeros((), jnp.int32), episode_return=z, terminated=z,
                    truncated=z, final_obs=obs, nonfinite=z, implausible=z)
        metrics = dict(standing_time=z, episode_return=z)
        return EnvState(data=x, muscle=z, scenario=z, obs=obs, reward=z, done=z, metrics=metrics,
                        info=info)

    def _step(self, state: EnvState, action):
        x = state.data + self.dt * 2.0 * (action - 0.5)
        reward = 1.0 - jnp.sum(x ** 2)
        steps = state.info["steps"] + 1
        # A non-finite point is broken: it ends the episode and is counted, as in PostureEnv.
        nonfinite = (~jnp.all(jnp.isfinite(x))).astype(jnp.float32)
        terminated = jnp.maximum(jnp.any(jnp.abs(x) > 2.0).astype(jnp.float32), nonfinite)
        truncated = (1.0 - terminated) * (steps >= self.horizon).astype(jnp.float32)
        done = jnp.maximum(terminated, truncated)
        ret = state.info["episode_return"] + reward
        obs = self._obs(x, action)
        info = dict(state.info, steps=steps, episode_return=ret, terminated=terminated,
                    truncated=truncated, final_obs=obs,
                    nonfinite=state.info["nonfinite"] + nonfinite)
        metrics = dict(standing_time=steps.astype(jnp.float32) * self.dt, episode_return=ret)
        new = state.replace(data=x, obs=obs, reward=reward, done=done, metrics=metrics, info=info)
        if not self.auto_reset:
            return new
        key, k = jax.random.split(state.info["key"])
        fresh = self._reset(k)
        # The broken-step counters run on across resets, as PostureEnv's do.
        fresh = fresh.replace(info=dict(fresh.info, final_obs=obs, terminated=terminated,
                                        truncated=truncated, nonfinite=new.info["nonfinite"],
                                        implausible=new.info["implausible"]))
        out = jax.tree_util.tree_map(lambda a, b: jnp.where(done > 0.5, a, b), fresh, new)
        out = out.replace(reward=reward, done=done, metrics=metrics)
        return out.replace(info=dict(out.info, key=jnp.where(done > 0.5, fresh.info["key"], key)))
