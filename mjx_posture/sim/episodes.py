"""Standing episodes run to their first fall: the rollout every standing measure shares.

:func:`until_fallen` steps a batch of envs with a policy until every env has ended (a
fall, a broken state or the env's own time limit) or ``max_steps`` control steps have
run, in compiled chunks inside a ``while_loop``, so long horizons cost only what the
longest-standing env needs. :class:`mjx_posture.eval.trials.Evaluator` (the paper's tests)
and :mod:`mjx_posture.learn.es` (controller fitness) both measure standing with it.

An env that has ended is frozen where it ended: nothing after a fall is physical (only
the feet have contacts), and a broken state must not be stepped on.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

# How an episode ended, as stored in Outcome.code.
FELL_OR_HORIZON, NONFINITE, IMPLAUSIBLE = 0, 1, 2


@struct.dataclass
class Outcome:
    standing: Any  # (n,) s until the episode ended, or max_steps x dt if it never did
    code: Any  # (n,) int: FELL_OR_HORIZON, NONFINITE or IMPLAUSIBLE (the last two: broken)
    episode_return: Any  # (n,) the paper's return up to the end (or the horizon)
    steps: Any  # () control steps the loop ran: a multiple of chunk, >= the longest episode

    @property
    def broken(self):
        return self.code != FELL_OR_HORIZON


def until_fallen(env, act: Callable, state, max_steps, valid=None, chunk: int = 100) -> Outcome:
    """Run the envs of ``state`` (a batch of n :class:`EnvState`) under
    ``act(obs (n, 169)) -> excitations (n, 22)``.

    ``max_steps`` may be traced (a horizon that grows without recompiling). Envs where
    ``valid`` is False (padding) count as ended from the start."""
    step = jax.vmap(env.step)
    n = state.done.shape[0]
    valid = jnp.ones(n, bool) if valid is None else valid
    max_steps = jnp.asarray(max_steps, jnp.int32)

    def one(c, _):
        s, done, standing, code, ret, t = c
        new = step(s, act(s.obs))
        live = ~done & (t < max_steps)
        s = jax.tree_util.tree_map(
            lambda a, b: jnp.where(live.reshape((-1,) + (1,) * (a.ndim - 1)), b, a), s, new)
        ended = live & (new.done > 0.5)
        standing = jnp.where(ended, new.metrics["standing_time"], standing)
        ret = jnp.where(ended, new.metrics["episode_return"], ret)
        why = jnp.where(new.info["nonfinite"] > 0, NONFINITE,
                        jnp.where(new.info["implausible"] > 0, IMPLAUSIBLE, FELL_OR_HORIZON))
        code = jnp.where(ended, why, code)
        return (s, done | ended, standing, code, ret, t + 1), None

    def chunk_fn(c):
        return jax.lax.scan(one, c, None, length=chunk)[0]

    def cond(c):
        return ~jnp.all(c[1]) & (c[5] < max_steps)

    zero = jnp.zeros(n)
    init = (state, ~valid, zero, jnp.zeros(n, jnp.int32), zero, jnp.zeros((), jnp.int32))
    s, done, standing, code, ret, t = jax.lax.while_loop(cond, chunk_fn, init)
    horizon = max_steps.astype(jnp.float32) * env.dt
    return Outcome(standing=jnp.where(done, standing, horizon), code=code,
                   episode_return=jnp.where(done, ret, s.metrics["episode_return"]), steps=t)
