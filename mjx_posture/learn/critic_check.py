"""Does the critic's action gradient point where the return rises? (issue 11 diagnostics)

DDPG's actor climbs ``grad_a Q(s, a)`` at ``a = pi(s)``. A critic can fit the returns'
*level* (``q_start_mean`` against ``mc_return_mean`` in ``metrics.csv``) and still have
the wrong *slope*. This module measures the slope against the simulator itself: from
states the run's own actor visits, it perturbs the first action by ``+-eps`` along a
direction ``d``, follows the actor for ``horizon`` steps, and takes the central
difference of the discounted returns,

    D(d) = (R(pi(s) + eps d) - R(pi(s) - eps d)) / (2 eps),

the true directional derivative of Q^pi (the env is deterministic without noise; the
tail beyond the horizon weighs gamma^horizon). It is compared with the critic's
``grad_a Q . d`` along the critic's own gradient direction (does the return rise where
the critic says? ``uphill_share``; by how much? ``slope_ratio``) and along random unit
directions (their Pearson correlation over states and directions, the share of equal
signs, and ``steepness_ratio``: the critic's median absolute slope over the true one's).

  python -m mjx_posture.critic_check --run runs/ws_cpu --states 32 --directions 8

It reads the run's ``latest`` checkpoint (the whole learner state: actor, critic and
normaliser of every agent) and checks each agent. Broken rollouts (non-finite or
implausible) are counted and left out, never used as returns.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np


# The two loops below are their own scans, not :func:`mjx_posture.sim.rollouts.rollout`:
# one freezes each env at its own step, the other holds a per-env first action, and a
# rollout's policy sees neither the step index nor per-env parameters.
def sample_states(env, agent, actor, norm, key, n: int, max_steps: int):
    """``n`` env states the actor reaches: each env follows the deterministic actor from a
    reset for its own number of steps, drawn from [0, max_steps); returns (states, alive)."""
    k_reset, k_len = jax.random.split(key)
    states = jax.vmap(env.reset)(jax.random.split(k_reset, n))
    stop = jax.random.randint(k_len, (n,), 0, max_steps)
    act = jax.vmap(lambda o: agent.policy(actor, norm, o))
    pick = jax.vmap(lambda c, a, b: jax.tree_util.tree_map(lambda x, y: jnp.where(c, x, y), a, b))

    def body(c, t):
        s, alive = c
        nxt = jax.vmap(env.step)(s, act(s.obs))
        go = t < stop
        alive = alive & jnp.where(go, nxt.done < 0.5, True)
        return (pick(go, nxt, s), alive), None

    (states, alive), _ = jax.lax.scan(body, (states, jnp.ones((n,), bool)), jnp.arange(max_steps))
    return states, alive


def returns_from(env, agent, actor, norm, states, first_action, horizon: int, gamma: float,
                 hold: int = 1):
    """Discounted return of ``horizon`` steps: ``first_action`` held for ``hold`` steps,
    then the actor; and whether each rollout stayed unbroken (no non-finite or
    implausible state)."""
    act = jax.vmap(lambda o: agent.policy(actor, norm, o))

    def body(c, t):
        s, ret, alive, broken = c
        a = jnp.where(t < hold, first_action, act(s.obs))
        nxt = jax.vmap(env.step)(s, a)
        ret = ret + jnp.where(alive, gamma ** t * nxt.reward, 0.0)
        bad = (nxt.info["nonfinite"] + nxt.info["implausible"]) > 0
        return (nxt, ret, alive & (nxt.done < 0.5), broken | (alive & bad)), None

    n = first_action.shape[0]
    init = (states, jnp.zeros((n,)), jnp.ones((n,), bool), jnp.zeros((n,), bool))
    (_, ret, _, broken), _ = jax.lax.scan(body, init, jnp.arange(horizon))
    return ret, ~broken


def check_agent(env, agent, actor, critic, norm, key, n_states: int = 32, n_dirs: int = 8,
                eps: float = 0.05, horizon: int = 500, max_start: int = 300, gamma: float = 0.99,
                hold: int = 1):
    """The slope check of one agent (see the module docstring); a dict of summaries and
    the raw per-state numbers. ``hold`` > 1 holds the perturbed first action for that many
    steps (how the true slope grows with a longer decision; the critic's slope is still
    its one-step one, so only the true side is then comparable across holds)."""
    k_s, k_d = jax.random.split(key)
    states, alive = jax.jit(sample_states, static_argnums=(0, 1, 5, 6))(
        env, agent, actor, norm, k_s, n_states, max_start)
    obs = states.obs
    a0 = agent.policy(actor, norm, obs)
    grad = jax.vmap(jax.grad(lambda a, o: agent._q(critic, norm, o, a)))(a0, obs)  # (n, A)
    g_norm = jnp.linalg.norm(grad, axis=-1)
    rand = jax.random.normal(k_d, (n_states, n_dirs - 1, a0.shape[-1]))
    dirs = jnp.concatenate([(grad / jnp.maximum(g_norm, 1e-12)[:, None])[:, None], rand
                            / jnp.linalg.norm(rand, axis=-1, keepdims=True)], axis=1)  # (n, K, A)
    critic_slope = jnp.einsum("na,nka->nk", grad, dirs)
    rep = lambda x: jnp.repeat(x, n_dirs, axis=0)  # noqa: E731  (n, ...) -> (n * K, ...)
    flat_states = jax.tree_util.tree_map(lambda x: jnp.concatenate([rep(x), rep(x)]), states)
    first = jnp.concatenate([(a0[:, None] + eps * dirs).reshape(-1, a0.shape[-1]),
                             (a0[:, None] - eps * dirs).reshape(-1, a0.shape[-1])])
    ret, ok = jax.jit(returns_from, static_argnums=(0, 1, 6, 7, 8))(
        env, agent, actor, norm, flat_states, first, horizon, gamma, hold)
    m = n_states * n_dirs
    true_slope = ((ret[:m] - ret[m:]) / (2 * eps)).reshape(n_states, n_dirs)
    unbroken = (ok[:m] & ok[m:]).reshape(n_states, n_dirs)
    cs, ts, unbroken, alive = (np.asarray(x) for x in (critic_slope, true_slope, unbroken, alive))
    ok = unbroken & alive[:, None]
    along = ok[:, 0]
    rand_ok = ok[:, 1:]
    x, y = cs[:, 1:][rand_ok], ts[:, 1:][rand_ok]
    corr = float(np.corrcoef(x, y)[0, 1]) if len(x) > 2 and x.std() > 0 and y.std() > 0 else float("nan")
    return dict(
        states=int(alive.sum()), broken_rollouts=int((~unbroken & alive[:, None]).sum()),
        uphill_share=float(np.mean(ts[along, 0] > 0)) if along.any() else float("nan"),
        slope_ratio_median=float(np.median(ts[along, 0] / cs[along, 0])) if along.any() else float("nan"),
        critic_slope_median=float(np.median(cs[along, 0])) if along.any() else float("nan"),
        true_slope_median=float(np.median(ts[along, 0])) if along.any() else float("nan"),
        random_direction_corr=corr,
        steepness_ratio=(float(np.median(np.abs(x)) / np.median(np.abs(y)))
                         if len(x) and np.median(np.abs(y)) > 0 else float("nan")),
        random_sign_agreement=float(np.mean(np.sign(x) == np.sign(y))) if len(x) else float("nan"),
        eps=eps, horizon=horizon, directions=n_dirs, hold=hold,
        raw=dict(critic_slope=cs.tolist(), true_slope=ts.tolist(), ok=ok.tolist()))


def load_latest(run: Path):
    """(config, agent, [(actor, critic, norm) per agent]) from a run's ``latest``."""
    from mjx_posture import config as cfgmod
    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.learn.ddpg import Normalizer

    cfg = cfgmod.load(run / "config.yaml")
    tree, _ = ck.load(run, "latest")  # learner_state.to_named: the TrainState's fields on top
    n = jax.tree_util.tree_leaves(tree["actor"])[0].shape[0]
    row = lambda t, i: jax.tree_util.tree_map(lambda x: jnp.asarray(x[i]), t)  # noqa: E731
    agents = [(row(tree["actor"], i), row(tree["critic"], i), Normalizer(**row(tree["normalizer"], i)))
              for i in range(n)]
    return cfg, ck.make_agent(cfg), agents


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", type=Path, required=True, help="a training run with a 'latest' checkpoint")
    ap.add_argument("--states", type=int, default=32)
    ap.add_argument("--directions", type=int, default=8, help="the critic's own direction + random ones")
    ap.add_argument("--eps", type=float, default=0.05, help="perturbation size (L2, excitation units)")
    ap.add_argument("--horizon", type=int, default=500, help="env steps of each return")
    ap.add_argument("--max-start", type=int, default=300, help="states from the first N steps")
    ap.add_argument("--hold", type=int, default=1, help="steps the perturbed first action is held")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="JSON with the summaries and raw slopes")
    args = ap.parse_args(argv)
    if args.directions < 2 or args.states < 2 or args.eps <= 0 or not 1 <= args.hold <= args.horizon:
        raise SystemExit("error: --directions and --states must be >= 2, --eps > 0, "
                         "1 <= --hold <= --horizon")
    from mjx_posture import config as cfgmod
    from mjx_posture.sim.env import make_env

    cfg, agent, agents = load_latest(args.run)
    # No perception or actuation noise: the returns must be deterministic functions of
    # the first action. The config's drops and inclines stay.
    env = make_env(cfgmod.replace(cfg.env, obs_noise=0.0, act_noise=0.0))
    out = []
    for i, (actor, critic, norm) in enumerate(agents):
        r = check_agent(env, agent, actor, critic, norm, jax.random.PRNGKey(args.seed), args.states,
                        args.directions, args.eps, args.horizon, args.max_start, cfg.ddpg.gamma,
                        args.hold)
        r["agent"] = i
        out.append(r)
        print(json.dumps({k: v for k, v in r.items() if k != "raw"}), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(dict(run=str(args.run), command=" ".join(sys.argv), agents=out), indent=1))
    return 0
