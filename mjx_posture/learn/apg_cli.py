"""The command line of :mod:`mjx_posture.learn.apg`: ``python -m mjx_posture.apg``.

Runs :class:`~mjx_posture.learn.apg.SHAC` for ``--seeds`` seeds in one program, logs
``apg.csv``, writes the policy checkpoints ``apg`` and ``apg_best`` and the resumable
``latest``; see :mod:`mjx_posture.learn.apg` for the method and the outputs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from mjx_posture.learn.apg import SHAC, APGConfig
from mjx_posture.learn import apg as _apg

CSV_FIELDS = ("iteration", "seed", "env_steps", "episodes", "standing_time_mean",
              "episode_return_mean", "falls", "truncations", "broken", "skipped", "actor_loss",
              "grad_norm", "state_grad_median", "state_grad_max", "state_grad_clipped",
              "value_loss", "value_mean", "target_mean", "reward_mean", "wall_s",
              "env_steps_per_s")


def parse_args(argv=None):
    d = APGConfig()
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.apg", description=_apg.__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="baseline",
                    help="TrainConfig whose actor networks and env are used (built-in name or YAML path)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override of that config, e.g. env.obs_noise=0.02 or env.drop_height={uniform: [0, 0.1]}")
    ap.add_argument("--actor", default=None, metavar="SOURCE",
                    help="start from this policy (pretrained[:NAME] or RUN_DIR:NAME, its first seed) "
                         "instead of a fresh actor; its networks must match --config's")
    ap.add_argument("--envs", type=int, default=d.envs)
    ap.add_argument("--horizon", type=int, default=d.horizon, help="control steps per window")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--gamma", type=float, default=d.gamma)
    ap.add_argument("--lam", type=float, default=d.lam)
    ap.add_argument("--actor-lr", type=float, default=d.actor_lr)
    ap.add_argument("--value-lr", type=float, default=d.value_lr)
    ap.add_argument("--betas", type=float, nargs=2, default=list(d.betas), metavar=("B1", "B2"),
                    help="Adam's betas for the actor and V (SHAC's humanoids: 0.7 0.95)")
    ap.add_argument("--grad-clip", type=float, default=d.grad_clip)
    ap.add_argument("--value-iters", type=int, default=d.value_iters)
    ap.add_argument("--value-batches", type=int, default=d.value_batches)
    ap.add_argument("--target-alpha", type=float, default=d.target_alpha)
    ap.add_argument("--state-grad-clip", type=float, default=d.state_grad_clip, metavar="NORM",
                    help="bound each env's state cotangent per control step at this norm, so one "
                         "touchdown cannot dominate a window's gradient (0: off)")
    ap.add_argument("--value-warmup", type=int, default=d.value_warmup, metavar="WINDOWS",
                    help="first windows in which only V learns and the actor waits (a warm start)")
    ap.add_argument("--no-bootstrap", action="store_true",
                    help="leave V out of the actor's loss (plain truncated APG; V is still fitted and logged)")
    ap.add_argument("--freeze-norm", action="store_true",
                    help="keep the observation normaliser as it starts (--actor's, or the warm-up's)")
    ap.add_argument("--no-remat", action="store_true",
                    help="keep every physics step's intermediates for the backward pass "
                         "(faster, much more memory)")
    ap.add_argument("--seed", type=int, default=0, help="the first seed")
    ap.add_argument("--seeds", type=int, default=1, help="independent learners in one program")
    ap.add_argument("--out", type=Path, default=Path("runs/apg"))
    ap.add_argument("--resume", action="store_true", help="continue from checkpoints/latest")
    ap.add_argument("--checkpoint-every", type=int, default=25, metavar="ITERATIONS")
    ap.add_argument("--budget-s", type=float, default=None, metavar="SECONDS",
                    help="stop (checkpointed, resumable) after the iteration that passes this wall time")
    return ap.parse_args(argv)


def learner_config(args) -> APGConfig:
    """The command line's learner settings."""
    return APGConfig(envs=args.envs, horizon=args.horizon, gamma=args.gamma, lam=args.lam,
                     actor_lr=args.actor_lr, value_lr=args.value_lr, grad_clip=args.grad_clip,
                     value_iters=args.value_iters, value_batches=args.value_batches,
                     target_alpha=args.target_alpha, remat=not args.no_remat,
                     state_grad_clip=args.state_grad_clip, betas=tuple(args.betas),
                     update_norm=not args.freeze_norm, value_warmup=args.value_warmup,
                     bootstrap=not args.no_bootstrap)


POLICY_CHECKPOINT = "apg"
BEST_CHECKPOINT = "apg_best"


class BestTracker:
    """Each seed's best actor so far, judged at every checkpoint by the mean standing time
    of the training episodes that ended since the one before (episode-weighted); kept as
    the policy checkpoint :data:`BEST_CHECKPOINT` (row i: seed i's best)."""

    def __init__(self, n: int):
        self.n = n
        self.score = [float("-inf")] * n
        self.iteration = [0] * n
        self.tree = None
        self._sum = [0.0] * n
        self._count = [0] * n

    def add(self, rows):
        for i, r in enumerate(rows):
            self._sum[i] += r["standing_time_mean"] * r["episodes"]
            self._count[i] += r["episodes"]

    def update(self, now, it: int):
        """Judge the interval just ended; ``now`` is the checkpoint's policy tree
        (:func:`mjx_posture.learn.checkpoint.policy_tree`, a row per seed)."""
        import jax
        import numpy as np

        for i in range(self.n):
            if self._count[i] and self._sum[i] / self._count[i] > self.score[i]:
                if self.tree is None:
                    self.tree = jax.tree_util.tree_map(np.array, now)
                jax.tree_util.tree_map(lambda b, x: b.__setitem__(i, x[i]), self.tree, now)
                self.score[i], self.iteration[i] = self._sum[i] / self._count[i], it
        self._sum, self._count = [0.0] * self.n, [0] * self.n

    def meta(self, seeds):
        return dict(seeds=list(seeds), standing_time=self.score, iteration=self.iteration,
                    judged_by="mean standing of the training episodes ended since the previous checkpoint")

    def restore(self, tree, meta):
        import jax
        import numpy as np

        self.tree = jax.tree_util.tree_map(np.array, tree)
        self.score = [float(x) for x in meta["standing_time"]]
        self.iteration = [int(x) for x in meta["iteration"]]


def main(argv=None):
    args = parse_args(argv)
    import jax
    import numpy as np

    from mjx_posture import config as cfgmod
    from mjx_posture.csvlog import CsvLog, per_seed
    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.learn import learner_state as ls
    from mjx_posture.sim.env import make_env

    if args.seeds < 1:
        raise SystemExit(f"--seeds must be >= 1, got {args.seeds}")
    cfg = learner_config(args)
    try:
        cfg.validate()
        train_cfg = cfgmod.load(args.config, args.overrides)
        env = make_env(train_cfg.env, auto_reset=True)
        agent = ck.make_agent(train_cfg)
        actor = norm = None
        if args.actor:
            actors, norms = ck.load_policy_params(args.actor)
            first = lambda t: jax.tree_util.tree_map(lambda x: jax.numpy.asarray(np.asarray(x)[0]), t)  # noqa: E731
            actor, norm = first(actors), first(norms)
            fresh = jax.eval_shape(lambda k: agent.init(k).actor, jax.random.PRNGKey(0))
            if jax.tree_util.tree_structure(fresh) != jax.tree_util.tree_structure(actor) or any(
                    np.shape(a) != np.shape(b) for a, b in zip(jax.tree_util.tree_leaves(fresh),
                                                               jax.tree_util.tree_leaves(actor))):
                raise ValueError(f"--actor {args.actor}: its networks differ from --config "
                                 f"{args.config}'s (network sizes)")
        learner = SHAC(env, agent, cfg)
    except (ValueError, FileNotFoundError) as e:  # ConfigError, CheckpointError among them
        raise SystemExit(f"error: {e}") from None
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    seeds = [args.seed + i for i in range(args.seeds)]
    if args.resume:
        _same_settings(out, cfg, args)
    state = learner.init_seeds(seeds, actor, norm)
    log = CsvLog(out / "apg.csv", CSV_FIELDS)
    if args.resume:
        try:
            tree, meta = ck.load(out, "latest")
            if meta.get("seeds") != args.seeds:
                raise SystemExit(f"--resume: {out} holds {meta.get('seeds')} seed(s); got --seeds {args.seeds}")
            state = jax.device_put(ls.from_named(tree, state))
        except (ck.CheckpointError, ls.LayoutError) as e:
            raise SystemExit(f"--resume: {e}") from None
        done = int(state.iteration[0])
        log.start(resume=True, keep=lambda r: int(r["iteration"]) <= done)
    else:
        if (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir()):
            raise SystemExit(f"{out} already holds a run; use --resume or another --out")
        log.start()
    settings = dict({k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                    apg=dataclasses.asdict(cfg))
    (out / "apg.json").write_text(json.dumps(settings, indent=1))
    cfgmod.dump(cfgmod.replace(train_cfg, num_seeds=args.seeds, seed=args.seed, sweep=()),
                out / "config.yaml")
    print(f"SHAC: {args.seeds} seed(s) x {cfg.envs} envs, windows of {cfg.horizon} steps, "
          f"actor of {sum(np.size(x) for x in jax.tree_util.tree_leaves(state.actor)) // args.seeds} "
          "parameters", file=sys.stderr)
    started = time.perf_counter()

    best = BestTracker(len(seeds))
    if args.resume and BEST_CHECKPOINT in ck.available(out):
        best.restore(*ck.load(out, BEST_CHECKPOINT))

    def save(it):
        policy = ck.policy_tree(state.actor, state.norm)
        best.update(policy, it)
        ck.save(out, POLICY_CHECKPOINT, policy, dict(iteration=it, seeds=seeds), step=it)
        if best.tree is not None:
            ck.save(out, BEST_CHECKPOINT, best.tree, best.meta(seeds), step=it)
        ck.save(out, "latest", ls.to_named(state), dict(iteration=it, seeds=args.seeds), step=it)

    while int(state.iteration[0]) < args.iterations:
        t0 = time.perf_counter()
        state, stats = learner.iterations(state)
        stats = jax.device_get(stats)
        wall = time.perf_counter() - t0
        it = int(state.iteration[0])
        steps = np.asarray(jax.device_get(state.env_steps))
        skipped = np.asarray(jax.device_get(state.skipped))
        rows = []
        for i, seed in enumerate(seeds):
            row = dict(iteration=it, seed=seed, env_steps=int(steps[i]), skipped=int(skipped[i]),
                       wall_s=round(wall, 3), env_steps_per_s=round(cfg.envs * cfg.horizon * len(seeds) / wall, 1),
                       **{k: float(v[i]) for k, v in stats.items()})
            for k in ("episodes", "falls", "truncations", "broken"):
                row[k] = int(row[k])
            rows.append(row)
        log.append(rows)
        best.add(rows)
        print(f"it {it}: standing {per_seed(rows, 'standing_time_mean', '{:.2f}')} s "
              f"({per_seed(rows, 'episodes', '{}')} episodes), loss {per_seed(rows, 'actor_loss')}, "
              f"|g| {per_seed(rows, 'grad_norm', '{:.3g}')}, V {per_seed(rows, 'value_mean', '{:.1f}')}, "
              f"broken {per_seed(rows, 'broken', '{}')}, {wall:.1f} s", file=sys.stderr, flush=True)
        if any(r["broken"] for r in rows):
            print(f"WARNING: iteration {it}: broken physics (no actor update where it happened; "
                  "counted in apg.csv)", file=sys.stderr)
        out_of_time = args.budget_s is not None and time.perf_counter() - started >= args.budget_s
        if it % args.checkpoint_every == 0 or it == args.iterations or out_of_time:
            save(it)
        if out_of_time:
            print(f"--budget-s {args.budget_s:g} reached after iteration {it}; continue with --resume",
                  file=sys.stderr)
            break
    return 0


def _same_settings(out: Path, cfg, args) -> None:
    """Refuse a resume whose learner settings, config or overrides differ from the run's
    own (``apg.json``): it would silently train another learner from the same state."""
    path = out / "apg.json"
    if not path.is_file():
        raise SystemExit(f"--resume: {out} holds no APG run (no apg.json)")
    before = json.loads(path.read_text())
    now = dict(json.loads(json.dumps(dataclasses.asdict(cfg))), config=args.config,
               overrides=list(args.overrides), actor=args.actor, seed=args.seed)
    was = dict(before.get("apg", {}), **{k: before.get(k) for k in ("config", "overrides", "actor", "seed")})
    differ = [f"{k} {was[k]!r} (now {now[k]!r})" for k in now if k in was and was[k] != now[k]]
    if differ:
        raise SystemExit(f"--resume: {out} was trained with other settings: {', '.join(differ)}; "
                         "give the run's own (apg.json)")


if __name__ == "__main__":
    raise SystemExit(main())
