"""Training stages as data, and parameter freezing by boolean masks.

A stage (:class:`mjx_posture.config.StageConfig`) becomes a :class:`StageSpec` of arrays:
which parts train, whether the trainable sub-policy cycles, and every how many gradient
updates. A run's stages become one :class:`StagePlan`: the specs stacked, and each
stage's budgets. Inside the compiled loop the stage index, its spec, its budgets and the
active sub-policy index are *traced* values: the loop itself ends a stage, starts the
next (:func:`stage_over`), and switching stages or cycling the active sub-policy never
recompiles.

Freezing: optax computes the update for every parameter; afterwards the old parameters
**and** optimizer moments are kept wherever the mask is off (``jnp.where``, in
:meth:`~mjx_posture.learn.ddpg.DDPG.update`), so a frozen part stays bit-identical
(``optax.masked`` alone would pass raw gradients through, and would need a static mask).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_posture.config import PARTS, StageConfig
from mjx_posture.learn.networks import actor_part


@struct.dataclass
class StageSpec:
    train: jax.Array  # (6,) bool, config.PARTS order
    cycle: jax.Array  # () bool: one sub-policy trainable at a time
    cycle_every: jax.Array  # () int32: gradient updates per active sub-policy
    enabled: jax.Array  # () bool: False once a seed has finished all its stages
    tau: jax.Array  # () float32: the targets' rate in this stage; 0 = the agent's ddpg.tau

    @staticmethod
    def from_config(stage: StageConfig, enabled: bool = True) -> "StageSpec":
        return StageSpec(jnp.asarray(np.array([p in stage.train for p in PARTS])),
                         jnp.asarray(bool(stage.cycle_policies)),
                         jnp.asarray(int(stage.cycle_every), jnp.int32),
                         jnp.asarray(bool(enabled)),
                         jnp.asarray(float(stage.tau), jnp.float32))


@struct.dataclass
class StagePlan:
    """All stages of a run as arrays (shared by every agent; indexed by the stage)."""

    specs: StageSpec  # each field stacked: (num_stages, ...)
    episodes: jax.Array  # (num_stages,) int32: episodes that end the stage
    iterations: jax.Array  # (num_stages,) int32: env steps per env that end it (0: none)
    max_iterations: jax.Array  # () int32: env steps per env that end the run (0: none)

    @staticmethod
    def from_config(cfg) -> "StagePlan":
        """A :class:`~mjx_posture.config.TrainConfig`'s stages. Env-step budgets (all envs
        together) become iterations, ``ceil(env_steps / num_envs)``: a stage ends after the
        first iteration at which its env steps reach the budget."""
        per = lambda steps: -(-int(steps) // cfg.num_envs)  # noqa: E731
        specs = [StageSpec.from_config(s) for s in cfg.stages]
        return StagePlan(jax.tree_util.tree_map(lambda *x: jnp.stack(x), *specs),
                         jnp.asarray([s.episodes for s in cfg.stages], jnp.int32),
                         jnp.asarray([per(s.env_steps) for s in cfg.stages], jnp.int32),
                         jnp.asarray(per(cfg.max_env_steps), jnp.int32))

    def spec(self, stage, finished) -> StageSpec:
        """The spec of ``stage`` (traced), disabled once the agent has ``finished``."""
        spec = jax.tree_util.tree_map(lambda x: x[stage], self.specs)
        return spec.replace(enabled=spec.enabled & ~finished)


def stage_over(plan: StagePlan, stage, stage_episodes, stage_iterations, iterations):
    """(over, out_of_steps): whether the stage's episode or env-step budget is spent, and
    whether the run's ``max_env_steps`` is."""
    its = plan.iterations[stage]
    over = (stage_episodes >= plan.episodes[stage]) | ((its > 0) & (stage_iterations >= its))
    return over, (plan.max_iterations > 0) & (iterations >= plan.max_iterations)


def checkpoint_prefix(cfg, stage: int) -> str:
    """The prefix of a stage's best-policy checkpoints: none for the first stage
    (``best_median10``), the stage's name otherwise (``refine_best_reward``)."""
    return "" if stage == 0 else f"{cfg.stages[stage].name}_"


def selection_rules(stage_cfg) -> tuple:
    """The best-policy checkpoints a stage writes, by its selection rule."""
    return ("reward", "mean10", "median10") if stage_cfg.selection == "stage1" else ("reward",)


def own_init_rule(cfg, stage: int) -> str | None:
    """For a stage that starts from a checkpoint of this run (``init_from: NAME``): the
    previous stage's selection rule it names (``best_median10`` -> ``median10``), taken
    inside the compiled loop from that stage's best point; None for no ``init_from`` or
    another run's (``RUN_DIR:NAME``). Raises ValueError naming the allowed names."""
    name = cfg.stages[stage].init_from
    if not name or ":" in name:
        return None
    rules = selection_rules(cfg.stages[stage - 1]) if stage > 0 else ()
    allowed = {checkpoint_prefix(cfg, stage - 1) + f"best_{r}": r for r in rules}
    if name in allowed:
        return allowed[name]
    prev = f" ({cfg.stages[stage - 1].name!r}): use one of {list(allowed)}" if allowed else ""
    raise ValueError(f"{name!r} is not a best-policy checkpoint of the previous stage{prev}, "
                     "or another run's policy checkpoint as RUN_DIR:NAME")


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
