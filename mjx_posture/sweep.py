"""Hyper-parameter sweeps inside one compiled program: configs as an axis, like seeds.

A run's ``sweep`` (YAML ``sweep: {ddpg.actor_lr: [1e-4, 3e-4], ddpg.noise_sigma: [0.04,
0.1]}``, or ``train --sweep ddpg.actor_lr=1e-4,3e-4``) is a grid: every combination of
the listed values is a *variant*, and every variant trains ``num_seeds`` seeds. All
``num_variants x num_seeds`` agents run side by side under ``vmap`` in one program, the
way ``--seeds`` alone does. Agent ``i`` is variant ``i // num_seeds`` and seed index
``i % num_seeds``; seed index ``s`` draws the same random numbers in every variant
(common random numbers), so variants are compared on paired seeds.

Only values that enter the computation as numbers can be swept (:data:`SWEEPABLE`):
they reach the compiled loop as :class:`HParams`, a per-agent pytree of scalars. Sizes
and switches (``batch_size``, ``updates_per_step``, ``num_envs``, ``twin_critics``,
``noise: ou``, network widths) change array shapes or the program itself, so they take
one run each. The env's settings are the env's, one per run.
"""

from __future__ import annotations

import itertools
from typing import Any

import jax.numpy as jnp
from flax import struct

# The DDPG settings a sweep may vary, and the type each takes in the compiled loop.
SWEEPABLE = {
    "ddpg.actor_lr": float, "ddpg.critic_lr": float, "ddpg.gamma": float, "ddpg.tau": float,
    "ddpg.noise_sigma": float, "ddpg.ou_theta": float, "ddpg.target_noise": float,
    "ddpg.target_noise_clip": float, "ddpg.reward_scale": float, "ddpg.bc_weight": float,
    "ddpg.anchor_weight": float,
    "ddpg.warmup_steps": int, "ddpg.policy_delay": int, "ddpg.n_step": int,
}


@struct.dataclass
class HParams:
    """The sweepable DDPG settings as traced scalars (one agent's; stacked for many)."""

    actor_lr: Any
    critic_lr: Any
    gamma: Any
    tau: Any
    noise_sigma: Any
    ou_theta: Any
    target_noise: Any
    target_noise_clip: Any
    reward_scale: Any
    bc_weight: Any
    anchor_weight: Any
    warmup_steps: Any
    policy_delay: Any
    n_step: Any

    @staticmethod
    def of(ddpg) -> "HParams":
        """One agent's values, from a :class:`~mjx_posture.config.DDPGConfig`."""
        kw = {}
        for key, tp in SWEEPABLE.items():
            name = key.split(".", 1)[1]
            kw[name] = jnp.asarray(getattr(ddpg, name), jnp.float32 if tp is float else jnp.int32)
        return HParams(**kw)


def axes(cfg) -> list[tuple[str, tuple]]:
    """The sweep's axes, [(key, values)], in the config's order."""
    return [(k, tuple(v)) for k, v in cfg.sweep]


def variants(cfg) -> list[dict[str, Any]]:
    """Every combination of the sweep's values ([{}] without a sweep), last axis fastest."""
    ax = axes(cfg)
    return [dict(zip([k for k, _ in ax], combo)) for combo in itertools.product(*[v for _, v in ax])]


def num_agents(cfg) -> int:
    """Agents trained side by side: variants x seeds."""
    return len(variants(cfg)) * cfg.num_seeds


def agent_index(cfg, i: int) -> tuple[int, int]:
    """(variant, seed index) of agent ``i``."""
    return i // cfg.num_seeds, i % cfg.num_seeds


def variant_config(cfg, values: dict):
    """``cfg`` with one variant's values set and no sweep (validated)."""
    from mjx_posture import config as cfgmod

    ddpg = cfgmod.replace(cfg.ddpg, **{k.split(".", 1)[1]: v for k, v in values.items()})
    return cfgmod.replace(cfg, ddpg=ddpg, sweep=())


def agent_config(cfg, i: int):
    """The single-agent config that agent ``i`` trains with."""
    return variant_config(cfg, variants(cfg)[agent_index(cfg, i)[0]])


def hparams(cfg) -> HParams:
    """Every agent's :class:`HParams`, stacked on a leading axis of :func:`num_agents`."""
    import jax

    rows = [HParams.of(agent_config(cfg, i).ddpg) for i in range(num_agents(cfg))]
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *rows)


def variant_label(cfg, i: int) -> str:
    """Agent ``i``'s swept values: ``ddpg.actor_lr=0.0003, ddpg.gamma=0.9`` ("" without a
    sweep; metrics.csv's ``variant`` column)."""
    return ", ".join(f"{k}={val:g}" for k, val in variants(cfg)[agent_index(cfg, i)[0]].items())


def describe(cfg, i: int) -> str:
    """What agent ``i`` is, for reports: ``ddpg.actor_lr=0.0003, seed 1``."""
    return ", ".join([p for p in (variant_label(cfg, i),) if p] + [f"seed {agent_index(cfg, i)[1]}"])


def needs_target_noise(cfg) -> bool:
    """Whether any agent smooths its target policy (the loop then draws its noise)."""
    return any(agent_config(cfg, i).ddpg.target_noise > 0 for i in range(num_agents(cfg)))


def needs_anchor(cfg) -> bool:
    """Whether any agent is pulled toward its warm start (the update then runs the
    anchor actor too; without, ``anchor_mse`` is not computed)."""
    return any(agent_config(cfg, i).ddpg.anchor_weight > 0 for i in range(num_agents(cfg)))


def max_n_step(cfg) -> int:
    """The longest n-step return of any agent: how many replay rows each sample gathers
    (1: the paper's one-step sampling, and a buffer without episode ends)."""
    return max(agent_config(cfg, i).ddpg.n_step for i in range(num_agents(cfg)))


def check(sweep, where: str = "sweep") -> tuple:
    """Validate a sweep's form: [(key, values)], keys from :data:`SWEEPABLE`, each with a
    non-empty list of numbers, no key twice. Returns it as a tuple of (key, tuple)."""
    from mjx_posture.config import ConfigError

    out, seen = [], set()
    for key, values in sweep:
        if key not in SWEEPABLE:
            raise ConfigError(f"{where}: {key!r} cannot be swept; allowed: {', '.join(SWEEPABLE)} "
                              "(sizes and switches change the program: one run each)")
        if key in seen:
            raise ConfigError(f"{where}.{key}: given twice")
        seen.add(key)
        if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or not len(values):
            raise ConfigError(f"{where}.{key}: expected a non-empty list of values, got {values!r}")
        tp = SWEEPABLE[key]
        vals = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or (tp is int and not float(v).is_integer()):
                raise ConfigError(f"{where}.{key}: expected {'integers' if tp is int else 'numbers'}, got {v!r}")
            vals.append(tp(v))
        if len(set(vals)) != len(vals):
            raise ConfigError(f"{where}.{key}: a value is listed twice: {vals}")
        out.append((key, tuple(vals)))
    return tuple(out)


def parse_cli(items) -> list[tuple[str, list]]:
    """``--sweep KEY=V1,V2,...`` strings -> [(key, [values])] (values read as YAML)."""
    import yaml

    from mjx_posture.config import ConfigError

    out = []
    for item in items or ():
        if "=" not in item:
            raise ConfigError(f"--sweep {item!r}: expected KEY=V1,V2,... (e.g. ddpg.actor_lr=1e-4,3e-4)")
        key, raw = item.split("=", 1)
        out.append((key.strip(), [yaml.safe_load(x) for x in raw.split(",") if x.strip()]))
    return out
