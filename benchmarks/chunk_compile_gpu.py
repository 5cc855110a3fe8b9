"""What a GPU run's training chunk costs to start, measured without a GPU.

A lent card's command has 10 minutes, and the trainer's chunk (every seed's envs, the
replay, the DDPG updates and the stage machine, vmapped over ``--seeds``) must be built,
traced and compiled inside it before the first chunk runs. This compiles that program,
as ``benchmarks/train_throughput.py`` builds it, for a GPU it is only told about (a
deviceless target, as ``kernel_count.py`` does), on any host, and reports the seconds of
each phase (``build_s``: the learner and its env, estimator included; ``trace_s``;
``lower_s``; ``compile_s``: XLA's GPU passes, without the card's autotuning), the
optimised HLO's lines and its kernel launches per chunk.

The physics traces its contractions unrolled, as a GPU host does (``sim/contraction.py``).
``--estimator-contractions`` overrides the form the pose fit of ``env.obs_estimator:
kinematic`` traces in (``sim/estimation.py``'s ``CONTRACTIONS``), to see what it costs.
Times are this host's: on the 2-core development CPU they are slower than a GPU host's,
and several of them side by side should run on one quiet machine.

Needs JAX's CUDA plugin at jax's version (``pip install jax-cuda12-plugin jax-cuda12-pjrt``),
not a GPU.

Examples:
  python benchmarks/chunk_compile_gpu.py --config anchor_iterative_refined_kin --seeds 5
  python benchmarks/chunk_compile_gpu.py --config anchor_iterative_refined_kin --seeds 5 --estimator-contractions unrolled
  python benchmarks/chunk_compile_gpu.py --config configs/iterative.yaml --seeds 1 --no-seed-axis
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kernel_count as kc  # noqa: E402


def measure(cfg, seeds: int, target: str, estimator_form: str | None, seed_axis: bool = True) -> dict:
    import jax
    from jax.sharding import SingleDeviceSharding

    from mjx_posture import sweep as sw
    from mjx_posture.learn.learner import build
    from mjx_posture.sim import contraction as ct
    from mjx_posture.sim import estimation

    if estimator_form is not None:
        estimation.CONTRACTIONS = estimator_form
    device = kc.gpu_device(target)
    jax.config.update("jax_default_matmul_precision", cfg.matmul_precision)  # as train does
    on = SingleDeviceSharding(device)
    spec = lambda tree: jax.tree_util.tree_map(  # noqa: E731
        lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=on), tree)
    with ct.contractions("unrolled"):  # what a GPU host traces
        t0 = time.perf_counter()
        learner = build(cfg)
        if seed_axis:  # as the trainer runs it: vmapped over the seeds, one of them included
            carry = jax.eval_shape(jax.vmap(learner.init), jax.random.split(jax.random.PRNGKey(0), seeds))
            hp = jax.tree_util.tree_map(lambda x: jax.numpy.stack([x] * seeds), sw.HParams.of(cfg.ddpg))
            chunk = jax.jit(jax.vmap(learner.chunk, in_axes=(0, None, 0, 0)))
        else:  # one agent's chunk as it is, for what the seeds' axis of size 1 costs
            carry = jax.eval_shape(learner.init, jax.random.PRNGKey(0))
            hp = sw.HParams.of(cfg.ddpg)
            chunk = jax.jit(learner.chunk)
        t1 = time.perf_counter()
        traced = chunk.trace(spec(carry), spec(learner.plan), spec(hp), {})
        t2 = time.perf_counter()
        lowered = traced.lower()
        t3 = time.perf_counter()
        compiled = lowered.compile()
        t4 = time.perf_counter()
    hlo = compiled.as_text()
    return dict(seeds=seeds, seed_axis=seed_axis, obs_estimator=cfg.env.obs_estimator,
                estimator_contractions=estimation.CONTRACTIONS, build_s=t1 - t0,
                trace_s=t2 - t1, lower_s=t3 - t2, compile_s=t4 - t3,
                hlo_lines=hlo.count("\n"), kernels_per_chunk=kc.count_hlo(hlo)["kernels"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="anchor_iterative_refined_kin", help="config name or YAML path")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="config overrides")
    ap.add_argument("--seeds", type=int, default=5, help="training seeds vmapped (as train --seeds)")
    ap.add_argument("--target", default="h100",
                    help=f"the card: one of {sorted(kc.TARGETS)} or a GpuTargetConfig text file")
    ap.add_argument("--estimator-contractions", choices=["einsum", "unrolled"], default=None,
                    help="the pose fit's contraction form (default: the package's)")
    ap.add_argument("--no-seed-axis", action="store_true",
                    help="compile one agent's chunk without the seeds' vmap (needs --seeds 1)")
    ap.add_argument("--out", type=Path, help="write results JSON here")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1 (got {args.seeds})")
    if args.no_seed_axis and args.seeds != 1:
        ap.error(f"--no-seed-axis compiles one agent: it needs --seeds 1 (got {args.seeds})")
    kc.prepare_environment()
    import jax
    import mujoco

    from mjx_posture import config as C

    cfg = C.load(args.config, args.overrides)
    info = dict(target=args.target, jax=jax.__version__, mujoco=mujoco.__version__,
                config=args.config, overrides=args.overrides, command=" ".join(sys.argv),
                host_cpus=os.cpu_count())
    row = measure(cfg, args.seeds, args.target, args.estimator_contractions, not args.no_seed_axis)
    print(json.dumps(row), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(dict(machine=info, results=[row]), indent=1))


if __name__ == "__main__":
    main()
