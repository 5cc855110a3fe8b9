"""How much of a PPO agent's standing under actuation noise is the clip's bias (CPU is enough).

    python benchmarks/ppo_clip_bias.py RUN_DIR [--seconds 60] [--drop 0.06] [--envs 8]

The env clips noisy excitations to [0, 1], so noise raises a low excitation on average:
E[clip(u + s N, 0, 1)] > u. An agent trained under actuation noise can come to rely on
that. This runs the run's deterministic policy after one drop, without noise, with (a) its
own excitations, (b) their expectation under the clip at s = 0.02 and 0.04 (deterministic:
the bias alone), (c) the env's actuation noise at those s (the bias and the variation),
and prints each env's standing time and the count of broken episodes.
"""

from __future__ import annotations

import argparse
import time

import jax
from jax.scipy.stats import norm

from mjx_posture import Scenario, make_env
from mjx_posture.learn import ppo
from mjx_posture.sim.episodes import until_fallen


def clipped_mean(u, s):
    """E[clip(u + s N, 0, 1)] for N standard normal."""
    a, b = -u / s, (1 - u) / s
    return u * (norm.cdf(b) - norm.cdf(a)) + s * (norm.pdf(a) - norm.pdf(b)) + (1 - norm.cdf(b))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--drop", type=float, default=0.06, help="drop height (m); the noise protocol's")
    ap.add_argument("--envs", type=int, default=8)
    args = ap.parse_args(argv)
    policy, params, _ = ppo.load_policy(args.run)
    env = make_env(auto_reset=False)
    det = lambda o: policy.policy(params, None, o)  # noqa: E731
    rows = [("deterministic", det, 0.0)]
    for s in (0.02, 0.04):
        rows += [(f"E[clip(u + {s} N)]", lambda o, s=s: clipped_mean(det(o), s), 0.0),
                 (f"actuation noise {s}", det, s)]
    keys = jax.random.split(jax.random.PRNGKey(7), args.envs)
    for name, act, sigma in rows:
        sc = Scenario.make(drop_height=args.drop, act_sigma=sigma, time_limit=args.seconds, shape=(args.envs,))
        t = time.perf_counter()
        out = jax.jit(lambda st: until_fallen(env, act, st, int(round(args.seconds / env.dt))))(
            jax.vmap(env.reset_with)(keys, sc))
        print(f"{name:22s} standing (s) {' '.join(f'{x:.2f}' for x in out.standing.tolist())}"
              f"  broken {int(out.broken.sum())}  ({time.perf_counter() - t:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
