"""The learner's whole state as one named pytree, and its named on-disk layout.

:class:`LearnerState` is what the compiled training loop carries (one per seed, stacked
under ``vmap``). ``checkpoints/latest`` stores it **by name**: :func:`to_named` turns it
into nested dicts whose keys are the fields and parameter names, e.g.::

    critic/critic/dense_0/kernel          actor/policy_3/dense_1/bias
    actor/coordinator/...                 actor/observer_joint_pos/...
    actor_target/..., critic_target/...   actor_opt/0/mu/policy_3/...
    normalizer/mean, normalizer/var       replay/data/obs, replay/row
    env/data/qpos, env/muscle/activation  best/median10/actor/...

so plain ``orbax`` restores it without this package, and :func:`from_named` maps it back
onto a template, failing with the missing and unexpected names when the structure
changed instead of silently misplacing arrays. ``LAYOUT`` versions the layout.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from flax import struct

from mjx_posture.learn import treepaths

# named-1 (stop <= 8) stored flat leaf_0000 ... leaves in flatten order; named-2 (stops
# 9-12) kept the stage index and budgets on the host, not in the state.
LAYOUT = "named-3"


class LayoutError(ValueError):
    pass


@struct.dataclass
class Best:
    """The actor and normaliser at the best point of one selection rule."""

    value: Any  # the rule's value there (-inf: none yet)
    actor: Any
    norm: Any
    episode: Any  # episode count at that point
    env_steps: Any


@struct.dataclass
class Policy:
    """An actor and its normaliser: what a policy checkpoint holds."""

    actor: Any
    norm: Any


@struct.dataclass
class LearnerState:
    """Everything one seed's training carries between iterations."""

    ts: Any  # ddpg.TrainState: networks, targets, optimiser states, normaliser, updates
    env: Any  # env.EnvState of num_envs envs
    buffer: Any  # replay.ReplayState
    noise: Any  # (num_envs, action_size) exploration noise state (Ornstein-Uhlenbeck)
    key: Any  # PRNG key
    iterations: Any  # env steps per env, all stages
    stage: Any  # index of the current stage (config.stages)
    stage_start_episodes: Any  # ``episodes`` when it began
    stage_start_iterations: Any  # ``iterations`` when it began
    finished: Any  # bool: every stage done (or max_env_steps reached); nothing learns
    stage_updates: Any  # gradient updates in the current stage
    episodes: Any  # finished episodes, all stages
    ring: Any  # last 10 episode returns (-inf: empty)
    best: Any  # dict rule name ("reward", "mean10", "median10") -> Best
    mc: Any  # diagnostics.MonteCarlo: each env's episode Q at start and return so far


# Top-level renames: the TrainState's fields come up a level, and the names say what is
# stored, not how the code calls it.
_RENAME = {"ts": None, "norm": "normalizer", "buffer": "replay"}


def _key_name(k) -> str:
    for attr in ("name", "key", "idx"):
        if hasattr(k, attr):
            return str(getattr(k, attr))
    return str(k)


def _names(tree) -> tuple[list[tuple[str, ...]], list, Any]:
    import jax

    flat, treedef = jax.tree_util.tree_flatten_with_path(tree)
    names = []
    for path, _ in flat:
        parts = []
        for depth, k in enumerate(path):
            n = _key_name(k)
            if depth <= 1 and n in _RENAME:
                if _RENAME[n] is None:
                    continue
                n = _RENAME[n]
            parts.append(n)
        names.append(tuple(parts))
    return names, [x for _, x in flat], treedef


def to_named(state) -> dict:
    """Nested dicts of numpy arrays keyed by field and parameter names.

    Empty arrays (MJX keeps some, e.g. constraint rows of a contact-free model) are left
    out: orbax cannot store them, and :func:`from_named` takes them from the template.
    """
    import jax

    names, leaves, _ = _names(jax.device_get(state))
    return treepaths.nest((parts, np.asarray(x)) for parts, x in zip(names, leaves) if np.size(x))


def from_named(named: dict, template):
    """The pytree of ``template``'s structure with ``named``'s arrays (numpy)."""
    import jax

    names, leaves, treedef = _names(jax.device_get(template))

    def get(parts):
        node = named
        for p in parts:
            if not isinstance(node, dict) or p not in node:
                return None
            node = node[p]
        return node

    out, missing, wrong = [], [], []
    for parts, t in zip(names, leaves):
        t = np.asarray(t)
        x = get(parts)
        if x is None:
            if t.size:
                missing.append("/".join(parts))
            out.append(t)
            continue
        x = np.asarray(x)
        if x.shape != t.shape:
            wrong.append(f"{'/'.join(parts)} {x.shape} (expected {t.shape})")
        out.append(x.astype(t.dtype))
    expected = {treepaths.join(p) for p, t in zip(names, leaves) if np.size(t)}
    extra = sorted(set(map(treepaths.join, treepaths.flatten(named))) - expected)
    if missing or wrong or extra:
        def head(xs):
            return ", ".join(xs[:6]) + (f" and {len(xs) - 6} more" if len(xs) > 6 else "")
        raise LayoutError(
            "the checkpoint does not match this run's learner state"
            + (f"; missing: {head(missing)}" if missing else "")
            + (f"; unexpected: {head(extra)}" if extra else "")
            + (f"; wrong shape: {head(wrong)}" if wrong else "")
            + " (a different config, e.g. num_envs, network sizes, num_seeds or sweep, or another "
              "version of mjx_posture)")
    return jax.tree_util.tree_unflatten(treedef, out)

