"""Where an env step's time goes: fixed latency against per-env work, and the GPU kernels.

1. Times the full env step (``env_throughput.bench_mjx``) at several batch sizes and fits
   ``t(N) = a + b N`` per control step: ``a`` is the latency a step costs whatever the
   batch (kernel launches, small sequential kernels), ``b`` the work per env. The batch
   from which the card is busy with work rather than latency is about ``a / b``.
2. With ``--trace``, records one compiled call with the JAX profiler and counts the
   device's kernels per physics step and their busy time against the wall time (from the
   Perfetto trace), with the kernels that take the most time.

``--solver unrolled`` or ``lapack`` forces one of the step matrix's Cholesky solves
(:func:`mjx_posture.sim.physics.spd_solve`: the unrolled one, elementwise ops that XLA
fuses into few kernels, on a GPU; LAPACK's on a CPU), to measure what the factorisation
costs.

Examples:
  python benchmarks/profile_step.py --batch 256 1024 --steps 20
  XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE python benchmarks/profile_step.py \\
      --batch 1024 4096 16384 --trace --out profile.json
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def device_kernels(fn, *args, top: int = 12) -> dict:
    """Run ``fn(*args)`` once (already compiled) under the JAX profiler: wall time, and the
    device's kernels from the Perfetto trace (count, busy time, the ``top`` by time)."""
    import jax

    tmp = tempfile.mkdtemp()
    with jax.profiler.trace(tmp, create_perfetto_trace=True):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        wall = time.perf_counter() - t0
    files = glob.glob(os.path.join(tmp, "**", "perfetto_trace.json.gz"), recursive=True)
    if not files:
        return dict(error="no perfetto trace written")
    events = json.load(gzip.open(files[0]))
    events = events["traceEvents"] if isinstance(events, dict) else events
    names = {e["pid"]: e.get("args", {}).get("name", "") for e in events
             if e.get("ph") == "M" and e.get("name") == "process_name"}
    gpu = {pid for pid, n in names.items() if "gpu" in n.lower() or "/device:" in n.lower()}
    per = collections.defaultdict(lambda: [0, 0.0])
    for e in events:
        if e.get("ph") == "X" and e.get("pid") in gpu:
            per[e["name"]][0] += 1
            per[e["name"]][1] += float(e.get("dur", 0.0))
    count = sum(v[0] for v in per.values())
    busy_us = sum(v[1] for v in per.values())
    best = sorted(per.items(), key=lambda kv: -kv[1][1])[:top]
    return dict(wall_s=wall, device_processes=sorted(names[p] for p in gpu), kernels=count,
                busy_s=busy_us * 1e-6, busy_fraction=busy_us * 1e-6 / wall,
                mean_kernel_us=busy_us / max(count, 1),
                per_kernel={k: dict(count=v[0], total_ms=v[1] * 1e-3) for k, v in per.items()},
                top=[dict(name=k[:80], count=v[0], total_ms=v[1] * 1e-3) for k, v in best])


def trace_kernels(batch: int, steps: int, substeps: int) -> dict:
    """Kernel count and busy time of one compiled call of ``steps`` control steps."""
    import jax

    from mjx_posture import make_env, rollout

    env = make_env(auto_reset=True, substeps=substeps)

    def run(states, key):  # uniform random excitations, nothing recorded
        return rollout(env, lambda _, obs, k: jax.random.uniform(k, (env.action_size,)), None, key,
                       batch, steps, keep=lambda t: None, state=states)[0]

    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch))
    fn = jax.jit(run)
    jax.block_until_ready(fn(states, jax.random.PRNGKey(1)))
    out = device_kernels(fn, states, jax.random.PRNGKey(2))
    out.pop("per_kernel", None)
    physics_steps = steps * substeps
    return dict(batch=batch, steps=steps, substeps=substeps, **out,
                kernels_per_physics_step=out.get("kernels", 0) / physics_steps)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, nargs="+", default=[256, 1024, 4096])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--solver", choices=["auto", "unrolled", "lapack"], default="auto",
                    help="the step matrix's Cholesky: auto (as shipped: LAPACK on a CPU, "
                         "unrolled elsewhere), or either one forced")
    ap.add_argument("--trace", action="store_true", help="also profile the largest batch <= 4096")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).parent))
    from env_throughput import bench_mjx, machine_info

    if args.solver != "auto":
        from mjx_posture.sim import physics

        physics.spd_solve = physics.SPD_SOLVES[args.solver]
    info = machine_info()
    info["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    rows = []
    for b in args.batch:
        r = bench_mjx(b, args.steps, args.repeats, args.substeps, "elastic", "hunt_crossley")
        r["ms_per_control_step"] = 1e3 * r["seconds"] / args.steps
        rows.append(r)
        print(json.dumps(r), flush=True)
    n = np.array([r["batch"] for r in rows], float)
    t = np.array([r["ms_per_control_step"] for r in rows])
    fit = None
    if len(rows) >= 2:
        b_ms, a_ms = np.polyfit(n, t, 1)
        fit = dict(fixed_ms_per_control_step=a_ms, us_per_env_step=1e3 * b_ms,
                   fixed_us_per_physics_step=1e3 * a_ms / args.substeps,
                   batch_where_work_equals_latency=a_ms / b_ms if b_ms > 0 else None)
        print(json.dumps(dict(fit=fit)))
    trace = None
    if args.trace:
        small = [b for b in args.batch if b <= 4096] or [min(args.batch)]
        trace = trace_kernels(max(small), 10, args.substeps)
        print(json.dumps(dict(trace=trace), indent=1))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(dict(machine=info, solver=args.solver, rows=rows,
                                            fit=fit, trace=trace), indent=1))


if __name__ == "__main__":
    main()
