"""Physics stress: adversarial excitations over the paper's whole test envelope.

Every env runs with auto-reset under one of the excitation regimes below, with drop
heights U(0, 10 cm), forward and lateral inclines U(-10, 10) deg, perception noise
U(0, 0.64) and actuation noise U(0, 0.64) sampled per episode (``--envelope default``
keeps the training defaults: flat, 0-4 cm, no noise). It counts the env steps that ended
in a non-finite or a physically implausible state (``mjx_posture.sim.env.IMPLAUSIBLE``; each
ends its episode, so each count is one event), and records max |qvel| over the finite
states and the deepest contact-sphere penetration.

Regimes:
  uniform   every muscle U(0, 1), new every control step
  bangbang  every muscle 0 or 1, new every step
  ones      every muscle at 1 (full co-contraction)
  held      a U(0, 1) pattern held for 0.2 s
  flip      a 0/1 pattern and its complement alternating every k steps, k in 1..10 per
            env (agonists and antagonists swapped at up to 50 Hz: drives the joints at
            the muscles' fastest rhythm)

Examples:
  python benchmarks/stress.py --envs 512 --env-steps 2e5 --out stress_cpu.json
  python benchmarks/stress.py --envs 32768 --env-steps 1e8 --models default \\
      --out stress_gpu.json --markdown stress_gpu.md
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REGIMES = ("uniform", "bangbang", "ones", "held", "flip")
MODELS = {  # name -> EnvConfig overrides
    "default": {},  # elastic tendon, Hunt-Crossley
    "rigid": {"tendon": "rigid"},
    "mujoco": {"contact": "mujoco"},
    "rigid_mujoco": {"tendon": "rigid", "contact": "mujoco"},
}
ENVELOPES = {
    "paper": dict(drop_height={"uniform": [0.0, 0.10]},
                  incline_forward_deg={"uniform": [-10.0, 10.0]},
                  incline_lateral_deg={"uniform": [-10.0, 10.0]},
                  obs_noise={"uniform": [0.0, 0.64]}, act_noise={"uniform": [0.0, 0.64]}),
    "default": {},
}
HOLD_STEPS = 20


def make_runner(env, num_envs: int, chunk: int):
    """A jitted ``(states, key, t0, regime) -> (states, stats)`` over ``chunk`` steps."""
    import jax
    import jax.numpy as jnp

    step = jax.vmap(env.step)
    n_act = env.action_size

    def excitation(regime, t, key, held, period):
        k1, k2 = jax.random.split(key)
        uni = jax.random.uniform(k1, (num_envs, n_act))
        bang = jax.random.bernoulli(k2, 0.5, (num_envs, n_act)).astype(jnp.float32)
        ones = jnp.ones((num_envs, n_act))
        flip = jnp.where(((t // period) % 2 == 0)[:, None], held, 1.0 - held)
        return jax.lax.switch(regime, [lambda: uni, lambda: bang, lambda: ones,
                                       lambda: held, lambda: jnp.round(flip)])

    @jax.jit
    def run(states, key, t0, regime):
        k_per, key = jax.random.split(key)
        period = jax.random.randint(k_per, (num_envs,), 1, 11)

        def body(carry, t):
            s, held, k, acc = carry
            k, k_new, k_u = jax.random.split(k, 3)
            renew = (t % HOLD_STEPS) == 0
            held = jnp.where(renew, jax.random.uniform(k_new, held.shape), held)
            u = excitation(regime, t, k_u, held, period)
            before_nf, before_im = s.info["nonfinite"], s.info["implausible"]
            s = step(s, u)
            nonfinite = s.info["nonfinite"] - before_nf
            implausible = s.info["implausible"] - before_im
            finite = nonfinite == 0
            qv = jnp.where(finite, jnp.max(jnp.abs(s.data.qvel), axis=-1), 0.0)
            pen = jnp.where(finite, s.metrics["penetration"], -jnp.inf)
            acc = dict(nonfinite=acc["nonfinite"] + jnp.sum(nonfinite),
                       implausible=acc["implausible"] + jnp.sum(implausible),
                       qvel_max=jnp.maximum(acc["qvel_max"], jnp.max(qv)),
                       penetration_max=jnp.maximum(acc["penetration_max"], jnp.max(pen)),
                       episodes=acc["episodes"] + jnp.sum(s.done),
                       falls=acc["falls"] + jnp.sum(s.info["terminated"]))
            return (s, held, k, acc), None

        z = jnp.zeros((), jnp.float32)
        acc0 = dict(nonfinite=z, implausible=z, qvel_max=z, penetration_max=-jnp.inf + z,
                    episodes=z, falls=z)
        held0 = jnp.zeros((num_envs, n_act))
        (states, _, _, acc), _ = jax.lax.scan(body, (states, held0, key, acc0),
                                              t0 + jnp.arange(chunk))
        return states, acc

    return run


def stress_one(model: str, envelope: str, regime: str, num_envs: int, env_steps: float,
               chunk: int, seed: int, max_seconds: float, runner_cache: dict) -> dict:
    import jax
    import numpy as np

    from mjx_posture import make_env

    key = (model, envelope, num_envs, chunk)
    if key not in runner_cache:
        env = make_env(auto_reset=True, **MODELS[model], **ENVELOPES[envelope])
        runner_cache[key] = (env, make_runner(env, num_envs, chunk))
    env, run = runner_cache[key]
    rng = jax.random.PRNGKey(seed)
    k_reset, rng = jax.random.split(rng)
    states = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
    total = dict(nonfinite=0.0, implausible=0.0, qvel_max=0.0, penetration_max=-np.inf,
                 episodes=0.0, falls=0.0)
    chunks = max(1, int(np.ceil(float(env_steps) / (num_envs * chunk))))
    t_compile = time.perf_counter()
    states, acc = run(states, jax.random.fold_in(rng, 0), 0, REGIMES.index(regime))
    jax.block_until_ready(acc)
    compile_s = time.perf_counter() - t_compile
    done_chunks, t0 = 1, time.perf_counter()
    for name in total:
        total[name] = _merge(name, total[name], float(acc[name]))
    while done_chunks < chunks and time.perf_counter() - t0 < max_seconds:
        states, acc = run(states, jax.random.fold_in(rng, done_chunks), done_chunks * chunk,
                          REGIMES.index(regime))
        acc = jax.device_get(acc)
        for name in total:
            total[name] = _merge(name, total[name], float(acc[name]))
        done_chunks += 1
    wall = time.perf_counter() - t0
    steps_done = done_chunks * chunk * num_envs
    timed_steps = (done_chunks - 1) * chunk * num_envs
    return dict(model=model, envelope=envelope, regime=regime, num_envs=num_envs,
                env_steps=steps_done, nonfinite=int(total["nonfinite"]),
                implausible=int(total["implausible"]), qvel_max=total["qvel_max"],
                penetration_max=total["penetration_max"], episodes=int(total["episodes"]),
                falls=int(total["falls"]), first_call_s=compile_s, wall_s=wall,
                env_steps_per_s=timed_steps / wall if timed_steps else None,
                complete=steps_done >= float(env_steps))


def _merge(name, a, b):
    return max(a, b) if name in ("qvel_max", "penetration_max") else a + b


def markdown(rows, device: str) -> str:
    lines = [f"| model | envelope | regime | envs | env steps | non-finite | implausible | "
             f"max \\|qvel\\| | max penetration (cm) | falls | steps/s ({device}) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        sps = "-" if r["env_steps_per_s"] is None else f"{r['env_steps_per_s']:,.0f}"
        lines.append(f"| {r['model']} | {r['envelope']} | {r['regime']} | {r['num_envs']} | "
                     f"{r['env_steps']:.3g} | {r['nonfinite']} | {r['implausible']} | "
                     f"{r['qvel_max']:.1f} | {100 * r['penetration_max']:.2f} | {r['falls']} | {sps} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="default", help=f"comma-separated: {', '.join(MODELS)}, all")
    ap.add_argument("--regimes", default="all", help=f"comma-separated: {', '.join(REGIMES)}, all")
    ap.add_argument("--envelope", default="paper", choices=sorted(ENVELOPES))
    ap.add_argument("--envs", type=int, default=512)
    ap.add_argument("--env-steps", type=float, default=2e5, help="env steps per (model, regime)")
    ap.add_argument("--chunk", type=int, default=100, help="control steps per compiled call")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-seconds", type=float, default=1e9,
                    help="stop a (model, regime) after this much wall time (then complete: false)")
    ap.add_argument("--out", type=Path, required=True, help="JSON written after every row")
    ap.add_argument("--markdown", type=Path, help="also write the table as Markdown")
    args = ap.parse_args(argv)

    def pick(arg, allowed, what):
        names = list(allowed) if arg == "all" else [x.strip() for x in arg.split(",") if x.strip()]
        bad = [x for x in names if x not in allowed]
        if bad or not names:
            raise SystemExit(f"--{what} {arg!r}: unknown {bad or arg}; allowed: all, {', '.join(allowed)}")
        return names

    models, regimes = pick(args.models, MODELS, "models"), pick(args.regimes, REGIMES, "regimes")
    sys.path.insert(0, str(Path(__file__).parent))
    from env_throughput import machine_info

    info = machine_info()
    rows, cache = [], {}
    for model in models:
        for regime in regimes:
            r = stress_one(model, args.envelope, regime, args.envs, args.env_steps, args.chunk,
                           args.seed, args.max_seconds, cache)
            rows.append(r)
            print(json.dumps(r), flush=True)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(dict(machine=info, rows=rows), indent=1))
    table = markdown(rows, info["device"])
    if args.markdown:
        args.markdown.write_text(table)
    print(table)
    bad = sum(r["nonfinite"] + r["implausible"] for r in rows)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
