"""Train multi-policy DDPG agents: ``python -m mjx_posture.train``.

    python -m mjx_posture.train [--config configs/X.yaml] [--out runs/NAME]
                                [--set key=value ...] [--seeds N] [--resume]
                                [--sweep ddpg.KEY=V1,V2,... ...]

One compiled program does the training: a ``lax.scan`` over ``chunk_steps`` iterations,
each (1) acting in ``num_envs`` environments with exploration noise, (2) stepping them
(auto-reset), (3) writing the transitions to the device replay buffer and (4) doing
``updates_per_step`` masked DDPG updates; ``num_seeds`` agents run side by side under
``vmap``, times the variants of a ``--sweep`` grid (:mod:`mjx_posture.sweep`: agent ``i``
is variant ``i // num_seeds``, seed ``i % num_seeds``; metrics.csv's ``seed`` column is
the agent, ``variant`` its values). Each chunk ends with the stage machine, on the
device: a stage whose budget is spent ends and the next begins, from its ``init_from``.
The host syncs only between chunks: progress bar, ``metrics.csv``, checkpoints.

Counting with many envs: an *env step* is one 0.01 s step of one environment, so an
iteration adds ``num_envs`` env steps; an *episode* is one finished episode of any env
(a fall or the time limit). Stage budgets (``episodes``, optional ``env_steps``) are
per seed and checked at the end of each chunk: a stage ends at the end of the first
chunk in which its budget is spent.

Checkpoints (``<out>/checkpoints/<name>/``, orbax, leading seed axis): the paper's
selection rules are evaluated at every episode end inside the compiled loop, which
keeps a device copy of the actor at each best point: ``best_reward`` (best single
episode return), ``best_mean10`` / ``best_median10`` (best mean / median of the last 10
episodes) in a ``stage1``-rule stage; ``<stage>_best_reward`` in a ``reward``-rule
stage; ``stage_<name>_end`` when a stage ends; ``latest`` (everything, for
``--resume``) every ``checkpoint_every`` chunks and at the end.

The code: :mod:`mjx_posture.learn.learner` (the compiled chunk), :mod:`mjx_posture.learn.trainer`
(the host loop), this module (the command line).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjx_posture.learn.learner import build, carry_shardings, make_mesh  # noqa: F401  (public names)
from mjx_posture.learn.trainer import METRIC_FIELDS, TIMING_FIELDS, Trainer  # noqa: F401

def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="python -m mjx_posture.train", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path,
                    help="YAML TrainConfig, or the name of a shipped one (smoke, iterative, "
                         "iterative_refined, baseline, baseline_refined, gpu_*; configs/NAME.yaml "
                         "works from any directory; default: the CPU-friendly smoke config); "
                         "keys missing from the file take the defaults of mjx_posture/config.py")
    ap.add_argument("--out", type=Path, help="run directory (default: runs/<config name>)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a config value, e.g. --set ddpg.batch_size=256 "
                         "--set env.obs_noise='{uniform: [0, 0.05]}' --set stages.0.episodes=10")
    ap.add_argument("--seeds", type=int, help="train N independent agents in one program")
    ap.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="train every combination of these DDPG values side by side in the same "
                         "program, --seeds each, e.g. --sweep ddpg.actor_lr=1e-4,3e-4 --sweep "
                         "ddpg.noise_sigma=0.04,0.1 (8 agents with --seeds 2); replaces the "
                         "config's sweep for that key. Sweepable: learning rates, gamma, tau, "
                         "noise_sigma, ou_theta, target_noise(_clip), reward_scale, "
                         "bc_weight, anchor_weight, warmup_steps, policy_delay, n_step")
    ap.add_argument("--devices", type=int,
                    help="spread envs, replay and gradient batches over N devices (default: all "
                         "local accelerators that divide num_envs and batch_size; on a CPU, 1; "
                         "--devices 2 on a 2-core CPU runs one device per core)")
    ap.add_argument("--resume", action="store_true", help="continue a killed run from checkpoints/latest")
    ap.add_argument("--checkpoint-every", type=int, default=10, metavar="CHUNKS",
                    help="write checkpoints/latest every this many chunks (default 10)")
    ap.add_argument("--budget-s", type=float, metavar="SECONDS",
                    help="stop after the chunk that passes this wall time (compile excluded), "
                         "with checkpoints/latest written; --resume continues. For "
                         "time-limited machines")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--no-compile-cache", action="store_true",
                    help="do not use the persistent XLA compilation cache (~/.cache/mjx_posture)")
    ap.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    return ap.parse_args(argv)


def resolve_config(args):
    from mjx_posture import config as cfgmod

    if args.resume and args.out is not None and (args.out / "config.yaml").is_file() and args.config is None:
        cfg = cfgmod.load(args.out / "config.yaml", args.overrides)
    else:
        cfg = cfgmod.load(args.config or default_config_path(), args.overrides)
    if args.seeds is not None:
        cfg = cfgmod.replace(cfg, num_seeds=args.seeds)
    if args.sweep:
        from mjx_posture import sweep as sw

        given = dict(sw.parse_cli(args.sweep))
        merged = [(k, given.pop(k) if k in given else list(v)) for k, v in cfg.sweep]
        cfg = cfgmod.replace(cfg, sweep=merged + list(given.items()))
    return cfg


def default_config_path() -> Path:
    from mjx_posture import config as cfgmod

    path = cfgmod.BUILTIN_CONFIGS / "smoke.yaml"
    if path.is_file():
        return path
    raise SystemExit(f"no --config given and the built-in {path} is missing")


def setup_jax(cfg, compile_cache: bool):
    """Process-wide JAX settings, done only in the entry point."""
    import jax

    jax.config.update("jax_default_matmul_precision", cfg.matmul_precision)
    if compile_cache:
        from mjx_posture.devices import enable_compile_cache

        enable_compile_cache()


def main(argv=None):
    args = parse_args(argv)
    from mjx_posture.devices import setup_host_devices

    setup_host_devices(args.devices)
    from mjx_posture.config import ConfigError

    try:
        cfg = resolve_config(args)
    except ConfigError as e:
        raise SystemExit(f"config error: {e}") from None
    if args.print_config:
        import yaml

        from mjx_posture import config as cfgmod

        print(yaml.safe_dump(cfgmod.to_dict(cfg), sort_keys=False))
        return 0
    out = args.out or Path("runs") / cfg.name
    if args.resume and not (out / "checkpoints" / "latest").is_dir():
        raise SystemExit(f"--resume: no checkpoints/latest in {out}")
    if not args.resume and (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir()):
        raise SystemExit(f"{out} already holds a run; use --resume to continue it or another --out")
    setup_jax(cfg, not args.no_compile_cache)
    try:
        trainer = Trainer(cfg, out, progress=not args.no_progress, devices=args.devices)
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    if not args.no_progress:
        import jax

        n_var = trainer.num_agents // cfg.num_seeds
        print(f"{cfg.num_seeds} seed(s){f' x {n_var} variants' if n_var > 1 else ''} x "
              f"{cfg.num_envs} envs on {trainer.num_devices} "
              f"{jax.devices()[0].platform} device(s)", file=sys.stderr)
    trainer.run(resume=args.resume, checkpoint_every=args.checkpoint_every, budget_s=args.budget_s)
    from mjx_posture.learn.checkpoint import available

    print(f"done: {out} (checkpoints: {', '.join(available(out))})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
