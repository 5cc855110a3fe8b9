"""The paper's evaluation: standing duration after a drop, under noise and on inclines.

    python -m mjx_posture.evaluate --run runs/NAME [--checkpoint best_median10]
        [--protocol all|drop|noise|incline|oblique] [--horizon 600] --out DIR
    python -m mjx_posture.evaluate --compare runs/A runs/B[:CHECKPOINT] ... --out DIR

A run is a training run (``mjx_posture.train``), an ES run (``mjx_posture.es``: its
``controller.npz``) or a Brax PPO run (``mjx_posture.ppo``: its deterministic policy);
``--checkpoint`` applies to training runs only.

Standing duration: seconds until the episode first ends by a fall (pelvis below 0.6 m,
or rolled beyond the env's ``termination_roll_deg``; exact to the 0.01 s control step),
or the horizon if it never does. A test that ends in a non-finite or physically
implausible state is *broken*: it never counts as standing time, is counted per
condition (``nonfinite``, ``implausible``), and makes ``--strict`` exit with status 3. Every test runs over the paper's
five test seeds {10638, 12190, 12944, 13734, 14798}; a seed fixes the random draws of its
tests (drop heights within a bin, inclinations, noise).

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
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PAPER_TEST_SEEDS = (10638, 12190, 12944, 13734, 14798)
NOISE_SIGMAS = (0.0, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64)
PROTOCOLS = ("drop", "noise", "incline", "oblique")
INCLINE_MEANS = (-2.5, 0.0, 2.5)


@dataclass
class TrialSet:
    """Flat arrays, one entry per env: what each test is and its scenario."""

    protocol: list
    condition: list  # human-readable label of the condition
    value: np.ndarray  # the condition's numeric value (cm, sigma, deg)
    seed: np.ndarray
    draw: np.ndarray
    drop: np.ndarray
    incline_forward: np.ndarray  # rad
    incline_lateral: np.ndarray  # rad
    obs_sigma: np.ndarray
    act_sigma: np.ndarray

    def __len__(self):
        return len(self.seed)


def build_trials(protocols, per_condition: int = 4, seeds=PAPER_TEST_SEEDS) -> TrialSet:
    rows = []

    def add(protocol, condition, value, seed, draw, drop, fwd=0.0, lat=0.0, obs=0.0, act=0.0):
        rows.append((protocol, condition, value, seed, draw, drop, np.deg2rad(fwd),
                     np.deg2rad(lat), obs, act))

    for proto in protocols:
        if proto not in PROTOCOLS:
            raise ValueError(f"unknown protocol {proto!r}; allowed: {', '.join(PROTOCOLS)}, all")
        for seed in seeds:
            rng = np.random.default_rng([seed, PROTOCOLS.index(proto)])
            for i in range(per_condition):
                if proto == "drop":
                    for cm in range(10):
                        add(proto, f"drop {cm}-{cm + 1} cm", cm + 0.5, seed, i,
                            (cm + rng.uniform()) / 100.0)
                elif proto == "noise":
                    for s in NOISE_SIGMAS:
                        add(proto, f"perception sigma {s:g}", s, seed, i, 0.06, obs=s)
                    for s in NOISE_SIGMAS[1:]:
                        add(proto, f"actuation sigma {s:g}", s, seed, i, 0.06, act=s)
                elif proto == "incline":
                    for axis in ("forward", "lateral"):
                        for mu in INCLINE_MEANS:
                            th = float(np.clip(rng.normal(mu, 2.5), -10.0, 10.0))
                            fwd, lat = (th, 0.0) if axis == "forward" else (0.0, th)
                            add(proto, f"{axis} mu {mu:+g} deg", mu, seed, i,
                                rng.uniform(0.0, 0.04), fwd=fwd, lat=lat)
                else:
                    fwd, lat = rng.uniform(-2.5, 2.5, 2)
                    add(proto, "oblique +-2.5 deg", 0.0, seed, i, rng.uniform(0.0, 0.04),
                        fwd=fwd, lat=lat)
    cols = list(zip(*rows))
    return TrialSet(list(cols[0]), list(cols[1]), *(np.asarray(c, float) for c in cols[2:]))


# ----------------------------------------------------------------------- rollouts
def trial_key(protocol: str, condition: str, seed, draw):
    """The PRNG key of one test: a function of what the test is, never of where it sits
    in a batch, so results do not depend on which other tests run."""
    import jax

    tag = zlib.crc32(f"{protocol}|{condition}|{int(draw)}".encode()) & 0x7FFFFFFF
    return jax.random.fold_in(jax.random.PRNGKey(int(seed)), tag)


class Evaluator:
    """Compiled, blocked standing-duration rollouts for one env configuration."""

    def __init__(self, env, agent, horizon: float, block: int | None = None, chunk: int = 100,
                 devices: int = 1):
        import jax

        from mjx_posture import devices as dv
        from mjx_posture import episodes
        from mjx_posture.env import Scenario

        block = block or default_block()
        mesh = dv.mesh(devices, **{"--block": block})
        self.env, self.agent, self.horizon, self.block = env, agent, horizon, block
        max_steps = int(round(horizon / env.dt))
        reset_with = jax.vmap(env.reset_with)

        def run(actor, norm, sc: Scenario, keys, valid):
            act = jax.vmap(lambda o: agent.policy(actor, norm, o))
            out = episodes.until_fallen(env, act, reset_with(keys, sc), max_steps, valid, chunk)
            return out.standing, out.code, out.steps

        if mesh is None:
            self._run = jax.jit(run)
        else:
            from jax.sharding import NamedSharding, PartitionSpec as P

            rep, split = NamedSharding(mesh, P()), NamedSharding(mesh, P(dv.AXIS))
            self._run = jax.jit(run, in_shardings=(rep, rep, split, split, split),
                                out_shardings=(split, split, rep))

    def standing_times(self, actor, norm, tests: TrialSet) -> tuple[np.ndarray, np.ndarray]:
        """(standing duration (s), broken code) of every test, in blocks of ``self.block``.

        The code is 0 for a test that ended by a fall or the horizon, 1 for one that ended
        in a non-finite state, 2 for a physically implausible one: those two are failures
        of the simulation, not standing time, and :func:`summarise` keeps them apart."""
        import jax.numpy as jnp

        from mjx_posture.env import Scenario

        n = len(tests)
        out, broken = np.zeros(n), np.zeros(n, int)
        keys = np.stack([np.asarray(trial_key(p, c, s, d)) for p, c, s, d in
                         zip(tests.protocol, tests.condition, tests.seed, tests.draw)])
        for start in range(0, n, self.block):
            idx = np.arange(start, min(start + self.block, n))
            pad = self.block - len(idx)
            take = np.concatenate([idx, np.full(pad, idx[-1])])

            def col(a):
                return jnp.asarray(np.asarray(a, np.float32)[take])

            sc = Scenario(col(tests.drop), col(tests.incline_forward), col(tests.incline_lateral),
                          col(tests.obs_sigma), col(tests.act_sigma),
                          jnp.full(self.block, self.horizon, jnp.float32))
            valid = jnp.asarray(np.arange(self.block) < len(idx))
            st, why, _ = self._run(actor, norm, sc, jnp.asarray(keys[take]), valid)
            out[idx] = np.asarray(st)[: len(idx)]
            broken[idx] = np.asarray(why)[: len(idx)]
        return out, broken


def record_episode(env, agent, actor, norm, scenario, key, steps: int):
    """One episode with everything the figures, videos and exports need (host arrays)."""
    import jax
    import jax.numpy as jnp

    from mjx_posture.env import OBS_GROUPS

    @jax.jit
    def run(actor, norm, key):
        s = env.reset_with(key, scenario)

        def one(s, _):
            a, det = agent.policy(actor, norm, s.obs, details=True)
            s = env.step(s, a)
            rec = dict(qpos=s.data.qpos, activation=s.muscle.activation, excitation=a,
                       grf=jnp.stack([s.metrics["grf_right"], s.metrics["grf_left"]]),
                       tendon_force=-s.data.ctrl, done=s.done, terminated=s.info["terminated"],
                       body_pos=s.obs[OBS_GROUPS["body_pos"]], body_rot=s.obs[OBS_GROUPS["body_rot"]],
                       pelvis_height=s.metrics["pelvis_height"], pelvis_roll=s.metrics["pelvis_roll"])
            if "weights" in det:  # the modular actor's coordinator; controllers have none
                rec["weights"] = det["weights"]
            return s, rec

        return jax.lax.scan(one, s, None, length=steps)[1]

    rec = jax.tree_util.tree_map(np.asarray, run(actor, norm, key))
    fell = np.nonzero(rec["terminated"] > 0.5)[0]
    n = int(fell[0]) + 1 if len(fell) else steps
    out = {k: v[:n] for k, v in rec.items()}
    out["time"] = env.dt * np.arange(1, n + 1)
    out["fell"] = bool(len(fell))
    out["dt"] = env.dt
    out["scenario"] = {f: float(np.asarray(getattr(scenario, f))) for f in
                       ("drop_height", "incline_forward", "incline_lateral", "obs_sigma", "act_sigma")}
    return out


# ------------------------------------------------------------------------ summary
def _stats(v: np.ndarray) -> dict:
    """Standing statistics of the tests that did not break (NaN where none is left)."""
    if not len(v):
        return dict(mean=float("nan"), median=float("nan"), min=float("nan"), max=float("nan"),
                    q25=float("nan"), q75=float("nan"))
    return dict(mean=float(v.mean()), median=float(np.median(v)), min=float(v.min()),
                max=float(v.max()), q25=float(np.percentile(v, 25)), q75=float(np.percentile(v, 75)))


def summarise(tests: TrialSet, st: np.ndarray, broken: np.ndarray | None = None) -> dict:
    """Per protocol and condition: standing statistics over the tests that ended by a fall
    or the horizon, and the counts of tests that ended in a non-finite (``nonfinite``) or
    implausible (``implausible``) state, whose times count nowhere (``standing`` lists
    them as None)."""
    broken = np.zeros(len(st), int) if broken is None else np.asarray(broken)
    out = {}
    for proto in dict.fromkeys(tests.protocol):
        conds = {}
        for cond in dict.fromkeys(c for p, c in zip(tests.protocol, tests.condition) if p == proto):
            m = np.array([(p == proto and c == cond) for p, c in zip(tests.protocol, tests.condition)])
            ok = m & (broken == 0)
            seeds = tests.seed[m]
            conds[cond] = dict(value=float(tests.value[m][0]), n=int(m.sum()), **_stats(st[ok]),
                               nonfinite=int(np.sum(m & (broken == 1))),
                               implausible=int(np.sum(m & (broken == 2))),
                               per_seed={str(int(s)): _stats(st[ok & (tests.seed == s)])["mean"]
                                         for s in np.unique(seeds)},
                               standing=[None if b else float(v) for v, b in zip(st[m], broken[m])])
        pm = np.array([p == proto for p in tests.protocol])
        out[proto] = dict(conditions=conds, **{k: v for k, v in _stats(st[pm & (broken == 0)]).items()
                                               if k in ("mean", "median", "min", "max")},
                          n=int(pm.sum()), nonfinite=int(np.sum(pm & (broken == 1))),
                          implausible=int(np.sum(pm & (broken == 2))))
    return out


def broken_counts(results: dict) -> tuple[int, int]:
    """(non-finite, implausible) tests over every agent and protocol of ``results``."""
    nf = sum(p.get("nonfinite", 0) for r in results.values() for p in r["protocols"].values())
    im = sum(p.get("implausible", 0) for r in results.values() for p in r["protocols"].values())
    return nf, im


def markdown(results: dict, horizon: float) -> str:
    lines = [f"# Standing duration (s), horizon {horizon:g} s", ""]
    agents = list(results)
    lines.append("Tests that ended in a non-finite or physically implausible state are not standing "
                 "time: they are left out of the statistics and counted as *broken* (must be 0).")
    lines.append("")
    lines.append("| protocol | condition | " + " | ".join(f"{a} mean / median / min / max / broken" for a in agents) + " |")
    lines.append("|---|---|" + "---|" * len(agents))
    first = results[agents[0]]["protocols"]
    for proto, pdata in first.items():
        for cond in pdata["conditions"]:
            cells = []
            for a in agents:
                c = results[a]["protocols"].get(proto, {}).get("conditions", {}).get(cond)
                cells.append("-" if c is None else
                             f"{c['mean']:.2f} / {c['median']:.2f} / {c['min']:.2f} / {c['max']:.2f}"
                             f" / {c.get('nonfinite', 0) + c.get('implausible', 0)}")
            lines.append(f"| {proto} | {cond} | " + " | ".join(cells) + " |")
        cells = []
        for a in agents:
            p = results[a]["protocols"].get(proto)
            cells.append("-" if p is None else f"**{p['mean']:.2f} / {p['median']:.2f} / {p['min']:.2f} / "
                         f"{p['max']:.2f} / {p.get('nonfinite', 0) + p.get('implausible', 0)}**")
        lines.append(f"| {proto} | all | " + " | ".join(cells) + " |")
    lines.append("")
    for a in agents:
        meta = results[a]["meta"]
        lines.append(f"- **{a}**: run `{meta['run']}`, checkpoint `{meta['checkpoint']}`, training seed "
                     f"{meta['train_seed']}, {meta['n_tests']} tests, {meta['wall_s']:.1f} s on {meta['device']}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- CLI
def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.evaluate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--run", type=Path, help="a training, ES or PPO run directory")
    g.add_argument("--compare", nargs="+", metavar="RUN[:CHECKPOINT]",
                   help="several agents side by side: runs, each optionally with its own "
                        "checkpoint (runs/it:best_median10 runs/it:refine_best_reward)")
    ap.add_argument("--checkpoint", default="best_median10", help="checkpoint name (default best_median10)")
    ap.add_argument("--protocol", default="all", help=f"all or one of: {', '.join(PROTOCOLS)} (comma-separated ok)")
    ap.add_argument("--horizon", type=float, default=600.0, help="seconds per test (default 600)")
    ap.add_argument("--per-condition", type=int, default=4, help="draws per condition and test seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(PAPER_TEST_SEEDS), help="test seeds")
    ap.add_argument("--block", type=int, default=0,
                    help="envs per compiled block (default: 512 on GPU, 1 on CPU, see above)")
    ap.add_argument("--devices", type=int, default=0,
                    help="split each block over N devices (default: all GPUs; 1 on CPU)")
    ap.add_argument("--episode-seconds", type=float, default=20.0,
                    help="length of the recorded example episode (figures, video, export)")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--strict", action="store_true",
                    help="exit with status 3 if any test ended in a non-finite or implausible state")
    return ap.parse_args(argv)


def protocols_from(arg: str):
    if arg == "all":
        return list(PROTOCOLS)
    names = [p.strip() for p in arg.split(",") if p.strip()]
    bad = [p for p in names if p not in PROTOCOLS]
    if bad or not names:
        raise SystemExit(f"--protocol {arg!r}: unknown {bad or arg}; allowed: all, {', '.join(PROTOCOLS)}")
    return names


def default_block() -> int:
    import jax

    return 512 if jax.devices()[0].platform == "gpu" else 1


def evaluate_run(run: Path, checkpoint: str, protocols, args, label_prefix: str):
    """Evaluate every training seed of a run; returns {label: result} and episodes."""
    import jax
    import jax.numpy as jnp

    from mjx_posture.env import Scenario, make_env

    agent, actors, norm, env_cfg, train_seed, meta = load_agent(run, checkpoint)
    env = make_env(env_cfg, time_limit=args.horizon)
    devices = args.devices or (len(jax.devices()) if jax.devices()[0].platform == "gpu" else 1)
    # On a CPU one test per block, or one per device when the tests are split.
    block = args.block or (default_block() if devices == 1 else max(default_block(), devices))
    try:
        ev = Evaluator(env, agent, args.horizon, block=block, devices=devices)
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    tests = build_trials(protocols, args.per_condition, tuple(args.seeds))
    n_seeds = jax.tree_util.tree_leaves(actors)[0].shape[0]
    values = meta.get("value")  # best_* checkpoints: -inf for a seed that recorded none
    out, episodes = {}, {}
    for s in range(n_seeds):
        if values is not None and not np.isfinite(values[s]):
            print(f"{run}: seed {s} has no {checkpoint!r} point; skipped", file=sys.stderr)
            continue
        actor = jax.tree_util.tree_map(lambda x: jnp.asarray(x[s]), actors)
        nrm = jax.tree_util.tree_map(lambda x: jnp.asarray(x[s]), norm)
        label = label_prefix if n_seeds == 1 else f"{label_prefix}#{s}"
        print(f"{label}: {len(tests)} tests ({', '.join(protocols)}), horizon {args.horizon:g} s ...",
              file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        st, broken = ev.standing_times(actor, nrm, tests)
        wall = time.perf_counter() - t0
        ok = broken == 0
        mean = f"{st[ok].mean():.2f} s" if ok.any() else "-"
        print(f"{label}: mean standing {mean} over {ok.sum()} tests; broken: "
              f"{np.sum(broken == 1)} non-finite, {np.sum(broken == 2)} implausible ({wall:.0f} s)",
              file=sys.stderr, flush=True)
        out[label] = dict(protocols=summarise(tests, st, broken),
                          meta=dict(run=str(run), checkpoint=meta.get("checkpoint", checkpoint),
                                    train_seed=train_seed,
                                    seed_index=s, n_tests=len(tests), wall_s=wall,
                                    device=jax.devices()[0].device_kind, horizon=args.horizon))
        sc = Scenario.make(drop_height=0.02, time_limit=args.episode_seconds)
        episodes[label] = record_episode(env, agent, actor, nrm, sc, jax.random.PRNGKey(PAPER_TEST_SEEDS[0]),
                                         int(round(args.episode_seconds / env.dt)))
    return out, episodes


def is_controller_run(run: Path) -> bool:
    """An ES run (:mod:`mjx_posture.es`): a controller.npz and no training config."""
    return (Path(run) / "controller.npz").is_file() and not (Path(run) / "config.yaml").is_file()


def is_ppo_run(run: Path) -> bool:
    """A Brax PPO run (:mod:`mjx_posture.ppo`)."""
    from mjx_posture.ppo import PARAMS

    return (Path(run) / PARAMS).is_file() and (Path(run) / "ppo.json").is_file()


def load_agent(run: Path, checkpoint: str):
    """(agent, actor params [seeds, ...], normaliser, env config, training seed, meta) of
    a training run's checkpoint, or of an ES run's controller or a PPO run's policy (one
    seed, no separate normaliser; ``checkpoint`` is ignored)."""
    import jax

    from mjx_posture import checkpoint as ck
    from mjx_posture import controllers
    from mjx_posture.config import EnvConfig

    if is_controller_run(run):
        ctrl, params, _ = controllers.load(run / "controller.npz")
        es_args = run / "es.json"
        seed = json.loads(es_args.read_text()).get("seed") if es_args.is_file() else None
        # One seed's W is (22, F); an ES run of several seeds stacks them.
        if np.ndim(params["W"]) == 2:
            params = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], params)
        # ES trains on the default env (drops aside); each test sets its own scenario.
        return ctrl, jax.tree_util.tree_map(np.asarray, params), None, \
            EnvConfig(), seed, {"checkpoint": "controller"}
    if is_ppo_run(run):
        from mjx_posture import ppo

        policy, params, meta = ppo.load_policy(run)
        env = ppo.env_config(meta["config"])
        return policy, jax.tree_util.tree_map(lambda x: np.asarray(x)[None], params), None, \
            env, meta.get("seed"), {"checkpoint": "ppo_params"}
    agent, actors, norm, cfg, meta = ck.load_policy(run, checkpoint)
    return agent, actors, norm, cfg.env, cfg.seed, meta


def agents_from(runs, default_checkpoint: str):
    """``RUN`` or ``RUN:CHECKPOINT`` -> [(run, checkpoint, label)]; the label names the
    checkpoint only where one was given, and must be unique."""
    agents = []
    for r in runs:
        text = str(r)
        if ":" in text and not Path(text).is_dir():
            path, name = text.rsplit(":", 1)
            agents.append((Path(path), name, f"{Path(path).name}:{name}"))
        else:
            agents.append((Path(text), default_checkpoint, Path(text).name))
    labels = [a[2] for a in agents]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise SystemExit(f"--compare: {', '.join(dup)} named twice; give each run a distinct "
                         "directory name or checkpoint (RUN:CHECKPOINT)")
    return agents


def main(argv=None):
    args = parse_args(argv)
    from mjx_posture.devices import setup_host_devices

    setup_host_devices(args.devices)  # --devices N on a CPU: N host devices, before JAX starts
    from mjx_posture import checkpoint as ck

    protocols = protocols_from(args.protocol)
    agents = agents_from([args.run] if args.run else args.compare, args.checkpoint)
    for r, name, _ in agents:
        if is_controller_run(r) or is_ppo_run(r):
            continue
        if not (r / "config.yaml").is_file():
            raise SystemExit(f"{r}: not a training run (config.yaml), an ES run (controller.npz) "
                             "or a PPO run (ppo_params.pkl)")
        have = ck.available(r)
        if name not in have:
            raise SystemExit(f"{r}: no checkpoint {name!r}; available: {', '.join(have) or 'none'}")
    args.out.mkdir(parents=True, exist_ok=True)
    results, episodes = {}, {}
    for r, name, label in agents:
        res, eps = evaluate_run(r, name, protocols, args, label)
        results.update(res)
        episodes.update(eps)
    (args.out / "results.json").write_text(json.dumps(results, indent=1))
    (args.out / "results.md").write_text(markdown(results, args.horizon))
    from mjx_posture import export

    for label, ep in episodes.items():
        stem = label.replace("#", "_seed").replace(":", "_")
        export.write_mot(args.out / f"{stem}_episode.mot", ep)
        export.write_npz(args.out / f"{stem}_episode.npz", ep)
    if not args.no_figures:
        from mjx_posture import plots

        plots.all_figures(results, episodes, args.out)
    print((args.out / "results.md").read_text())
    nf, im = broken_counts(results)
    if nf or im:
        print(f"WARNING: {nf} test(s) ended in a non-finite state and {im} in a physically "
              "implausible one; they are not standing time (see 'broken' in results.md)",
              file=sys.stderr)
        if args.strict:
            return 3
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
