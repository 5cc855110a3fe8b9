"""Environment throughput: control steps per second against batch size.

Backends:
  mjx     the full env step (muscles, Hunt-Crossley contact, obs, reward, auto-reset)
          under jit(vmap), scanned over ``--steps`` steps inside one compiled call;
  native  MuJoCo C on the same MJCF through ``mujoco.rollout`` on all CPU cores: the
          skeleton, tendons and MuJoCo's own contacts (pairs) with random tendon forces
          held for each 0.01 s control step. It has no Thelen muscle or Hunt-Crossley
          law (those exist only in JAX), so it is the CPU physics peer, not the same work.

Examples:
  python benchmarks/env_throughput.py --backend mjx --batch 1 16 256 1024 --out mjx.json
  python benchmarks/env_throughput.py --backend native --batch 1 16 256 1024
  python benchmarks/env_throughput.py --backend mjx --batch 32 256 --obs-estimator kinematic
  python benchmarks/env_throughput.py --backend mjx --batch 4096 --physics-precision default
  python benchmarks/env_throughput.py --backend mjx --batch 16384 --contractions einsum

``--physics-precision default`` measures what the env's float32 pin costs (issue 9): it
builds the env without the pin, so its products run at JAX's default precision (TF32 on
a recent GPU; on a CPU the same float32). Only for this measurement: that is not the
physics anything trains or is evaluated on.

``--contractions einsum`` traces the joint tree's products as XLA dots on a GPU too,
where ``auto`` unrolls them into fused elementwise products
(:mod:`mjx_posture.sim.contraction`): the same physics in another form, to find the
batch above which the dots win.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def machine_info() -> dict:
    import jax
    import mujoco

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    dev = jax.devices()[0]
    return dict(device=dev.device_kind, platform=dev.platform, jax=jax.__version__,
                mujoco=mujoco.__version__, cpu=cpu, cpu_count=os.cpu_count(),
                python=platform.python_version(), command=" ".join(sys.argv),
                xla_flags=os.environ.get("XLA_FLAGS", ""))  # they change the program, not the command


def bench_mjx(batch: int, steps: int, repeats: int, substeps: int, tendon: str,
              contact: str, devices: int = 1, obs_estimator: str = "none",
              rigid_body: str = "auto", physics_precision: str = "highest",
              substep_unroll: int = 1) -> dict:
    import jax
    import jax.numpy as jnp

    from mjx_posture import make_env, rollout
    from mjx_posture.sim import env as envmod

    kw = dict(substeps=substeps, tendon=tendon, contact=contact, obs_estimator=obs_estimator,
              rigid_body=rigid_body, substep_unroll=substep_unroll)
    if physics_precision == "default":  # the env unpinned: the caller's (JAX's) default
        from mjx_posture import config as cfgmod

        pin, envmod._exact = envmod._exact, lambda fn: fn
        try:  # a new env, never make_env's shared (pinned) one, nor shared after
            env = envmod.PostureEnv(cfgmod.replace(envmod.EnvConfig(), **kw), auto_reset=True)
        finally:
            envmod._exact = pin
    else:
        env = make_env(auto_reset=True, **kw)
    from jax.sharding import NamedSharding, PartitionSpec as P

    from mjx_posture import devices as dv

    try:
        mesh = dv.mesh(devices, **{"--batch": batch})
    except ValueError as e:
        raise SystemExit(str(e)) from None
    shard = None if mesh is None else NamedSharding(mesh, P(dv.AXIS))

    def run(states, key):  # uniform random excitations, nothing recorded
        return rollout(env, lambda _, obs, k: jax.random.uniform(k, (env.action_size,)), None, key,
                       batch, steps, keep=lambda t: None, state=states)[0]

    states = jax.jit(jax.vmap(env.reset), out_shardings=shard)(
        jax.random.split(jax.random.PRNGKey(0), batch))
    t0 = time.perf_counter()
    fn = jax.jit(run, donate_argnums=0, out_shardings=shard).lower(states, jax.random.PRNGKey(1)).compile()
    compile_s = time.perf_counter() - t0
    states = fn(states, jax.random.PRNGKey(1))
    jax.block_until_ready(states)
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        states = fn(states, jax.random.PRNGKey(2 + r))
        jax.block_until_ready(states)
        times.append(time.perf_counter() - t0)
    nonfinite = float(jnp.sum(states.info["nonfinite"]))
    t = statistics.median(times)
    return dict(backend="mjx", batch=batch, steps=steps, substeps=substeps, tendon=tendon,
                contact=contact, obs_estimator=obs_estimator, rigid_body=env.rigid_body,
                devices=devices, physics_precision=physics_precision, substep_unroll=substep_unroll,
                compile_s=compile_s, seconds=t,
                steps_per_s=batch * steps / t, physics_steps_per_s=batch * steps * substeps / t,
                nonfinite_envs=nonfinite)


def bench_native(batch: int, steps: int, repeats: int, substeps: int) -> dict:
    import mujoco
    from mujoco import rollout

    from mjx_posture.sim import model as modelmod

    m = modelmod.load_mj_model(substeps=substeps, mujoco_contacts=True)
    nthread = os.cpu_count() or 1
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, x0, spec)
    rng = np.random.default_rng(0)
    nstep = steps * substeps
    ctrl = -rng.uniform(0.0, 500.0, (batch, steps, 1, m.nu)).repeat(substeps, 2)
    ctrl = ctrl.reshape(batch, nstep, m.nu)
    init = np.tile(x0, (batch, 1))
    t0 = time.perf_counter()
    rollout.rollout(m, datas, init, ctrl[:, :1], persistent_pool=True)
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rollout.rollout(m, datas, init, ctrl, persistent_pool=True)
        times.append(time.perf_counter() - t0)
    t = statistics.median(times)
    return dict(backend="native", batch=batch, steps=steps, substeps=substeps, threads=nthread,
                contact="mujoco", tendon="none (random tendon forces)", compile_s=compile_s,
                seconds=t, steps_per_s=batch * steps / t,
                physics_steps_per_s=batch * steps * substeps / t)


def table(rows) -> str:
    out = ["| backend | contact | devices/threads | batch | env steps/s | physics steps/s | compile s |",
           "|---|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        par = r.get("devices", r.get("threads", 1))
        contact = r["contact"] + (" + fitted pose" if r.get("obs_estimator", "none") != "none" else "")
        contact += " (MJX's pipeline)" if r.get("rigid_body", "tree") == "mjx" else ""
        contact += f" ({r['contractions']} products)" if r.get("contractions", "auto") != "auto" else ""
        contact += f" (substeps unrolled by {r['substep_unroll']})" if r.get("substep_unroll", 1) != 1 else ""
        out.append(f"| {r['backend']} | {contact} | {par} | {r['batch']} | {r['steps_per_s']:,.0f} | "
                   f"{r['physics_steps_per_s']:,.0f} | {r['compile_s']:.1f} |")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", choices=["mjx", "native"], default="mjx")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 16, 256])
    ap.add_argument("--steps", type=int, default=100, help="control steps per timed call")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--tendon", choices=["elastic", "rigid"], default="elastic")
    ap.add_argument("--contact", choices=["hunt_crossley", "mujoco"], default="hunt_crossley")
    ap.add_argument("--devices", type=int, default=1,
                    help="mjx: shard the batch over N devices (on a CPU, N cores)")
    from mjx_posture.sim.estimation import ESTIMATORS
    from mjx_posture.sim.physics import RIGID_BODIES

    ap.add_argument("--rigid-body", choices=RIGID_BODIES, default="auto",
                    help="mjx: the env's rigid_body (mjx: MJX's generic smooth pipeline; "
                         "auto: tree; the JSON names the one that ran)")
    ap.add_argument("--obs-estimator", choices=ESTIMATORS, default="none",
                    help="mjx: the env's obs_estimator (kinematic: the pose fitted each step)")
    ap.add_argument("--physics-precision", choices=["highest", "default"], default="highest",
                    help="mjx: highest, the env's own float32 pin; default: the pin removed, to "
                         "measure what it costs (module docstring)")
    from mjx_posture.sim.contraction import CONTRACTION_FORMS, contractions

    ap.add_argument("--contractions", choices=CONTRACTION_FORMS, default="auto",
                    help="mjx: the form the tree's products trace in (module docstring)")
    ap.add_argument("--substep-unroll", type=int, default=1,
                    help="mjx: the env's substep_unroll (physics steps per iteration of its loop)")
    ap.add_argument("--out", type=Path, help="write results JSON here")
    args = ap.parse_args(argv)
    if args.substep_unroll < 1:
        ap.error(f"--substep-unroll must be >= 1 (got {args.substep_unroll})")
    from mjx_posture.devices import setup_host_devices

    setup_host_devices(args.devices)
    info = machine_info()
    print(json.dumps(info))
    rows = []
    for b in args.batch:
        if args.backend == "mjx":
            with contractions(args.contractions):
                r = bench_mjx(b, args.steps, args.repeats, args.substeps, args.tendon, args.contact,
                              args.devices, args.obs_estimator, args.rigid_body, args.physics_precision,
                              args.substep_unroll)
            r["contractions"] = args.contractions
        else:
            r = bench_native(b, args.steps, args.repeats, args.substeps)
        rows.append(r)
        print(json.dumps(r), flush=True)
    print(table(rows))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(dict(machine=info, results=rows), indent=1))


if __name__ == "__main__":
    main()
