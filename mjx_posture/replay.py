"""A replay buffer that lives on the device: fixed arrays, a ring index, uniform sampling.

Pure functions over :class:`ReplayState`; inserting a batch of B transitions (one per
env) writes B consecutive ring slots, sampling is O(batch) (``randint`` + ``take``).
``terminal`` marks transitions that ended in a fall (no bootstrapping); a time-limit
truncation is not terminal, so the critic bootstraps through it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Transition:
    obs: jax.Array  # (..., obs_size)
    action: jax.Array  # (..., action_size)
    reward: jax.Array  # (...,)
    next_obs: jax.Array  # (..., obs_size): the observation the action led to (pre-reset)
    terminal: jax.Array  # (...,) 1.0 after a fall, 0.0 otherwise (time limit included)


@struct.dataclass
class ReplayState:
    data: Transition  # arrays with leading dimension ``capacity``
    ptr: jax.Array  # next slot to write
    size: jax.Array  # filled slots (<= capacity)

    @property
    def capacity(self) -> int:
        return self.data.reward.shape[0]


def init(capacity: int, obs_size: int, action_size: int, dtype=jnp.float32) -> ReplayState:
    z = lambda *s: jnp.zeros((capacity,) + s, dtype)  # noqa: E731
    data = Transition(z(obs_size), z(action_size), z(), z(obs_size), z())
    return ReplayState(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def insert(state: ReplayState, batch: Transition) -> ReplayState:
    """Append a batch (leading dim B <= capacity), overwriting the oldest slots."""
    n = batch.reward.shape[0]
    cap = state.capacity
    if n > cap:
        raise ValueError(f"cannot insert {n} transitions into a buffer of {cap}")
    idx = (state.ptr + jnp.arange(n)) % cap
    data = jax.tree_util.tree_map(lambda buf, x: buf.at[idx].set(x.astype(buf.dtype)),
                                  state.data, batch)
    return ReplayState(data, (state.ptr + n) % cap, jnp.minimum(state.size + n, cap))


def sample(state: ReplayState, key, batch_size: int) -> Transition:
    """Uniform sample (with replacement) from the filled part of the buffer."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
    return jax.tree_util.tree_map(lambda buf: jnp.take(buf, idx, axis=0), state.data)
