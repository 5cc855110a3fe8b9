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

n-step returns (``ddpg.n_step``, :func:`sample_n_step`): a buffer made with
``episode_ends=True`` also stores ``last``, 1 where the episode ended at that step (a
fall, the time limit or a broken state). Consecutive rows of one env are consecutive
steps, so an n-step sample is a gather along the row axis: the sampled step and up to
``n - 1`` that follow it, cut at the episode's end, at a broken step and at the newest
row written. It returns the discounted sum of their rewards, the observation the last
of them led to, whether that one fell, and in ``steps`` how many were summed; the
update bootstraps with ``gamma ** steps``. As in FastTD3 and Rainbow, the steps after
the first are the behaviour policy's, with no off-policy correction.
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
    # Stored only by a buffer with episode_ends (n-step returns): 1.0 where the episode
    # ended at this step (fall, time limit or broken), else 0.0.
    last: jax.Array | None = None
    # Only in an n-step sample: how many steps ``reward`` sums (1 to n); the update
    # bootstraps next_obs with gamma ** steps. None: one step.
    steps: jax.Array | None = None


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
         dtype=jnp.float32, episode_ends: bool = False) -> ReplayState:
    """A buffer of ``capacity // num_envs`` rows of ``num_envs`` transitions; with
    ``episode_ends`` it also stores ``Transition.last`` (what n-step sampling needs)."""
    rows = capacity // num_envs
    if rows < 1:
        raise ValueError(f"buffer capacity {capacity} is smaller than one row of {num_envs} envs")
    z = lambda *s: jnp.zeros((rows, num_envs) + s, dtype)  # noqa: E731
    data = Transition(z(obs_size), z(action_size), z(), z(obs_size), z(), z(),
                      last=z() if episode_ends else None)
    return ReplayState(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def insert(state: ReplayState, batch: Transition) -> ReplayState:
    """Write one row (leading dim ``num_envs``), overwriting the oldest row when full."""
    if batch.reward.shape != (state.num_envs,):
        raise ValueError(f"insert expects one transition per env ({state.num_envs}), got "
                         f"reward shape {batch.reward.shape}")
    if (batch.last is None) != (state.data.last is None):
        raise ValueError("insert: the row and the buffer disagree on Transition.last "
                         f"(buffer episode_ends={state.data.last is not None})")
    data = jax.tree_util.tree_map(
        lambda buf, x: jax.lax.dynamic_update_index_in_dim(buf, x.astype(buf.dtype), state.row, 0),
        state.data, batch)
    return ReplayState(data, (state.row + 1) % state.rows,
                       jnp.minimum(state.rows_filled + 1, state.rows))


def _draw(state: ReplayState, key, batch_size: int):
    """(rows, envs) of a uniform sample with replacement: the draws of both samplers."""
    k_row, k_env = jax.random.split(key)
    r = jax.random.randint(k_row, (batch_size,), 0, jnp.maximum(state.rows_filled, 1))
    e = jax.random.randint(k_env, (batch_size,), 0, state.num_envs)
    return r, e


def sample(state: ReplayState, key, batch_size: int) -> Transition:
    """Uniform sample (with replacement) of stored transitions."""
    r, e = _draw(state, key, batch_size)
    return jax.tree_util.tree_map(lambda buf: buf[r, e], state.data)


def sample_n_step(state: ReplayState, key, batch_size: int, n_max: int, gamma,
                  n=None) -> Transition:
    """Uniform sample of stored steps, each with its n-step return (module docstring).

    ``n_max`` (static) is how many rows are gathered; ``n`` (<= n_max, may be traced,
    default n_max) how many may be summed; ``gamma`` discounts them. The draws are
    :func:`sample`'s, so ``n = 1`` returns its transitions (with ``steps`` 1).
    """
    if state.data.last is None:
        raise ValueError("sample_n_step needs a buffer made with episode_ends=True")
    n = n_max if n is None else n
    r, e = _draw(state, key, batch_size)
    k = jnp.arange(n_max)
    rows_k = (r[:, None] + k) % state.rows  # (batch, n_max): the step and those after it
    newer = (state.row - 1 - r) % state.rows  # rows written after row r
    d = state.data
    at = lambda buf: buf[rows_k, e[:, None]]  # noqa: E731
    reward, last, valid = at(d.reward), at(d.last), at(d.valid)
    # A broken step ends its env's episode too (the env reset there); sampled itself, it
    # sums nothing after it (and weighs nothing).
    stop = jnp.maximum(last, 1.0 - valid)
    ended_before = (jnp.cumsum(stop, axis=1) - stop) > 0
    ok = (k <= newer[:, None]) & (k < n) & (valid > 0) & ~ended_before
    ok = ok.at[:, 0].set(True)  # the sampled step itself (its valid is its weight)
    ok = jnp.cumprod(ok.astype(jnp.int32), axis=1).astype(bool)  # contiguous from it
    steps = jnp.sum(ok, axis=1)
    ret = jnp.sum(jnp.where(ok, gamma ** k.astype(reward.dtype) * reward, 0.0), axis=1)
    end = rows_k[jnp.arange(batch_size), steps - 1]
    return Transition(d.obs[r, e], d.action[r, e], ret, d.next_obs[end, e], d.terminal[end, e],
                      d.valid[r, e], steps=steps.astype(reward.dtype))


def sample_then_insert(state: ReplayState, key, batch_size: int, batch: Transition,
                       n_step: int = 1, gamma=None, n=None) -> tuple[Transition, ReplayState]:
    """``sample`` the buffer as it is (``sample_n_step`` with ``n_step`` rows > 1), then
    ``insert`` ``batch`` (so the sample never holds the new row).

    Inside a compiled loop XLA writes the row in place only if it can see that every
    gather from the buffer happens before the write; otherwise it copies the whole
    buffer each iteration (1.5 GB for 1e6 posture transitions). The written row is made
    to depend on the sample through an exact zero (the stored values are finite), which
    orders the reads first.
    """
    if n_step > 1:
        sample_ = sample_n_step(state, key, batch_size, n_step, gamma, n)
    else:
        sample_ = sample(state, key, batch_size)
    total = sum(jnp.sum(x.astype(jnp.float32)) for x in jax.tree_util.tree_leaves(sample_))
    zero = jnp.where(jnp.isfinite(total), total, 0.0) * 0.0
    batch = jax.tree_util.tree_map(lambda x: x + zero.astype(x.dtype), batch)
    return sample_, insert(state, batch)
