"""Evolution strategies for controller parameters: ``python -m mjx_posture.es``.

    python -m mjx_posture.es [--popsize 48] [--envs-per-member 4] [--seconds 2.5]
                             [--generations 60] [--out runs/es] [--resume]

OpenAI-ES (Salimans et al. 2017): antithetic Gaussian perturbations of the flat
parameter vector, centred-rank fitness shaping, Adam on the estimated gradient. One
generation is one compiled call: ``popsize x envs_per_member`` envs (drops sampled from
``--drop``) run ``--seconds`` with the controller of their member, and a member's
fitness is the mean standing time of its envs (ties broken by the paper's reward, worth
at most 2 ms). An episode that ends in a broken state (non-finite or implausible) scores
0 and is counted, never standing time.

Outputs in ``--out``: ``es.csv`` (one row per generation), ``controller.npz`` (the
mean parameters and the reference observation, rewritten atomically every generation)
and ``checkpoints/latest`` (the whole ES state by name, for ``--resume``).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from flax import struct

TIE_BREAK = 1e-3  # s of fitness per unit of mean reward per step
CSV_FIELDS = ("generation", "fitness_mean", "fitness_max", "fitness_min", "broken",
              "theta_norm", "wall_s", "env_steps_per_s")


@struct.dataclass
class ESState:
    theta: Any  # (D,) the search distribution's mean
    opt: Any  # Adam state
    key: Any
    generation: Any


class OpenES:
    """OpenAI-ES over a controller's parameters on one env configuration."""

    def __init__(self, env, controller, popsize: int = 48, envs_per_member: int = 4,
                 seconds: float = 2.5, sigma: float = 0.05, lr: float = 0.02):
        import jax
        import jax.numpy as jnp
        import optax
        from jax.flatten_util import ravel_pytree

        if popsize < 2 or popsize % 2:
            raise ValueError(f"popsize must be even and >= 2 (antithetic pairs), got {popsize}")
        if envs_per_member < 1:
            raise ValueError(f"envs_per_member must be >= 1, got {envs_per_member}")
        steps = int(round(seconds / env.dt))
        if steps < 1:
            raise ValueError(f"seconds must cover at least one control step ({env.dt} s)")
        self.env, self.controller = env, controller
        self.popsize, self.envs, self.steps, self.sigma = popsize, envs_per_member, steps, sigma
        flat, self.unravel = ravel_pytree(controller.init())
        self.dim = flat.shape[0]
        self.tx = optax.adam(lr)
        P, E = popsize, envs_per_member
        step = jax.vmap(env.step)
        reset = jax.vmap(env.reset)
        act = jax.vmap(lambda p, o: controller.policy(p, None, o))  # over members

        def fitness(thetas, key):
            """(score (P, E), broken (P, E)) of every member's envs: the standing time
            (s), plus TIE_BREAK x the mean reward per step; 0 for a broken episode."""
            params = jax.vmap(self.unravel)(thetas)
            s = reset(jax.random.split(key, P * E))
            zero = jnp.zeros(P * E)

            def body(c, _):
                s, done, standing, ret, broken = c
                u = act(params, s.obs.reshape(P, E, -1)).reshape(P * E, -1)
                s = step(s, u)
                newly = (s.done > 0.5) & ~done
                bad = (s.info["nonfinite"] + s.info["implausible"]) > 0
                standing = jnp.where(newly, s.metrics["standing_time"], standing)
                ret = jnp.where(done, ret, s.metrics["episode_return"])
                broken = jnp.where(newly, bad, broken)
                return (s, done | newly, standing, ret, broken), None

            init = (s, zero > 0, zero, zero, zero > 0)
            (s, done, standing, ret, broken), _ = jax.lax.scan(body, init, None, length=self.steps)
            standing = jnp.where(done, standing, self.steps * env.dt)
            # Ties (every env of two members standing to the horizon) are broken by the
            # paper's reward per step (in [-1, 2]): worth at most 2 ms of standing.
            score = standing + TIE_BREAK * ret / (standing / env.dt)
            score = jnp.where(broken, 0.0, score)
            return score.reshape(P, E), broken.reshape(P, E)

        def generation(state):
            key, k_eps, k_env = jax.random.split(state.key, 3)
            eps = jax.random.normal(k_eps, (P // 2, self.dim))
            eps = jnp.concatenate([eps, -eps])
            standing, broken = fitness(state.theta + sigma * eps, k_env)
            f = jnp.mean(standing, axis=1)
            ranks = jnp.argsort(jnp.argsort(f)).astype(jnp.float32) / (P - 1) - 0.5
            grad = -(ranks @ eps) / (P * sigma)  # of -fitness: optax minimises
            upd, opt = self.tx.update(grad, state.opt, state.theta)
            theta = state.theta + upd
            stats = dict(fitness_mean=jnp.mean(f), fitness_max=jnp.max(f),
                         fitness_min=jnp.min(f), broken=jnp.sum(broken.astype(jnp.int32)),
                         theta_norm=jnp.linalg.norm(theta))
            return ESState(theta, opt, key, state.generation + 1), stats

        self.fitness = jax.jit(fitness)
        self.generation = jax.jit(generation, donate_argnums=0)

    def init(self, key, params=None):
        import jax.numpy as jnp
        from jax.flatten_util import ravel_pytree

        theta = ravel_pytree(params if params is not None else self.controller.init())[0]
        return ESState(theta, self.tx.init(theta), key, jnp.zeros((), jnp.int32))

    def params(self, state):
        return self.unravel(state.theta)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.es", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--popsize", type=int, default=48, help="members per generation (even)")
    ap.add_argument("--envs-per-member", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=2.5, help="episode length per evaluation")
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--sigma", type=float, default=0.05, help="perturbation scale")
    ap.add_argument("--lr", type=float, default=0.02, help="Adam step size")
    ap.add_argument("--drop", type=float, nargs=2, default=[0.0, 0.04], metavar=("LO", "HI"),
                    help="drop heights (m), uniform (default 0 0.04, the training range)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/es"))
    ap.add_argument("--resume", action="store_true", help="continue from checkpoints/latest")
    ap.add_argument("--checkpoint-every", type=int, default=5, metavar="GENERATIONS")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    import jax

    from mjx_posture import checkpoint as ck
    from mjx_posture import learner_state as ls
    from mjx_posture.controllers import LinearFeedback
    from mjx_posture.env import make_env

    lo, hi = args.drop
    if not 0 <= lo <= hi:
        raise SystemExit(f"--drop {lo} {hi}: need 0 <= LO <= HI")
    env = make_env(drop_height={"uniform": [lo, hi]}, time_limit=args.seconds + 1.0)
    ctrl = LinearFeedback(LinearFeedback.standing_reference(env))
    try:
        es = OpenES(env, ctrl, args.popsize, args.envs_per_member, args.seconds, args.sigma, args.lr)
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    state = es.init(jax.random.PRNGKey(args.seed))
    csv_path = out / "es.csv"
    if args.resume:
        try:
            tree, meta = ck.load(out, "latest")
            state = jax.device_put(ls.from_named(tree, state))
        except (ck.CheckpointError, ls.LayoutError) as e:
            raise SystemExit(f"--resume: {e}") from None
        done = int(state.generation)
        rows = list(csv.DictReader(csv_path.open())) if csv_path.is_file() else []
        _write_csv(csv_path, [r for r in rows if int(r["generation"]) <= done])
    else:
        if (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir()):
            raise SystemExit(f"{out} already holds an ES run; use --resume or another --out")
        _write_csv(csv_path, [])
    n_env_steps = args.popsize * args.envs_per_member * es.steps
    print(f"OpenES: {es.dim} parameters, {args.popsize} members x {args.envs_per_member} envs, "
          f"{es.steps} steps", file=sys.stderr)
    while int(state.generation) < args.generations:
        t0 = time.perf_counter()
        state, stats = es.generation(state)
        stats = jax.device_get(stats)
        wall = time.perf_counter() - t0
        g = int(state.generation)
        row = dict(generation=g, wall_s=round(wall, 3), env_steps_per_s=round(n_env_steps / wall, 1),
                   **{k: float(v) for k, v in stats.items()})
        row["broken"] = int(stats["broken"])
        with csv_path.open("a", newline="") as f:
            csv.DictWriter(f, CSV_FIELDS).writerow(row)
        print(f"gen {g}: fitness mean {row['fitness_mean']:.3f} s, max {row['fitness_max']:.3f} s, "
              f"broken {row['broken']}, {wall:.1f} s", file=sys.stderr, flush=True)
        if row["broken"]:
            print(f"WARNING: generation {g}: {row['broken']} episodes ended in a broken state "
                  "(scored 0, counted in es.csv)", file=sys.stderr)
        _save_controller(out / "controller.npz", es.params(state), ctrl, g)
        if g % args.checkpoint_every == 0 or g == args.generations:
            ck.save(out, "latest", ls.to_named(state), dict(generation=g), step=g)
    return 0


def _write_csv(path: Path, rows):
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def _save_controller(path: Path, params, ctrl, generation: int):
    """The mean controller, written atomically: W, b, the feature reference."""
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    np.savez(tmp, W=np.asarray(params["W"]), b=np.asarray(params["b"]),
             reference=np.asarray(ctrl.reference), index=ctrl.index, generation=generation)
    os.replace(tmp, path)


if __name__ == "__main__":
    raise SystemExit(main())
