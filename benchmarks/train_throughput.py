"""Training-loop throughput: env steps/s and gradient updates/s against the number of envs.

Times the compiled training chunk of ``mjx_posture.train`` (acting, env step with
auto-reset, replay insert, masked DDPG updates) after warm-up, compile excluded.

  python benchmarks/train_throughput.py --config configs/iterative.yaml --envs 1 16 64
  python benchmarks/train_throughput.py --config configs/gpu_iterative_refined.yaml --envs 1024 4096 8192
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_throughput import machine_info  # noqa: E402


def bench(cfg, repeats: int, devices: int, seeds: int = 1) -> dict:
    import jax
    import numpy as np

    from mjx_posture import sweep as sw
    from mjx_posture.learn.learner import build, carry_shardings, make_mesh

    mesh = make_mesh(devices, cfg.num_envs, cfg.ddpg.batch_size)
    learner = build(cfg, mesh=mesh)
    keys = jax.random.split(jax.random.PRNGKey(0), seeds)  # the trainer's seeds' vmap, 1 included
    hp = jax.tree_util.tree_map(lambda x: jax.numpy.stack([x] * seeds), sw.HParams.of(cfg.ddpg))
    sh = None if mesh is None else carry_shardings(jax.eval_shape(jax.vmap(learner.init), keys), mesh)
    carry = jax.jit(jax.vmap(learner.init), out_shardings=sh)(keys)
    t0 = time.perf_counter()
    fn = jax.jit(jax.vmap(learner.chunk, in_axes=(0, None, 0, 0)), donate_argnums=0,
                 in_shardings=None if sh is None else (sh, None, None, None),
                 out_shardings=None if sh is None else (sh, None, None)).lower(carry, learner.plan, hp, {}).compile()
    compile_s = time.perf_counter() - t0
    for _ in range(2):  # past warm-up and a first batch in the buffer: updates run from here on
        carry, stats, _ = fn(carry, learner.plan, hp, {})
    jax.block_until_ready(carry)
    times, ups = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        carry, stats, _ = fn(carry, learner.plan, hp, {})
        jax.block_until_ready(carry)
        times.append(time.perf_counter() - t0)
        ups.append(int(np.asarray(stats["updates"]).sum()))
    t = statistics.median(times)
    n_steps = cfg.num_envs * cfg.chunk_steps * seeds  # all seeds' (updates/s too)
    return dict(num_envs=cfg.num_envs, seeds=seeds, batch_size=cfg.ddpg.batch_size, devices=devices,
                updates_per_step=cfg.ddpg.updates_per_step, chunk_steps=cfg.chunk_steps,
                buffer_size=cfg.ddpg.buffer_size,
                compile_s=compile_s, seconds=t, env_steps_per_s=n_steps / t,
                updates_per_s=statistics.median(ups) / t)


def main(argv=None):
    import jax

    from mjx_posture import config as C

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, default=Path("configs/iterative.yaml"))
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 16])
    ap.add_argument("--chunk-steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--devices", type=int, default=1, help="shard envs/replay/batches over N devices")
    ap.add_argument("--seeds", type=int, default=1,
                    help="agents vmapped as train --seeds; env steps/s and updates/s are all of theirs")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1 (got {args.seeds})")
    from mjx_posture.devices import setup_host_devices

    setup_host_devices(args.devices)
    info = machine_info()
    print(json.dumps(info))
    rows = []
    for n in args.envs:
        cfg = C.load(args.config, args.overrides + [f"num_envs={n}", f"chunk_steps={args.chunk_steps}"])
        # Warm-up ends within the first chunk; the config's buffer size is kept (the
        # paper's 1e6 included), raised only if too small for two chunks of rows.
        buf = max(cfg.ddpg.buffer_size, cfg.ddpg.batch_size, n * args.chunk_steps * 2)
        cfg = C.apply_overrides(cfg, [f"ddpg.warmup_steps={n}", f"ddpg.buffer_size={buf}"])
        jax.config.update("jax_default_matmul_precision", cfg.matmul_precision)  # as train does
        r = bench(cfg, args.repeats, args.devices, args.seeds)
        r.update(config=str(args.config), matmul_precision=cfg.matmul_precision,
                 network_precision=cfg.network.precision)
        rows.append(r)
        print(json.dumps(r), flush=True)
    print("| config | devices | seeds | envs | batch | updates/step | env steps/s | updates/s | compile s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {Path(r['config']).name} | {r['devices']} | {r['seeds']} | {r['num_envs']} | {r['batch_size']} | {r['updates_per_step']} | "
              f"{r['env_steps_per_s']:,.0f} | {r['updates_per_s']:,.0f} | {r['compile_s']:.1f} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(dict(machine=info, results=rows), indent=1))


if __name__ == "__main__":
    main()
