"""The paper's tests as a library: what each test is, running them, summarising them.

:func:`build_trials` lists the tests of the protocols (``drop``, ``noise``, ``incline``,
``oblique``: see :mod:`mjx_posture.eval.evaluate`) over the test seeds as a :class:`TrialSet`;
:func:`trial_key` is each test's PRNG key; an :class:`Evaluator` runs the tests in
compiled blocks and returns each one's standing duration and broken code;
:func:`summarise`, :func:`markdown` and :func:`broken_counts` turn those into results.
:func:`record_episode` records one episode in full for the figures, videos and exports.
The command line, ``python -m mjx_posture.evaluate``, and the loading of runs are
:mod:`mjx_posture.eval.evaluate`.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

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


def default_block() -> int:
    import jax

    return 512 if jax.devices()[0].platform == "gpu" else 1


class Evaluator:
    """Compiled, blocked standing-duration rollouts for one env configuration.

    :meth:`standing_times` runs one agent's parameters; :meth:`standing_times_seeds` runs
    a stack of them (a run's training seeds) through the same blocks, every seed in the
    same compiled call. With ``devices`` > 1 each block's envs are split over the devices
    in both: the seeds' outputs are split along their env axis (axis 1) and the seeds'
    parameters are replicated, so the seed-batched path works on a mesh too.
    """

    def __init__(self, env, agent, horizon: float, block: int | None = None, chunk: int = 100,
                 devices: int = 1, cache=None):
        import jax

        from mjx_posture import devices as dv
        from mjx_posture.sim import episodes
        from mjx_posture.sim.scenario import Scenario

        block = block or default_block()
        mesh = dv.mesh(devices, **{"--block": block})
        self.env, self.agent, self.horizon, self.block = env, agent, horizon, block
        self.devices, self.cache = devices, cache  # cache: an eval.block_cache.BlockCache
        max_steps = int(round(horizon / env.dt))
        reset_with = jax.vmap(env.reset_with)

        def run(actor, norm, sc: Scenario, keys, valid):
            act = jax.vmap(lambda o: agent.policy(actor, norm, o))
            out = episodes.until_fallen(env, act, reset_with(keys, sc), max_steps, valid, chunk)
            return out.standing, out.code, out.steps

        # Every seed shares the block's scenario, keys and padding, so each sees exactly
        # the tests it sees alone.
        seeds = jax.vmap(run, in_axes=(0, 0, None, None, None))
        if mesh is None:
            # jit compiles on the first call: the seed-batched program only when used.
            self._run, self._run_seeds = jax.jit(run), jax.jit(seeds)
        else:
            from jax.sharding import NamedSharding, PartitionSpec as P

            rep, split = NamedSharding(mesh, P()), NamedSharding(mesh, P(dv.AXIS))
            ins = (rep, rep, split, split, split)
            self._run = jax.jit(run, in_shardings=ins, out_shardings=(split, split, rep))
            per_seed = NamedSharding(mesh, P(None, dv.AXIS))  # (seeds, envs): the envs split
            self._run_seeds = jax.jit(seeds, in_shardings=ins,
                                      out_shardings=(per_seed, per_seed, rep))

    def _blocks(self, tests: TrialSet):
        """(test indices, (scenario, keys, valid)) of each block of ``tests``; the last
        block is padded with copies of its last test, masked out by ``valid``."""
        import jax.numpy as jnp

        from mjx_posture.sim.scenario import Scenario

        n = len(tests)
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
            yield idx, (sc, jnp.asarray(keys[take]), valid)

    def _context(self, params, seeds_batched: bool):
        if self.cache is None:
            return None
        return self.cache.context(self.agent, self.env, params, horizon=self.horizon, block=self.block,
                                  devices=self.devices, seeds_batched=seeds_batched)

    def _cached(self, ctx, block, run):
        """A block's (standing, code): run, or read back from the cache on a resume."""
        return run() if ctx is None else self.cache.get_or_run(ctx, block, run)

    def standing_times(self, actor, norm, tests: TrialSet) -> tuple[np.ndarray, np.ndarray]:
        """(standing duration (s), broken code) of every test, in blocks of ``self.block``.

        The code is 0 for a test that ended by a fall or the horizon, 1 for one that ended
        in a non-finite state, 2 for a physically implausible one: those two are failures
        of the simulation, not standing time, and :func:`summarise` keeps them apart."""
        n = len(tests)
        out, broken = np.zeros(n), np.zeros(n, int)
        ctx = self._context((actor, norm), seeds_batched=False)
        for idx, block in self._blocks(tests):
            st, why = self._cached(ctx, block, lambda: self._run(actor, norm, *block)[:2])
            out[idx] = np.asarray(st)[: len(idx)]
            broken[idx] = np.asarray(why)[: len(idx)]
        return out, broken

    def standing_times_seeds(self, actors, norms, tests: TrialSet) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`standing_times` of every seed of ``actors`` and ``norms`` (pytrees with a
        leading seed axis; ``norms`` may be None), each of shape (seeds, tests), with one
        compiled call per block for all the seeds at once.

        The same tests and keys as one seed at a time; bit for bit the same numbers
        wherever this was compared on a CPU, but another batch shape may round a few
        ULP differently (see :mod:`mjx_posture.eval.evaluate` on blocks)."""
        import jax

        s, n = jax.tree_util.tree_leaves(actors)[0].shape[0], len(tests)
        out, broken = np.zeros((s, n)), np.zeros((s, n), int)
        ctx = self._context((actors, norms), seeds_batched=True)
        for idx, block in self._blocks(tests):
            st, why = self._cached(ctx, block, lambda: self._run_seeds(actors, norms, *block)[:2])
            out[:, idx] = np.asarray(st)[:, : len(idx)]
            broken[:, idx] = np.asarray(why)[:, : len(idx)]
        return out, broken


def record_episode(env, agent, actor, norm, scenario, key, steps: int):
    """One episode with everything the figures, videos and exports need (host arrays)."""
    import jax
    import jax.numpy as jnp

    from mjx_posture.sim.observation import OBS_GROUPS
    from mjx_posture.sim.rollouts import rollout

    def policy(p, obs, _):
        a, det = agent.policy(p[0], p[1], obs, details=True)
        return a, det.get("weights")  # the modular actor's coordinator; controllers have none

    def keep(t):
        s = t.next
        rec = dict(qpos=s.data.qpos, activation=s.muscle.activation, excitation=t.action,
                   grf=jnp.stack([s.metrics["grf_right"], s.metrics["grf_left"]], axis=-1),
                   tendon_force=-s.data.ctrl, done=s.done, terminated=s.info["terminated"],
                   body_pos=s.obs[:, OBS_GROUPS["body_pos"]], body_rot=s.obs[:, OBS_GROUPS["body_rot"]],
                   pelvis_height=s.metrics["pelvis_height"], pelvis_roll=s.metrics["pelvis_roll"])
        if t.aux is not None:
            rec["weights"] = t.aux
        return jax.tree_util.tree_map(lambda x: x[0], rec)  # the one env

    one = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], scenario)

    @jax.jit
    def run(actor, norm, key):
        return rollout(env, policy, (actor, norm), key, 1, steps, scenario=one, keep=keep,
                       with_aux=True)[1]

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
def seed_index(meta: dict) -> str:
    """" (index i)" for the i-th seed of a run of several (their keys fold i into the
    run's seed), a sweep's agent's values, or nothing."""
    if meta.get("agent"):  # an agent of a sweep: its values and seed index
        return f" ({meta['agent']})"
    return f" (index {meta['seed_index']})" if meta.get("n_seeds", 1) > 1 else ""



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


# Student's t at 0.975 for 1..30 degrees of freedom (two-sided 95 %), then the normal's.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def mean_ci95(v) -> tuple[float, float]:
    """Mean and the half-width of its 95 % confidence interval (Student's t; NaN below 2)."""
    v = np.asarray(v, float)
    if len(v) < 2:
        return (float(v.mean()) if len(v) else float("nan")), float("nan")
    t = _T975[len(v) - 2] if len(v) - 1 <= len(_T975) else 1.960
    return float(v.mean()), float(t * v.std(ddof=1) / np.sqrt(len(v)))


def over_seeds(results: dict) -> list[dict]:
    """The training seeds of each run, checkpoint and sweep variant taken together, per
    protocol: the seeds' own means and medians, the mean of the means with its 95 %
    confidence interval over seeds, the median of the medians, and the broken tests. Only
    groups of two or more seeds; a seed's mean counts the tests that did not break."""
    groups: dict = {}
    for label, r in results.items():
        m = r["meta"]
        if m.get("n_seeds", 1) < 2:
            continue
        groups.setdefault((m["run"], m["checkpoint"], m.get("variant", "")), []).append(label)
    out = []
    for (run, ckpt, variant), labels in groups.items():
        if len(labels) < 2:
            continue
        protos = {}
        for proto in results[labels[0]]["protocols"]:
            ps = [results[a]["protocols"][proto] for a in labels]
            means, medians = [p["mean"] for p in ps], [p["median"] for p in ps]
            mean, half = mean_ci95([v for v in means if np.isfinite(v)])
            protos[proto] = dict(seeds=len(ps), seed_means=means, seed_medians=medians, mean=mean,
                                 ci95=half, median_of_medians=float(np.nanmedian(medians)),
                                 tests=sum(p["n"] for p in ps),
                                 broken=sum(p.get("nonfinite", 0) + p.get("implausible", 0) for p in ps))
        out.append(dict(run=run, checkpoint=ckpt, variant=variant, agents=labels, protocols=protos))
    return out


def _over_seeds_lines(results: dict) -> list[str]:
    groups = over_seeds(results)
    if not groups:
        return []
    lines = ["", "## Over training seeds", "",
             "Each seed's mean standing time, then their mean with its 95 % confidence interval "
             "(Student's t over seeds) and the median of the seeds' medians.", "",
             "| run | checkpoint | variant | protocol | seeds | seed means | mean +- 95 % CI | median | tests | broken |",
             "|---|---|---|---|---:|---|---|---:|---:|---:|"]
    for g in groups:
        for proto, p in g["protocols"].items():
            sm = ", ".join(f"{v:.2f}" for v in p["seed_means"])
            lines.append(f"| {g['run']} | {g['checkpoint']} | {g['variant'] or '-'} | {proto} | {p['seeds']} | "
                         f"{sm} | {p['mean']:.2f} +- {p['ci95']:.2f} | {p['median_of_medians']:.2f} | "
                         f"{p['tests']} | {p['broken']} |")
    return lines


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
                     f"{'-' if meta['train_seed'] is None else meta['train_seed']}{seed_index(meta)}, {meta['n_tests']} tests, {meta['wall_s']:.1f} s on {meta['device']}")
    lines += _over_seeds_lines(results)
    return "\n".join(lines) + "\n"
