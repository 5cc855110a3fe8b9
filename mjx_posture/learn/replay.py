"""A replay buffer that lives on the device: fixed arrays, a ring of rows, uniform sampling.

Storage is ``[rows, num_envs, ...]``: each training iteration writes one row, the
transitions of all envs at that step. Pure functions over :class:`ReplayState`;
inserting is a single row write, sampling is O(batch) (``randint`` + gather). The env
axis of the buffer is the env axis of the batch, so when environments are sharded over
devices (``--devices``) every device writes only its own envs' transitions and the
buffer is sharded with them.

``terminal`` marks transitions that ended in a fall (no bootstrapping); a time-limit
truncation is not terminal, so the critic bootstraps through it. ``valid`` is 0 for a
transition whose step ended in a broken (non-finite or implausible) state: its fields
are stored as zeros and the losses give it no weight, so the learner never sees a
blow-up while the row layout (one transition per env per iteration) stays fixed.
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
    valid: jax.Array  # (...,) 1.0, or 0.0 for a broken step (zeroed, weightless)


@struct.dataclass
class ReplayState:
    data: Transition  # arrays with leading dimensions (rows, num_envs)
    row: jax.Array  # next row to write
    rows_filled: jax.Array  # rows holding data (<= rows)

    @property
    def rows(self) -> int:
        return self.data.reward.shape[0]

    @property
    def num_envs(self) -> int:
        return self.data.reward.shape[1]

    @property
    def size(self) -> jax.Array:
        """Transitions stored."""
        return self.rows_filled * self.num_envs


def init(capacity: int, num_envs: int, obs_size: int, action_size: int,
         dtype=jnp.float32) -> ReplayState:
    """A buffer of ``capacity // num_envs`` rows of ``num_envs`` transitions."""
    rows = capacity // num_envs
    if rows < 1:
        raise ValueError(f"buffer capacity {capacity} is smaller than one row of {num_envs} envs")
    z = lambda *s: jnp.zeros((rows, num_envs) + s, dtype)  # noqa: E731
    data = Transition(z(obs_size), z(action_size), z(), z(obs_size), z(), z())
    return ReplayState(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def insert(state: ReplayState, batch: Transition) -> ReplayState:
    """Write one row (leading dim ``num_envs``), overwriting the oldest row when full."""
    if batch.reward.shape != (state.num_envs,):
        raise ValueError(f"insert expects one transition per env ({state.num_envs}), got "
                         f"reward shape {batch.reward.shape}")
    data = jax.tree_util.tree_map(
        lambda buf, x: jax.lax.dynamic_update_index_in_dim(buf, x.astype(buf.dtype), state.row, 0),
        state.data, batch)
    return ReplayState(data, (state.row + 1) % state.rows,
                       jnp.minimum(state.rows_filled + 1, state.rows))


def sample(state: ReplayState, key, batch_size: int) -> Transition:
    """Uniform sample (with replacement) of stored transitions."""
    k_row, k_env = jax.random.split(key)
    r = jax.random.randint(k_row, (batch_size,), 0, jnp.maximum(state.rows_filled, 1))
    e = jax.random.randint(k_env, (batch_size,), 0, state.num_envs)
    return jax.tree_util.tree_map(lambda buf: buf[r, e], state.data)


def sample_then_insert(state: ReplayState, key, batch_size: int,
                       batch: Transition) -> tuple[Transition, ReplayState]:
    """``sample`` the buffer as it is, then ``insert`` ``batch`` (so the sample never
    holds the new row).

    Inside a compiled loop XLA writes the row in place only if it can see that every
    gather from the buffer happens before the write; otherwise it copies the whole
    buffer each iteration (1.5 GB for 1e6 posture transitions). The written row is made
    to depend on the sample through an exact zero (the stored values are finite), which
    orders the reads first.
    """
    sample_ = sample(state, key, batch_size)
    total = sum(jnp.sum(x.astype(jnp.float32)) for x in jax.tree_util.tree_leaves(sample_))
    zero = jnp.where(jnp.isfinite(total), total, 0.0) * 0.0
    batch = jax.tree_util.tree_map(lambda x: x + zero.astype(x.dtype), batch)
    return sample_, insert(state, batch)
