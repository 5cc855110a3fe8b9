"""Learning diagnostics for ``metrics.csv``: what the reward is made of, whether the
critic's values mean anything, what the actor excites and how the coordinator mixes.

Per chunk and seed (averages over the chunk's env steps that did not break):

* ``penalty_<term>``: each of eq. (2)'s weighted penalty terms (``env.REWARD_TERMS``),
  and ``r_grf``, the share of steps with both feet on the ground;
* ``q_start_mean`` against ``mc_return_mean``: the critic's Q of each episode's first
  state and action, and the discounted return that episode then earned, over the
  episodes that ended in a fall within the chunk (``mc_episodes``; a fall has no tail to
  bootstrap, so the return is exact). A critic that learns tracks it; one far above it
  overestimates;
* ``excitation_mean`` and ``excitation_saturated`` (the share of excitations at < 0.01 or
  > 0.99) of the behaviour actions;
* ``coordinator_entropy`` (nats; log K is uniform mixing, 0 one sub-policy) and
  ``coordinator_share_<k>``: how often sub-policy k had the largest weight.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from mjx_posture.sim.env import REWARD_TERMS


@struct.dataclass
class MonteCarlo:
    """Per env: Q at the episode's first step, its discounted return so far, gamma^t."""

    q0: Any
    ret: Any
    disc: Any

    @staticmethod
    def create(num_envs: int) -> "MonteCarlo":
        z = jnp.zeros((num_envs,), jnp.float32)
        return MonteCarlo(z, z, jnp.ones_like(z))


def step_stats(mc: MonteCarlo, first, q_now, reward, fell, valid, action, weights,
               metrics: dict, gamma: float):
    """(new MonteCarlo, sums for this iteration) for one batched env step.

    ``first``: the step began an episode; ``fell``: it ended one in a fall (not broken);
    ``valid``: it did not break; ``weights``: coordinator weights (n, K) or (n, K, A).
    """
    q0 = jnp.where(first, q_now, mc.q0)
    disc = jnp.where(first, 1.0, mc.disc)
    ret = jnp.where(first, 0.0, mc.ret) + disc * jnp.where(valid, reward, 0.0)
    new = MonteCarlo(q0, ret, disc * gamma)
    v = valid.astype(jnp.float32)
    stats = dict(valid_steps=jnp.sum(v), mc_episodes=jnp.sum(fell.astype(jnp.int32)),
                 q_start_sum=jnp.sum(jnp.where(fell, q0, 0.0)),
                 mc_return_sum=jnp.sum(jnp.where(fell, ret, 0.0)),
                 excitation_sum=jnp.sum(v * jnp.mean(action, axis=-1)),
                 saturated_sum=jnp.sum(v * jnp.mean(((action < 0.01) | (action > 0.99))
                                                    .astype(jnp.float32), axis=-1)))
    for k in REWARD_TERMS:
        if f"penalty_{k}" in metrics:
            stats[f"penalty_{k}_sum"] = jnp.sum(jnp.where(valid, metrics[f"penalty_{k}"], 0.0))
    if "both_feet" in metrics:
        stats["r_grf_sum"] = jnp.sum(jnp.where(valid, metrics["both_feet"], 0.0))
    K = weights.shape[1]
    ent = -jnp.sum(weights * jnp.log(jnp.maximum(weights, 1e-12)), axis=1)  # (n,) or (n, A)
    ent = ent if ent.ndim == 1 else jnp.mean(ent, axis=-1)
    top = jax.nn.one_hot(jnp.argmax(weights, axis=1), K)  # (n, K) or (n, A, K)
    top = top if top.ndim == 2 else jnp.mean(top, axis=1)
    stats["entropy_sum"] = jnp.sum(v * ent)
    stats["coordinator_top"] = jnp.sum(v[:, None] * top, axis=0)  # (K,)
    return new, stats


def fields(num_policies: int) -> tuple:
    return (tuple(f"penalty_{k}" for k in REWARD_TERMS)
            + ("r_grf", "q_start_mean", "mc_return_mean", "mc_episodes", "excitation_mean",
               "excitation_saturated", "coordinator_entropy")
            + tuple(f"coordinator_share_{k}" for k in range(num_policies)))


def columns(get, num_policies: int) -> dict:
    """The CSV columns of one seed; ``get(name)`` reads that seed's chunk sum."""
    n = float(get("valid_steps"))
    n_mc = int(get("mc_episodes"))

    def mean(key, count=n):
        try:
            return float(get(key)) / count if count else ""
        except KeyError:  # e.g. an env without the posture reward's terms
            return ""

    out = {f"penalty_{k}": mean(f"penalty_{k}_sum") for k in REWARD_TERMS}
    out.update(r_grf=mean("r_grf_sum"), q_start_mean=mean("q_start_sum", n_mc),
               mc_return_mean=mean("mc_return_sum", n_mc), mc_episodes=n_mc,
               excitation_mean=mean("excitation_sum"),
               excitation_saturated=mean("saturated_sum"),
               coordinator_entropy=mean("entropy_sum"))
    top = get("coordinator_top")
    for k in range(num_policies):
        out[f"coordinator_share_{k}"] = float(top[k]) / n if n else ""
    return out
