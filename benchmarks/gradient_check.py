"""The simulator's own gradient against finite differences (RESULTS.md, SHAC section).

    python benchmarks/gradient_check.py [--horizon 50] [--envs 8] [--directions 4]
        [--eps 0.05 0.2] [--source pretrained:clone_es] [--out FILE.json]

From ``--envs`` fresh resets of the default env (drops 0-4 cm, no noise), the policy
``--source`` acts for ``--horizon`` control steps; the first step's excitations get an
extra ``delta``. The discounted return (gamma 0.99, summed until the first fall) is then
a function of ``delta``; its reverse-mode gradient at 0 (through the physics) is compared,
along ``--directions`` random unit directions, with central differences of step
``--eps``. Prints and writes (``--out``) each direction's correlation over the envs and
every slope. This is the check behind ``mjx_posture.learn.apg``: the analytic gradient
must carry the return's slope, which the TD critic does not (``critic_check``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--horizon", type=int, default=50)
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--directions", type=int, default=4)
    ap.add_argument("--eps", type=float, nargs="+", default=[0.05, 0.2])
    ap.add_argument("--source", default="pretrained:clone_es")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    from mjx_posture.learn.actor_controller import ActorController
    from mjx_posture.sim.env import make_env

    ctrl, cfg, _ = ActorController.load(args.source)
    env = make_env(cfg.env, obs_noise=0.0, act_noise=0.0)
    params, gamma = ctrl.init(), 0.99

    def ret(delta, key):
        def body(c, t):
            s, alive, disc = c
            a = ctrl.policy(params, None, s.obs) + jnp.where(t == 0, 1.0, 0.0) * delta
            s = env.step(s, a)
            r = s.reward * alive * disc
            return (s, alive * (1.0 - s.info["terminated"]), disc * gamma), r
        _, rs = jax.lax.scan(body, (env.reset(key), 1.0, 1.0), jnp.arange(args.horizon))
        return rs.sum()

    keys = jax.random.split(jax.random.PRNGKey(args.seed), args.envs)
    t0 = time.perf_counter()
    grad = np.asarray(jax.jit(jax.vmap(jax.grad(ret), in_axes=(None, 0)))(jnp.zeros(22), keys))
    compile_and_grad_s = time.perf_counter() - t0
    f = jax.jit(jax.vmap(ret, in_axes=(None, 0)))
    rng = np.random.default_rng(args.seed)
    dirs = rng.normal(size=(args.directions, 22))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    out = dict(args={k: str(v) for k, v in vars(args).items()}, finite=bool(np.isfinite(grad).all()),
               grad_norm=np.linalg.norm(grad, axis=1).tolist(), compile_and_grad_s=compile_and_grad_s,
               checks=[])
    for eps in args.eps:
        for j, d in enumerate(dirs):
            fd = (np.asarray(f(jnp.asarray(eps * d), keys)) - np.asarray(f(jnp.asarray(-eps * d), keys))) / (2 * eps)
            an = grad @ d
            corr = float(np.corrcoef(fd, an)[0, 1])
            out["checks"].append(dict(eps=eps, direction=j, correlation=corr, finite_difference=fd.tolist(),
                                      analytic=an.tolist()))
            print(f"eps {eps:g}, direction {j}: correlation over {args.envs} envs {corr:.3f}")
    print(f"gradient finite: {out['finite']}; |grad| per env {np.round(out['grad_norm'], 3).tolist()}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
