"""GPU kernels per physics step, or per DDPG update, counted in the compiled program,
without a GPU.

At 4096 envs the env step on an H100 is bound by the latency of its chain of small
kernels, not by its work (BENCHMARKS.md, "Why 4096 envs do not saturate the card"), so
the number of kernels one physics step launches is the figure to bring down. XLA
compiles for a GPU it is only told about (a deviceless target: the card's facts as a
``GpuTargetConfig``), so this counts them on any host, a CPU-only one included:

1. compiles one call of ``--steps`` control steps of the batched env (uniform random
   excitations, auto-reset: ``env_throughput.py``'s work) for the target card;
2. walks the optimised HLO: every instruction that launches work on the device (a
   fusion, a library call such as cuBLAS, a copy) counts one, a ``while`` loop its body
   times its trip count, a conditional its largest branch;
3. divides by the physics steps (``steps x substeps``), the per-control-step work
   (policy input, observation, reward, reset) included, as the profiler's count was.

``--program update`` counts one DDPG gradient update instead (``update_profile.py``'s
program: the paper's actor and critic on one fixed batch, ``--updates`` per call), for
issue 10's updates/s at batch 4096, with the config's overrides (``--set``).

The count is of launches, not of time: a fused kernel may take longer than the several
it replaces, so a lower count is a reason to time a variant on the card, not a timing.
On the program of the 2026-12-16 H100 profile (ff4dfec's code) it counts 240 kernels per
physics step where the JAX profiler counted 228 on the card (BENCHMARKS.md).

Needs JAX's CUDA plugin (``pip install jax-cuda12-plugin jax-cuda12-pjrt`` at the
installed jax's version), not a GPU or its driver. Triton's GEMM fusions are turned off
(``--xla_gpu_enable_triton_gemm=false``): without the card XLA cannot autotune them and
fails on some float32 products; cuBLAS takes those dots, one kernel each either way.

Examples:
  python benchmarks/kernel_count.py --rigid-body tree mjx --batch 4096
  PYTHONPATH=old_checkout python benchmarks/kernel_count.py --rigid-body none
  python benchmarks/kernel_count.py --rigid-body tree --contractions einsum unrolled --out kc.json
  python benchmarks/kernel_count.py --program update --batch 4096 --set ddpg.flat_updates=true
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import sys
import time
from pathlib import Path


def prepare_environment():
    """Before JAX starts: no GPU is used or looked for, the CUDA plugin's check of the
    CUDA libraries (which a compile does not need) is skipped, Triton GEMMs are off."""
    if "jax" in sys.modules:
        raise RuntimeError("kernel_count: call prepare_environment() before importing jax")
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    os.environ.setdefault("JAX_SKIP_CUDA_CONSTRAINTS_CHECK", "1")
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_gpu_enable_triton_gemm=false").strip()


# The NVIDIA H100 80GB HBM3 (SXM) as XLA's GpuTargetConfig describes a card: the facts its
# fusion and launch decisions read (NVIDIA's published figures for the H100 SXM5).
H100 = """gpu_device_info {
  threads_per_block_limit: 1024
  threads_per_warp: 32
  shared_memory_per_block: 49152
  shared_memory_per_core: 233472
  threads_per_core_limit: 2048
  core_count: 132
  fpus_per_core: 128
  block_dim_limit_x: 2147483647
  block_dim_limit_y: 65535
  block_dim_limit_z: 65535
  memory_bandwidth: 3352320000000
  l2_cache_size: 52428800
  clock_rate_ghz: 1.98
  device_memory_size: 84942979072
  shared_memory_per_block_optin: 232448
  cuda_compute_capability { major: 9 }
  registers_per_core_limit: 65536
  registers_per_block_limit: 65536
}
platform_name: "CUDA"
dnn_version_info { major: 9 }
device_description_str: "NVIDIA H100 80GB HBM3"
"""
TARGETS = {"h100": H100}

# Instructions that launch nothing: aliases, tuples, constants folded into kernels.
NO_LAUNCH = {"parameter", "constant", "get-tuple-element", "tuple", "bitcast", "after-all",
             "partition-id", "replica-id", "opt-barrier", "add-dependency"}
_HEADER = re.compile(r"^(ENTRY )?%?([\w.\-]+) .*\{\s*$")
_INSTR = re.compile(r"\s*(?:ROOT )?%?[\w.\-]+ = .+? ([\w\-]+)\(")


def computations(hlo: str) -> tuple[dict[str, list[tuple[str, str]]], str]:
    """The HLO text's computations as {name: [(opcode, line)]}, and the entry's name."""
    comps, entry, cur = {}, None, None
    for line in hlo.splitlines():
        if not line.startswith(" "):
            m = _HEADER.match(line)
            if m:
                cur = m.group(2)
                comps[cur] = []
                entry = cur if m.group(1) else entry
            continue
        m = _INSTR.match(line) if cur else None
        if m:
            comps[cur].append((m.group(1), line))
    if entry is None:
        raise ValueError("kernel_count: no ENTRY computation in the HLO text")
    return comps, entry


def launches(comps, name: str, by_op: collections.Counter | None = None, mult: int = 1) -> int:
    """Kernels one execution of computation ``name`` launches (see the module docstring)."""
    total = 0
    for op, line in comps[name]:
        if op in NO_LAUNCH:
            continue
        if op == "while":
            trip = re.search(r'"known_trip_count":\{"n":"(\d+)"', line)
            n = int(trip.group(1)) if trip else 1  # unknown: counted once
            for part in ("body", "condition"):
                sub = re.search(part + r"=%?([\w.\-]+)", line).group(1)
                total += n * launches(comps, sub, by_op, mult * n)
        elif op == "conditional":
            names = re.search(r"branch_computations=\{([^}]*)\}", line)
            branches = ([b.strip().lstrip("%") for b in names.group(1).split(",")] if names else
                        [re.search(k + r"=%?([\w.\-]+)", line).group(1)
                         for k in ("true_computation", "false_computation")])
            total += max(launches(comps, b) for b in branches)
        elif op == "call":
            total += launches(comps, re.search(r"to_apply=%?([\w.\-]+)", line).group(1), by_op, mult)
        else:
            total += 1
            if by_op is not None:
                kind = re.search(r"kind=(k\w+)", line)
                by_op[op + (f" ({kind.group(1)})" if kind else "")] += mult
    return total


def count_hlo(hlo: str) -> dict:
    """Kernel launches of one execution of the optimised HLO module ``hlo``."""
    comps, entry = computations(hlo)
    by_op = collections.Counter()
    n = launches(comps, entry, by_op)
    return dict(kernels=n, by_opcode=dict(by_op.most_common()))


def gpu_device(target: str):
    """A compile-only device for ``target`` (a name in :data:`TARGETS` or a file of a
    ``GpuTargetConfig`` in protobuf text)."""
    from jax.experimental import topologies

    config = TARGETS[target] if target in TARGETS else Path(target).read_text()
    try:
        topo = topologies.get_topology_desc(platform="cuda", topology_name="",
                                            target_config=config, topology="1x1x1")
    except Exception as e:  # no plugin: say what to install
        raise SystemExit(f"kernel_count: cannot compile for a GPU here ({e}); install JAX's "
                         "CUDA plugin at jax's version: pip install jax-cuda12-plugin "
                         "jax-cuda12-pjrt") from None
    return topo.devices[0]


def compile_for(device, fn, *args):
    """``jax.jit(fn)`` compiled for ``device`` at the shapes of ``args``: (compiled, seconds)."""
    import jax
    from jax.sharding import SingleDeviceSharding

    sharding = SingleDeviceSharding(device)
    specs = jax.tree_util.tree_map(
        lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), args)
    t0 = time.perf_counter()
    compiled = jax.jit(fn).trace(*specs).lower().compile()
    return compiled, time.perf_counter() - t0


def env_kernels(device, batch: int, steps: int, substeps: int, rigid_body: str,
                contractions: str, substep_unroll: int = 1) -> dict:
    """Kernels per physics step of ``steps`` batched env steps under uniform random
    excitations (the program the 2026-12-16 profile traced). ``rigid_body`` "none" builds
    the env without that option, for checkouts older than it (on PYTHONPATH)."""
    import contextlib

    import jax

    import mjx_posture
    from mjx_posture import make_env

    try:  # an older checkout on PYTHONPATH may lack the module (or find this one's)
        from mjx_posture.sim import contraction as ct
        here = Path(mjx_posture.__file__).resolve().parent
        ct = ct if Path(ct.__file__).resolve().parents[1] == here else None
    except ImportError:
        ct = None
    if ct is None:  # such checkouts have XLA's dots only
        contractions = "einsum (before sim.contraction)"
        form = contextlib.nullcontext()
    else:
        form = ct.contractions(contractions)
    jax.clear_caches()  # the env's jitted step keeps the form it was first traced with
    with form:
        kw = {} if rigid_body == "none" else dict(rigid_body=rigid_body)
        if substep_unroll != 1:  # checkouts older than the option build the env without it
            kw["substep_unroll"] = substep_unroll
        env = make_env(auto_reset=True, substeps=substeps, **kw)
        step = jax.vmap(env.step)

        def run(states, key):
            def body(s, k):
                return step(s, jax.random.uniform(k, (batch, env.action_size))), None
            return jax.lax.scan(body, states, jax.random.split(key, steps))[0]

        states = jax.eval_shape(jax.vmap(env.reset), jax.random.split(jax.random.PRNGKey(0), batch))
        compiled, seconds = compile_for(device, run, states, jax.random.PRNGKey(1))
    out = count_hlo(compiled.as_text())
    return dict(program="env", batch=batch, steps=steps, substeps=substeps, substep_unroll=substep_unroll,
                rigid_body=rigid_body, contractions=contractions, compile_s=seconds,
                kernels_per_physics_step=out["kernels"] / (steps * substeps), **out)


def update_kernels(device, cfg, batch_size: int, updates: int, overrides: list[str],
                   seeds: int = 0) -> dict:
    """Kernels per DDPG gradient update, as ``update_profile.py`` times them (the paper's
    actor and critic, one fixed batch, ``updates`` updates in one compiled call); with
    ``seeds`` >= 1, that many agents' updates vmapped, as the trainer runs its seeds."""
    import jax
    import jax.numpy as jnp

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from update_profile import build_update

    jax.config.update("jax_default_matmul_precision", cfg.matmul_precision)  # as train does
    run, ts, batch = build_update(cfg, batch_size, updates, "base", anchored=False)
    if seeds:
        ts = jax.tree_util.tree_map(lambda x: jnp.stack([x] * seeds), ts)
        run = jax.vmap(run, in_axes=(0, None))
    compiled, seconds = compile_for(device, run, ts, batch)
    out = count_hlo(compiled.as_text())
    return dict(program="update", batch=batch_size, updates=updates, overrides=overrides, seeds=seeds,
                compile_s=seconds, kernels_per_update=out["kernels"] / updates, **out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default="h100",
                    help=f"the card: one of {sorted(TARGETS)} or a GpuTargetConfig text file")
    ap.add_argument("--batch", type=int, nargs="+", default=[4096])
    ap.add_argument("--steps", type=int, default=10, help="control steps per compiled call")
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--substep-unroll", type=int, default=1,
                    help="env: the env's substep_unroll (physics steps per iteration of its loop)")
    ap.add_argument("--rigid-body", nargs="+", choices=["tree", "mjx", "none"], default=["tree", "mjx"],
                    help="the env's rigid_body pipelines to count (none: a checkout without "
                         "the option, MJX's pipeline)")
    ap.add_argument("--contractions", nargs="+", choices=["einsum", "unrolled"], default=["unrolled"],
                    help="the contraction forms (sim.contraction.contractions; unrolled: what "
                         "a GPU host traces)")
    ap.add_argument("--program", choices=["env", "update"], default="env",
                    help="env: kernels per physics step; update: kernels per DDPG update")
    ap.add_argument("--config", type=Path, default=Path("configs/iterative.yaml"),
                    help="update: the training config")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    help="update: config overrides, e.g. ddpg.flat_updates=true")
    ap.add_argument("--updates", type=int, default=10, help="update: updates per compiled call")
    ap.add_argument("--seeds", type=int, default=0,
                    help="update: agents vmapped as the trainer's seeds (0: one, no vmap)")
    ap.add_argument("--out", type=Path, help="write results JSON here")
    args = ap.parse_args(argv)
    prepare_environment()
    import jax
    import mujoco

    device = gpu_device(args.target)
    import mjx_posture

    info = dict(target=device.device_kind, jax=jax.__version__, mujoco=mujoco.__version__,
                xla_flags=os.environ["XLA_FLAGS"], command=" ".join(sys.argv),
                code=str(Path(mjx_posture.__file__).parent.parent))
    print(json.dumps(info))
    rows = []
    if args.program == "update":
        from mjx_posture import config as C

        cfg = C.load(args.config, args.overrides)
        for batch in args.batch:
            rows.append(update_kernels(device, cfg, batch, args.updates, args.overrides, args.seeds))
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "by_opcode"}), flush=True)
        print(f"| {info['target']} | batch | seeds vmapped | overrides | kernels per update |")
        print("|---|---:|---:|---|---:|")
        for r in rows:
            print(f"| | {r['batch']} | {r['seeds'] or '-'} | {' '.join(r['overrides']) or '-'} | "
                  f"{r['kernels_per_update']:.1f} |")
        _write(args.out, info, rows)
        return
    for batch in args.batch:
        for rigid in args.rigid_body:
            for form in args.contractions:
                r = env_kernels(device, batch, args.steps, args.substeps, rigid, form, args.substep_unroll)
                rows.append(r)
                print(json.dumps({k: v for k, v in r.items() if k != "by_opcode"}), flush=True)
    print(f"| {info['target']} | batch | rigid_body | contractions | kernels per physics step |")
    print("|---|---:|---|---|---:|")
    for r in rows:
        print(f"| | {r['batch']} | {r['rigid_body']} | {r['contractions']} | "
              f"{r['kernels_per_physics_step']:.1f} |")
    _write(args.out, info, rows)


def _write(out: Path | None, info: dict, rows: list[dict]):
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(dict(machine=info, results=rows), indent=1))


if __name__ == "__main__":
    main()
