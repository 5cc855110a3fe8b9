"""Where a DDPG gradient update's time goes (issue 10, item 6: updates/s at batch 4096).

Times the gradient updates alone (the paper's modular actor and critic, no env, no
replay): ``--updates`` updates of ``DDPG.update_many`` (as the training loop runs them) in
one compiled call on one fixed random batch, median of ``--repeats`` calls, compile
excluded.

1. ``--batch`` several sizes: fits ``t(B) = a + b B`` per update, ``a`` the cost that does
   not grow with the batch (kernel launches, optimizer and target updates of every leaf),
   ``b`` the work per sample (mostly matrix products).
2. ``--variant`` times candidate remedies at the first batch size, same card, same call:

   - ``base``: the config as given (``network.precision`` float32 by default), the
     process-wide ``matmul_precision`` set as ``mjx_posture.train`` sets it;
   - ``tf32``, ``bfloat16``: ``network.precision`` set to it (what the per-sample part
     costs at each precision);
   - ``flat``: ``ddpg.flat_updates`` on (parameters, targets and Adam's moments as one
     vector per network during the updates: a few elementwise kernels per update instead
     of a few per parameter leaf).
3. ``--trace`` records one call of ``base`` (and of ``flat`` when it is a variant) at the
   first batch size with the JAX profiler and reports kernels per update, split into
   matrix products and the rest.

  python benchmarks/update_profile.py --batch 4096 1024 16384 --variant tf32 bfloat16 flat --trace
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_throughput import machine_info  # noqa: E402

PRECISION = ("tf32", "bfloat16")
GEMM = ("gemm", "cutlass", "cublas", "xmma", "sm90", "sm80", "triton_gemm", "dot")


def make_update(cfg, batch_size: int, updates: int, variant: str, anchored: bool):
    """(compiled fn, ts, batch, compile s): ``fn(ts, batch)`` runs ``updates`` DDPG updates."""
    import jax

    run, ts, batch = build_update(cfg, batch_size, updates, variant, anchored)
    t0 = time.perf_counter()
    fn = jax.jit(run).lower(ts, batch).compile()
    return fn, ts, batch, time.perf_counter() - t0


def build_update(cfg, batch_size: int, updates: int, variant: str, anchored: bool):
    """(run, ts, batch), uncompiled: ``run(ts, batch)`` runs ``updates`` DDPG updates of
    ``variant`` (also compiled for a GPU target by ``kernel_count.py``)."""
    import jax
    import jax.numpy as jnp

    from mjx_posture import config as C
    from mjx_posture.learn import schedule
    from mjx_posture.learn.ddpg import DDPG
    from mjx_posture.learn.replay import Transition
    from mjx_posture.sim.env import ACTION_SIZE, OBS_GROUPS, OBS_SIZE

    if variant in PRECISION:
        cfg = C.apply_overrides(cfg, [f"network.precision={variant}"])
    if variant == "flat":
        cfg = C.apply_overrides(cfg, ["ddpg.flat_updates=true"])
    agent = DDPG(cfg.ddpg, cfg.network, OBS_GROUPS, OBS_SIZE, ACTION_SIZE, anchored=anchored)
    ts = agent.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 4)
    obs = jax.random.normal(k[0], (batch_size, OBS_SIZE))
    batch = Transition(obs, jax.random.uniform(k[1], (batch_size, ACTION_SIZE)),
                       jax.random.normal(k[2], (batch_size,)),
                       obs + 0.01 * jax.random.normal(k[3], obs.shape),
                       jnp.zeros((batch_size,)), jnp.ones((batch_size,)))
    spec = schedule.StageSpec.from_config(cfg.stages[0])

    def run(ts, batch):
        actives = schedule.active_policy(spec, jnp.arange(updates), cfg.network.num_policies)
        batches = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (updates,) + x.shape), batch)
        return agent.update_many(ts, batches, spec, actives)[0]

    return run, ts, batch


def hlo_kernels(fn, updates: int) -> dict:
    """Kernels one update launches, counted in ``fn``'s optimised HLO by
    ``kernel_count.count_hlo`` (loops times their trip counts), before the profiler's own
    count (``--trace``); on a CPU backend the count is of its HLO, not of GPU kernels."""
    from kernel_count import count_hlo

    out = count_hlo(fn.as_text())
    return dict(hlo_kernels_per_update=out["kernels"] / updates,
                hlo_kernels_by_opcode={k: v / updates for k, v in out["by_opcode"].items()})


def time_update(cfg, batch_size, updates, repeats, variant, anchored) -> dict:
    import jax

    fn, ts, batch, compile_s = make_update(cfg, batch_size, updates, variant, anchored)
    jax.block_until_ready(fn(ts, batch))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(ts, batch))
        times.append(time.perf_counter() - t0)
    t = statistics.median(times)
    return dict(variant=variant, batch_size=batch_size, anchored=anchored, updates=updates,
                compile_s=compile_s, seconds=t, ms_per_update=1e3 * t / updates,
                updates_per_s=updates / t, **hlo_kernels(fn, updates))


def trace_update(cfg, batch_size, updates, anchored, variant="base") -> dict:
    from profile_step import device_kernels

    fn, ts, batch, _ = make_update(cfg, batch_size, updates, variant, anchored)
    fn(ts, batch)
    out = device_kernels(fn, ts, batch, top=15)
    per = out.pop("per_kernel", {})
    gemm = {k: v for k, v in per.items() if any(g in k.lower() for g in GEMM)}
    split = dict(matmul_kernels_per_update=sum(v["count"] for v in gemm.values()) / updates,
                 matmul_ms_per_update=sum(v["total_ms"] for v in gemm.values()) / updates,
                 other_kernels_per_update=sum(v["count"] for k, v in per.items() if k not in gemm) / updates,
                 other_ms_per_update=sum(v["total_ms"] for k, v in per.items() if k not in gemm) / updates)
    return dict(variant=variant, batch_size=batch_size, updates=updates, **out, **split,
                kernels_per_update=out.get("kernels", 0) / updates,
                wall_ms_per_update=1e3 * out.get("wall_s", 0.0) / updates)


def main(argv=None):
    from mjx_posture import config as C

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, default=Path("configs/iterative.yaml"))
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--batch", type=int, nargs="+", default=[4096, 1024, 16384])
    ap.add_argument("--updates", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variant", nargs="+", default=["base"],
                    choices=["base", *PRECISION, "flat"])
    ap.add_argument("--anchored", action="store_true",
                    help="also run the anchor actor (ddpg.anchor_weight > 0 configs)")
    ap.add_argument("--trace", action="store_true")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    cfg = C.load(args.config, args.overrides)
    import jax

    jax.config.update("jax_default_matmul_precision", cfg.matmul_precision)  # as train does
    info = machine_info()
    print(json.dumps(info))
    rows = []
    for b in args.batch:
        rows.append(time_update(cfg, b, args.updates, args.repeats, "base", args.anchored))
        print(json.dumps(rows[-1]), flush=True)
    fit = None
    if len(args.batch) >= 2:
        per_sample, fixed = np.polyfit([r["batch_size"] for r in rows],
                                       [r["ms_per_update"] for r in rows], 1)
        fit = dict(fixed_ms_per_update=fixed, us_per_sample=1e3 * per_sample)
        print(json.dumps(dict(fit=fit)))
    for v in args.variant:
        if v != "base":
            rows.append(time_update(cfg, args.batch[0], args.updates, args.repeats, v, args.anchored))
            print(json.dumps(rows[-1]), flush=True)
    trace = None
    if args.trace:  # the default, and the flat updates when they are a variant
        trace = [trace_update(cfg, args.batch[0], 10, args.anchored, v)
                 for v in ["base"] + (["flat"] if "flat" in args.variant else [])]
        for t in trace:
            print(json.dumps(dict(trace=t), indent=1))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(dict(machine=info, config=str(args.config),
                                            overrides=args.overrides, rows=rows, fit=fit,
                                            trace=trace), indent=1))


if __name__ == "__main__":
    main()
