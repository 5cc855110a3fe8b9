"""The paper's evaluation: standing duration after a drop, under noise and on inclines.

    python -m mjx_posture.evaluate --run runs/NAME [--checkpoint best_median10]
        [--protocol all|drop|noise|incline|oblique] [--horizon 600] --out DIR
    python -m mjx_posture.evaluate --compare runs/A runs/B[:CHECKPOINT] ... --out DIR
    python -m mjx_posture.evaluate --pretrained [NAME] ... --out DIR
    python -m mjx_posture.evaluate --passive ... --out DIR
    python -m mjx_posture.evaluate --pool A/results.json B/results.json [--name NAME] --out DIR
    python -m mjx_posture.evaluate ... --out DIR --resume   # a killed evaluation goes on

A run is a training run (``mjx_posture.train``), an ES run (``mjx_posture.learn.es``: its
``controller.npz``) or a Brax PPO run (``mjx_posture.learn.ppo``: its deterministic policy);
``--checkpoint`` applies to training runs only. ``--pretrained`` evaluates an agent shipped
inside the package (:mod:`mjx_posture.eval.pretrained`), with no run or training needed;
``--passive``, the reference: the body with every excitation 0 (no controller).
``--pool`` runs nothing: it takes earlier evaluations of one recipe's training seeds, each
its own run (Brax's PPO trains one seed per program), on the same tests, and summarises
them over seeds like one multi-seed run (:mod:`mjx_posture.eval.pool`).

Standing duration: seconds until the episode first ends by a fall (pelvis below 0.6 m,
or rolled beyond the env's ``termination_roll_deg``; exact to the 0.01 s control step),
or the horizon if it never does. A test that ends in a non-finite or physically
implausible state is *broken*: it never counts as standing time, is counted per
condition (``nonfinite``, ``implausible``), and makes ``--strict`` exit with status 3. Every test runs over the paper's
five test seeds {10638, 12190, 12944, 13734, 14798}; a seed fixes the random draws of its
tests (drop heights within a bin, inclinations, noise). Each finished block is kept in
``DIR/.blocks`` until ``results.json`` is written, and ``--resume`` reads those back
(:mod:`mjx_posture.eval.block_cache`).

Protocols (``n`` = ``--per-condition`` draws per condition and seed):

* ``drop``: flat ground; drop heights in each 1 cm bin from 0 to 10 cm (Fig. 4a);
* ``noise``: 6 cm drop; Gaussian perception noise sigma in {0, 0.01, ..., 0.64} on every
  observation (Fig. 3), and the same sigmas as actuation noise on the excitations;
* ``incline``: forward or lateral inclination theta ~ N(mu, 2.5 deg) clipped to +-10 deg,
  mu in {-2.5, 0, 2.5} deg; drop 0-4 cm plus the paper's sin(theta)/2 offset (Fig. 4b, c);
* ``oblique``: forward and lateral inclination both U(-2.5, 2.5) deg; drop 0-4 cm.

Long horizons are cheap: envs run in fixed-size blocks inside a ``while_loop`` that stops
as soon as every env of the block has fallen (or at the horizon). Each test's random
key is a function of the test itself, never of its place in a batch. On CPU the
default block is 1: XLA's CPU vector code rounds a few ULP differently depending on
which envs share a SIMD register, and a falling body can turn that into a one-step
(0.01 s) difference in roughly one test in ten; with one test per block the result is
exactly independent of how many tests run. ``--block N`` trades that for speed.
Every training seed of a run sees the same blocks, tests and keys. ``--batch-seeds on``
runs all the seeds of a block in one compiled call (the seed axis vmapped over the
parameters), which on a GPU costs about what one seed does, since a block's control step
there is latency-bound; ``off`` runs one seed after the other. The default, ``auto``, is on
a GPU only: a CPU's time grows with the envs anyway, and a batch of another shape is not
guaranteed to round like one seed at a time, so CPU results stay exactly as they were.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

# The library half (the tests, the Evaluator, the summaries) is mjx_posture.eval.trials; all of
# its names stay importable from here too (mjx_posture.eval.evaluate.Evaluator, ...).
# Where an agent comes from (a run of any kind, a shipped file, the passive body):
# mjx_posture.eval.agents, its names importable from here too.
from mjx_posture.eval.agents import (  # noqa: F401  (describe_agents, is_*_run: re-exported)
    PASSIVE, agent_variants, agents_from, describe_agents, is_controller_run, is_ppo_run,
    is_training_run, load_agent)
from mjx_posture.eval.trials import (  # noqa: F401  (INCLINE_MEANS, NOISE_SIGMAS, TrialSet, trial_key: re-exported)
    INCLINE_MEANS, NOISE_SIGMAS, PAPER_TEST_SEEDS, PROTOCOLS, Evaluator, TrialSet,
    broken_counts, build_trials, default_block, markdown, over_seeds, record_episode, summarise,
    trial_key)


# ---------------------------------------------------------------------------- CLI
BATCH_SEEDS = ("auto", "on", "off")  # --batch-seeds, see the module docstring


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.evaluate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--run", type=Path, help="a training, ES or PPO run directory")
    g.add_argument("--compare", nargs="+", metavar="RUN[:CHECKPOINT]",
                   help="several agents side by side: runs, each optionally with its own "
                        "checkpoint (runs/it:best_median10 runs/it:refine_best_reward)")
    g.add_argument("--pretrained", nargs="?", const="clone_es", metavar="NAME",
                   help="an agent shipped in the package (default clone_es; python -m "
                        "mjx_posture.eval.pretrained --list)")
    g.add_argument("--passive", action="store_true",
                   help="the passive body (every excitation 0): the reference row")
    g.add_argument("--pool", nargs="+", type=Path, metavar="RESULTS_JSON",
                   help="pool earlier evaluations of one recipe's training seeds, on the same "
                        "tests, into one run's over-seeds summary (nothing is run)")
    ap.add_argument("--name", default=None, help="with --pool only: the pooled run's name (default pooled)")
    ap.add_argument("--checkpoint", default="best_median10", help="checkpoint name (default best_median10)")
    ap.add_argument("--protocol", default="all", help=f"all or one of: {', '.join(PROTOCOLS)} (comma-separated ok)")
    ap.add_argument("--horizon", type=float, default=600.0, help="seconds per test (default 600)")
    ap.add_argument("--per-condition", type=int, default=4, help="draws per condition and test seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(PAPER_TEST_SEEDS), help="test seeds")
    ap.add_argument("--block", type=int, default=0,
                    help="envs per compiled block (default: 512 on GPU, 1 on CPU, see above)")
    ap.add_argument("--devices", type=int, default=0,
                    help="split each block over N devices (default: all GPUs; 1 on CPU)")
    ap.add_argument("--batch-seeds", choices=BATCH_SEEDS, default="auto",
                    help="evaluate a run's training seeds in one compiled batch per block "
                         "(default auto: on a GPU only, see above)")
    ap.add_argument("--episode-seconds", type=float, default=20.0,
                    help="length of each agent's recorded example episode (figures, export; "
                         "default 20); 0 records none (on a GPU: one compile and episode less)")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--resume", action="store_true",
                    help="reuse the test blocks that an earlier, killed evaluate with the same "
                         "--out finished (DIR/.blocks; same agent, tests and code), and run the rest")
    ap.add_argument("--no-compile-cache", action="store_true",
                    help="do not use the persistent XLA compilation cache (~/.cache/mjx_posture)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--strict", action="store_true",
                    help="exit with status 3 if any test ended in a non-finite or implausible state")
    args = ap.parse_args(argv)
    if args.name is not None and not args.pool:
        ap.error("--name names a --pool result; a --run, --compare or --pretrained agent is "
                 "named after its run directory or checkpoint")
    if not args.episode_seconds >= 0:
        ap.error(f"--episode-seconds {args.episode_seconds:g}: must be >= 0 (0: no example episode)")
    return args


def protocols_from(arg: str):
    if arg == "all":
        return list(PROTOCOLS)
    names = [p.strip() for p in arg.split(",") if p.strip()]
    bad = [p for p in names if p not in PROTOCOLS]
    if bad or not names:
        raise SystemExit(f"--protocol {arg!r}: unknown {bad or arg}; allowed: all, {', '.join(PROTOCOLS)}")
    return names


def batch_seeds(option: str, platform: str) -> bool:
    """Whether ``--batch-seeds option`` batches a run's seeds on a ``platform`` backend:
    ``auto`` does on a GPU only, so CPU results stay those of one seed at a time."""
    if option not in BATCH_SEEDS:
        raise ValueError(f"--batch-seeds {option!r}: expected auto, on or off")
    return platform == "gpu" if option == "auto" else option == "on"


def evaluate_run(run: Path, checkpoint: str, protocols, args, label_prefix: str, cache=None):
    """Evaluate every training seed of a run; returns {label: result} and episodes.
    ``cache`` (an :class:`~mjx_posture.eval.block_cache.BlockCache`) keeps finished blocks."""
    import jax
    import jax.numpy as jnp

    from mjx_posture.sim.env import make_env
    from mjx_posture.sim.scenario import Scenario

    agent, actors, norm, env_cfg, train_seed, meta = load_agent(run, checkpoint)
    env = make_env(env_cfg, time_limit=args.horizon)
    devices = args.devices or (len(jax.devices()) if jax.devices()[0].platform == "gpu" else 1)
    # On a CPU one test per block, or one per device when the tests are split.
    block = args.block or (default_block() if devices == 1 else max(default_block(), devices))
    try:
        ev = Evaluator(env, agent, args.horizon, block=block, devices=devices, cache=cache)
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    tests = build_trials(protocols, args.per_condition, tuple(args.seeds))
    n_seeds = jax.tree_util.tree_leaves(actors)[0].shape[0]
    agents = describe_agents(meta, n_seeds)
    variants = agent_variants(meta, n_seeds)
    values = meta.get("value")  # best_* checkpoints: -inf for a seed that recorded none
    seeds = []
    for s in range(n_seeds):
        if values is not None and not np.isfinite(values[s]):
            print(f"{run}: seed {s} has no {checkpoint!r} point; skipped", file=sys.stderr)
        else:
            seeds.append(s)
    labels = {s: label_prefix if n_seeds == 1 else f"{label_prefix}#{s}" for s in seeds}
    # A lone seed gains nothing from the batch and would compile a second program.
    batched = len(seeds) > 1 and batch_seeds(args.batch_seeds, jax.devices()[0].platform)

    def started(s):
        print(f"{labels[s]}: {len(tests)} tests ({', '.join(protocols)}), horizon {args.horizon:g} s ...",
              file=sys.stderr, flush=True)

    times = {}  # seed -> (standing, broken, wall s, blocks read back from the cache)
    hits = lambda: 0 if cache is None else cache.hits  # noqa: E731
    if batched:
        for s in seeds:
            started(s)
        t0, h0 = time.perf_counter(), hits()
        st, broken = ev.standing_times_seeds(jax.tree_util.tree_map(lambda x: x[seeds], actors),
                                             jax.tree_util.tree_map(lambda x: x[seeds], norm), tests)
        wall = (time.perf_counter() - t0) / len(seeds)  # each seed's share of the batch
        times = {s: (st[i], broken[i], wall, hits() - h0) for i, s in enumerate(seeds)}
    out, episodes = {}, {}
    for s in seeds:
        actor = jax.tree_util.tree_map(lambda x: jnp.asarray(x[s]), actors)
        nrm = jax.tree_util.tree_map(lambda x: jnp.asarray(x[s]), norm)
        label = labels[s]
        if not batched:
            started(s)
            t0, h0 = time.perf_counter(), hits()
            st, broken = ev.standing_times(actor, nrm, tests)
            times[s] = (st, broken, time.perf_counter() - t0, hits() - h0)
        st, broken, wall, resumed = times[s]
        ok = broken == 0
        mean = f"{st[ok].mean():.2f} s" if ok.any() else "-"
        print(f"{label}: mean standing {mean} over {ok.sum()} tests; broken: "
              f"{np.sum(broken == 1)} non-finite, {np.sum(broken == 2)} implausible ({wall:.0f} s"
              + (f"; {resumed} blocks read back from {cache.folder}" if resumed else "") + ")",
              file=sys.stderr, flush=True)
        out[label] = dict(protocols=summarise(tests, st, broken),
                          meta=dict(run=str(run), checkpoint=meta.get("checkpoint", checkpoint),
                                    train_seed=meta.get("train_seeds", [train_seed] * n_seeds)[s],
                                    seed_index=s, n_seeds=n_seeds, agent=agents[s],
                                    variant=variants[s],
                                    n_tests=len(tests), wall_s=wall,
                                    device=jax.devices()[0].device_kind, horizon=args.horizon,
                                    **({"batched_seeds": len(seeds)} if batched else {}),
                                    **({"resumed_blocks": resumed} if resumed else {})))
        if args.episode_seconds <= 0:
            continue
        sc = Scenario.make(drop_height=0.02, time_limit=args.episode_seconds)
        episodes[label] = record_episode(env, agent, actor, nrm, sc, jax.random.PRNGKey(PAPER_TEST_SEEDS[0]),
                                         int(round(args.episode_seconds / env.dt)))
    return out, episodes


def pool_main(args) -> int:
    """``--pool``: earlier results.json files as the training seeds of one run."""
    from mjx_posture.eval.pool import pool

    try:
        results = pool([json.loads(Path(p).read_text()) for p in args.pool], args.name or "pooled")
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"--pool: {e}") from None
    args.out.mkdir(parents=True, exist_ok=True)
    _write_results(args.out, results, next(iter(results.values()))["meta"]["horizon"])
    print((args.out / "results.md").read_text())
    return _warn_broken(results, args.strict)


def _write_results(out: Path, results: dict, horizon: float) -> None:
    """An evaluation's record: results.json, its table (results.md), over_seeds.json."""
    (out / "results.json").write_text(json.dumps(results, indent=1))
    (out / "results.md").write_text(markdown(results, horizon))
    (out / "over_seeds.json").write_text(json.dumps(over_seeds(results), indent=1))


def _warn_broken(results: dict, strict: bool) -> int:
    nf, im = broken_counts(results)
    if nf or im:
        print(f"WARNING: {nf} test(s) ended in a non-finite state and {im} in a physically "
              "implausible one; they are not standing time (see 'broken' in results.md)",
              file=sys.stderr)
        if strict:
            return 3
    return 0


def main(argv=None):
    args = parse_args(argv)
    if args.pool:
        return pool_main(args)
    from mjx_posture.devices import enable_compile_cache, setup_host_devices

    setup_host_devices(args.devices)  # --devices N on a CPU: N host devices, before JAX starts
    if not args.no_compile_cache:  # a later evaluation of the same shapes skips its compile
        enable_compile_cache()
    from mjx_posture.learn import checkpoint as ck

    protocols = protocols_from(args.protocol)
    if args.passive:
        agents = [(PASSIVE, "passive", "passive")]
    elif args.pretrained:
        from mjx_posture.eval import pretrained

        try:
            agents = [(pretrained.path(args.pretrained), "pretrained", f"pretrained:{args.pretrained}")]
        except FileNotFoundError as e:
            raise SystemExit(f"--pretrained: {e}") from None
    else:
        agents = agents_from([args.run] if args.run else args.compare, args.checkpoint)
    for r, name, _ in agents:
        if not is_training_run(r):
            continue
        if not (r / "config.yaml").is_file():
            raise SystemExit(f"{r}: not a training run (config.yaml), an ES run (controller.npz) "
                             "or a PPO run (ppo_params.pkl)")
        have = ck.available(r)
        if name not in have:
            raise SystemExit(f"{r}: no checkpoint {name!r}; available: {', '.join(have) or 'none'}")
    args.out.mkdir(parents=True, exist_ok=True)
    from mjx_posture.eval.block_cache import BlockCache

    cache = BlockCache(args.out / ".blocks", args.resume)
    results, episodes = {}, {}
    for r, name, label in agents:
        res, eps = evaluate_run(r, name, protocols, args, label, cache)
        results.update(res)
        episodes.update(eps)
    _write_results(args.out, results, args.horizon)
    cache.finish()
    from mjx_posture.eval import export

    for label, ep in episodes.items():
        stem = label.replace("#", "_seed").replace(":", "_")
        export.write_mot(args.out / f"{stem}_episode.mot", ep)
        export.write_npz(args.out / f"{stem}_episode.npz", ep)
    if not args.no_figures:
        from mjx_posture.eval import plots

        plots.all_figures(results, episodes, args.out)
    print((args.out / "results.md").read_text())
    return _warn_broken(results, args.strict)


if __name__ == "__main__":
    raise SystemExit(main())
