"""Training stages as data, and parameter freezing by boolean masks.

A stage (:class:`mjx_posture.config.StageConfig`) becomes a :class:`StageSpec` of arrays:
which parts train, whether the trainable sub-policy cycles, and every how many gradient
updates. Inside the compiled loop the spec and the active sub-policy index are *traced*
values, so switching stages or cycling the active sub-policy never recompiles.

Freezing: optax computes the update for every leaf; afterwards the old parameters
**and** optimizer-state leaves are kept wherever the mask is off (``jnp.where``), so a
frozen leaf stays bit-identical (``optax.masked`` alone would pass raw gradients
through, and would need a static mask).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_posture.config import PARTS, StageConfig
from mjx_posture.networks import actor_part


@struct.dataclass
class StageSpec:
    train: jax.Array  # (6,) bool, config.PARTS order
    cycle: jax.Array  # () bool: one sub-policy trainable at a time
    cycle_every: jax.Array  # () int32: gradient updates per active sub-policy
    enabled: jax.Array  # () bool: False once a seed has finished all its stages

    @staticmethod
    def from_config(stage: StageConfig, enabled: bool = True) -> "StageSpec":
        return StageSpec(jnp.asarray(np.array([p in stage.train for p in PARTS])),
                         jnp.asarray(bool(stage.cycle_policies)),
                         jnp.asarray(int(stage.cycle_every), jnp.int32),
                         jnp.asarray(bool(enabled)))


def active_policy(spec: StageSpec, stage_updates, num_policies: int):
    """Index of the trainable sub-policy (-1 when all of them train or none)."""
    k = (stage_updates // spec.cycle_every) % num_policies
    return jnp.where(spec.cycle, k, -1).astype(jnp.int32)


def actor_mask(actor_params, spec: StageSpec, active):
    """Pytree of bool scalars shaped like ``actor_params`` (top-level names decide)."""
    out = {}
    for name, sub in actor_params.items():
        part = actor_part(name)
        on = spec.train[PARTS.index(part)]
        if part == "policies":
            k = int(name.split("_")[1])
            on = on & (~spec.cycle | (active == k))
        out[name] = jax.tree_util.tree_map(lambda _, on=on: on, sub)
    return out


def critic_mask(critic_params, spec: StageSpec):
    on = spec.train[PARTS.index("critic")]
    return jax.tree_util.tree_map(lambda _: on, critic_params)


def normalizer_trains(spec: StageSpec) -> jax.Array:
    """Whether the observation normaliser's statistics may move in this stage: when the
    stage lists ``normalizer`` (which config validation allows only together with the
    observers and the critic, its two readers).

    The default lists it, so the paper's stages behave as described: its refinement
    (coordinator only, critic locked) freezes the normaliser with the critic and the
    observers, and a critic-only warm-up leaves a loaded actor's inputs unchanged. The
    paper has no normaliser at all; freezing it with its readers is the choice that keeps
    every frozen part computing exactly the same function.
    """
    return spec.train[PARTS.index("normalizer")]


def keep_frozen(new, old, mask):
    """Select ``new`` where ``mask`` is on, else ``old`` (exactly), leaf by leaf."""
    return jax.tree_util.tree_map(lambda n, o, m: jnp.where(m, n, o), new, old, mask)


def keep_frozen_opt_state(new_state, old_state, mask, params):
    """Apply :func:`keep_frozen` to every optimizer-state subtree shaped like the params
    (Adam's moments); scalars such as the step count follow the new state."""
    pstruct = jax.tree_util.tree_structure(params)

    def is_param_tree(x):
        return jax.tree_util.tree_structure(x) == pstruct

    def f(n, o):
        return keep_frozen(n, o, mask) if is_param_tree(n) else n

    return jax.tree_util.tree_map(f, new_state, old_state, is_leaf=is_param_tree)
