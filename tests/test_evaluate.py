"""Evaluation protocols, figures, video and motion export from a smoke-trained agent."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture.learn import checkpoint as ck
from mjx_posture.eval import export
from mjx_posture.sim.env import Scenario, make_env
from mjx_posture.eval.trials import (PAPER_TEST_SEEDS, Evaluator, TrialSet, build_trials,
                                markdown, mean_ci95, over_seeds, record_episode, summarise,
                                trial_key)
from mjx_posture.sim.model_facts import COORDINATES


# The evaluation horizon of every test here (the CLI's --horizon too): one compiled
# evaluator per agent interface. At 3 s the smoke agent's env is the constant-excitation
# tests' env below, so they share its traced physics as well.
HORIZON = 3.0


@pytest.fixture(scope="module")
def policy(smoke_run):
    out, cfg = smoke_run
    agent, actors, norm, cfg, meta = ck.load_policy(out, "best_median10")
    pick = lambda t: jax.tree_util.tree_map(lambda x: jnp.asarray(x[0]), t)  # noqa: E731
    env = make_env(cfg.env, time_limit=HORIZON)
    return env, agent, pick(actors), pick(norm)


# The recorded example episode: a 2 cm drop for 3 s, as ``evaluate --episode-seconds 3``
# and ``render --seconds 3`` record it. record_episode compiles the scenario and length
# into its program: with one scenario every recording here is one compiled program
# (loaded from the compilation cache after the first).
EPISODE_DROP, EPISODE_SECONDS = 0.02, 3.0


def episode_scenario():
    return Scenario.make(drop_height=EPISODE_DROP, time_limit=EPISODE_SECONDS)


def record(policy, key):
    env, agent, actor, norm = policy
    return record_episode(env, agent, actor, norm, episode_scenario(), key,
                          int(round(EPISODE_SECONDS / env.dt)))


@pytest.fixture(scope="module")
def episode(policy):
    return record(policy, jax.random.PRNGKey(PAPER_TEST_SEEDS[0]))


def subset(ts: TrialSet, idx) -> TrialSet:
    return TrialSet(*[[v[i] for i in idx] if isinstance(v, list) else v[idx]
                     for v in dataclasses.astuple(ts)])


def test_protocol_definitions():
    ts = build_trials(["drop", "noise", "incline", "oblique"], per_condition=2)
    assert set(ts.seed) == set(PAPER_TEST_SEEDS)
    drops = ts.drop[np.array(ts.protocol) == "drop"]
    assert drops.min() >= 0.0 and drops.max() <= 0.10
    noise = np.array(ts.protocol) == "noise"
    assert set(np.round(ts.obs_sigma[noise], 3)) == {0, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64}
    assert np.all(ts.drop[noise] == 0.06)
    inc = np.array(ts.protocol) == "incline"
    assert np.rad2deg(np.abs(np.concatenate([ts.incline_forward[inc], ts.incline_lateral[inc]]))).max() <= 10 + 1e-9
    obl = np.array(ts.protocol) == "oblique"
    assert np.rad2deg(np.abs(ts.incline_forward[obl])).max() <= 2.5 + 1e-9
    with pytest.raises(ValueError, match="unknown protocol 'stairs'"):
        build_trials(["stairs"])


def test_standing_duration_exact_and_batch_independent(policy, episode):
    env, agent, actor, norm = policy
    ev = Evaluator(env, agent, horizon=HORIZON)  # CPU default: one test per block
    tests = build_trials(["drop", "incline"], 1, (10638,))
    i = 2  # the 2-3 cm bin, dropped from exactly 2 cm: the recorded episode's scenario
    assert tests.protocol[i] == "drop" and EPISODE_DROP <= tests.drop[i] < EPISODE_DROP + 0.01
    tests.drop[i] = EPISODE_DROP
    st, broken = ev.standing_times(actor, norm, tests)
    assert np.all(broken == 0)
    # Exact multiples of the control step.
    np.testing.assert_allclose(st / env.dt, np.round(st / env.dt), atol=1e-4)
    # The same tests alone, or in another order, give the same durations.
    idx = np.array([7, 2, 13, 0])
    np.testing.assert_array_equal(ev.standing_times(actor, norm, subset(tests, idx))[0], st[idx])
    # It is the step at which the body first fell (pelvis below 0.6 m, or rolled past
    # termination_roll_deg) in the recorded episode (of test i's key, falling within its
    # EPISODE_SECONDS).
    ep = record(policy, trial_key(tests.protocol[i], tests.condition[i], tests.seed[i], tests.draw[i]))
    assert ep["fell"]
    assert ep["time"][-1] == pytest.approx(st[i], abs=1e-6)
    h, roll = ep["pelvis_height"], np.rad2deg(ep["pelvis_roll"])
    limit = env.config.termination_roll_deg
    assert (h[-1] < 0.6 or roll[-1] > limit) and np.all(h[:-1] >= 0.6) and np.all(roll[:-1] <= limit)


# Constant excitations u, as the shipped linear feedback controller with no feedback
# (W = 0) and b = logit(u): on the default env at 3 s in blocks of 10, this is the program
# test_controllers' shipped-controller test compiles (loaded from the compilation cache
# here instead of compiled again).
CONST_BLOCK = 10


@pytest.fixture(scope="module")
def const_evaluator():
    from mjx_posture.learn import controllers

    ctrl = controllers.pretrained()[0]  # its standing reference is part of the program
    return Evaluator(make_env(time_limit=HORIZON), ctrl, horizon=HORIZON,
                     block=CONST_BLOCK)


def const(ev, u: float) -> dict:
    """``ev``'s controller's parameters for excitation ``u`` everywhere: no feedback, b =
    logit(u), which is -inf at 0 and NaN for NaN."""
    with np.errstate(divide="ignore"):
        return ev.agent.init(u)


def test_zero_excitation_falls_in_every_protocol(const_evaluator):
    tests = build_trials(["drop", "noise", "incline", "oblique"], 1, (12190,))
    st, broken = const_evaluator.standing_times(const(const_evaluator, 0.0), None, tests)
    assert np.all(st < HORIZON), st
    assert np.all(broken == 0)
    obs = const_evaluator.env.reset(jax.random.PRNGKey(0)).obs
    assert float(jnp.max(const_evaluator.agent.policy(const(const_evaluator, 0.0), None, obs))) == 0.0  # exactly


def test_sharded_evaluation_matches(const_evaluator):
    """Blocks split over 4 (conftest's host) devices give the one-device durations; the
    one-device side is the module's compiled evaluator."""
    env, agent = const_evaluator.env, const_evaluator.agent
    trials = build_trials(["drop"], 1, (10638,))
    u = const(const_evaluator, 0.05)
    one = const_evaluator.standing_times(u, None, trials)[0]
    four = Evaluator(env, agent, horizon=HORIZON, block=4, devices=4).standing_times(u, None, trials)[0]
    np.testing.assert_allclose(four, one, atol=0.0101)  # at most one control step apart
    with pytest.raises(ValueError, match="--devices 4: --block 6 cannot be split evenly over 4 devices"):
        Evaluator(env, agent, horizon=HORIZON, block=6, devices=4)


def const_seeds(ev, us) -> dict:
    """A run's stacked training seeds (as an ES run stores them): seed i excites at us[i]."""
    return jax.tree_util.tree_map(lambda *x: np.stack(x), *[const(ev, u) for u in us])


# Two seeds that end differently in the same blocks: falls, and a blow-up at once. The
# CLI test below skips a third seed between them: the same 2-seed compiled program.
SEED_EXCITATIONS = (0.05, np.nan)


def test_seed_batched_evaluation_matches_the_per_seed_loop(const_evaluator):
    """Every seed of a stack in one compiled call per block gives each seed's own standing
    times and broken codes, bit for bit on a CPU (so far: here at 10 tests per block, and
    by hand at one per block for a 3-seed trained run and over 4 host devices)."""
    tests = build_trials(["drop"], 1, (12190,))
    st, broken = const_evaluator.standing_times_seeds(
        const_seeds(const_evaluator, SEED_EXCITATIONS), None, tests)
    assert st.shape == broken.shape == (len(SEED_EXCITATIONS), len(tests))
    for i, u in enumerate(SEED_EXCITATIONS):
        one, one_broken = const_evaluator.standing_times(const(const_evaluator, u), None, tests)
        np.testing.assert_array_equal(st[i], one)
        np.testing.assert_array_equal(broken[i], one_broken)
    assert np.all(broken[0] == 0) and np.all(broken[1] == 1)  # the seeds did not mix
    assert np.all(st[0] > 0.5) and np.allclose(st[1], const_evaluator.env.dt)


def test_evaluate_run_batches_seeds_on_request(const_evaluator, monkeypatch, capsys):
    """``--batch-seeds on`` gives the per-seed loop's results, labels and skipped seeds,
    and says so in each seed's meta; ``auto`` batches on a GPU only. (And the CLI refuses
    a negative ``--episode-seconds``.)"""
    from mjx_posture.config import EnvConfig
    from mjx_posture.eval import evaluate

    for option, gpu, cpu in (("auto", True, False), ("on", True, True), ("off", False, False)):
        assert (evaluate.batch_seeds(option, "gpu"), evaluate.batch_seeds(option, "cpu")) == (gpu, cpu)
    with pytest.raises(ValueError, match="--batch-seeds 'yes': expected auto, on or off"):
        evaluate.batch_seeds("yes", "cpu")
    with pytest.raises(SystemExit):
        evaluate.parse_args(["--run", "r", "--out", "o", "--batch-seeds", "yes"])
    assert capsys.readouterr().err.count("invalid choice: 'yes'") == 1
    with pytest.raises(SystemExit):
        evaluate.parse_args(["--run", "r", "--out", "o", "--episode-seconds", "-1"])
    assert "--episode-seconds -1: must be >= 0 (0: no example episode)" in capsys.readouterr().err

    # A 3-seed ES-style run whose seed 1 recorded no checkpoint value, through the module's
    # evaluator (tracing its programs again would cost more than the rollouts) and with
    # no example episode.
    actors = const_seeds(const_evaluator, (SEED_EXCITATIONS[0], 0.0, SEED_EXCITATIONS[1]))
    monkeypatch.setattr(evaluate, "load_agent", lambda run, ck: (
        const_evaluator.agent, actors, None, EnvConfig(), 7, {"value": [1.0, -np.inf, 2.0]}))

    def evaluator(env, agent, horizon, block, devices, cache=None):
        assert (horizon, block, devices, cache) == (HORIZON, CONST_BLOCK, 1, None)
        return const_evaluator

    monkeypatch.setattr(evaluate, "Evaluator", evaluator)
    monkeypatch.setattr(evaluate, "record_episode", lambda *a, **k: {})
    results = {}
    for option in ("off", "on"):
        args = evaluate.parse_args(["--run", "r", "--out", "o", "--protocol", "drop",
                                    "--per-condition", "1", "--seeds", "12190", "--horizon",
                                    str(HORIZON), "--block", str(CONST_BLOCK), "--batch-seeds", option])
        results[option] = evaluate.evaluate_run(args.run, "best", ["drop"], args, "r")[0]
    assert "r: seed 1 has no 'best' point; skipped" in capsys.readouterr().err
    off, on = results["off"], results["on"]
    assert list(off) == list(on) == ["r#0", "r#2"]
    for label in off:
        assert json.dumps(on[label]["protocols"]) == json.dumps(off[label]["protocols"])  # NaN too
        a, b = dict(off[label]["meta"]), dict(on[label]["meta"])
        assert b.pop("batched_seeds") == 2 and "batched_seeds" not in a
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b


def test_broken_simulation_is_never_standing_time(const_evaluator):
    """A blow-up (NaN excitations) ends the test at once, is counted, and never enters
    the statistics."""
    tests = build_trials(["drop"], 1, (12190,))
    st, broken = const_evaluator.standing_times(const(const_evaluator, np.nan), None, tests)
    assert np.all(broken == 1), broken  # every test: non-finite on its first step
    assert np.allclose(st, const_evaluator.env.dt)
    summary = summarise(tests, st, broken)["drop"]
    assert summary["nonfinite"] == len(tests) and summary["implausible"] == 0
    assert np.isnan(summary["mean"])
    cond = next(iter(summary["conditions"].values()))
    assert cond["standing"] == [None] * cond["n"] and cond["nonfinite"] == cond["n"]
    md = markdown({"nan": dict(protocols={"drop": summary}, meta=dict(
        run="r", checkpoint="c", train_seed=0, n_tests=len(tests), wall_s=0.0, device="cpu"))},
        HORIZON)
    assert "broken" in md and f" / {cond['n']} |" in md


def test_training_seeds_are_summarised_with_a_confidence_interval():
    """A run's seeds (and each sweep variant's seeds) pooled per protocol: the mean of the
    seeds' means with Student's t interval, the median of their medians, broken summed."""
    tests = build_trials(["drop"], 1, (12190,))
    n = len(tests)

    def agent(times, s, variant="", broken=0):
        b = np.zeros(n, int)
        b[:broken] = 1
        meta = dict(run="r", checkpoint="latest", train_seed=7, seed_index=s, n_seeds=6,
                    agent=f"{variant}, seed {s}" if variant else "", variant=variant, n_tests=n,
                    wall_s=0.0, device="cpu")
        return dict(protocols=summarise(tests, np.full(n, times), b), meta=meta)

    results = {f"r#{s}": agent(t, s) for s, t in enumerate([10.0, 20.0, 30.0])}
    results.update({f"r#{s + 3}": agent(5.0, s, "ddpg.anchor_weight=3", broken=int(s == 1)) for s in range(3)})
    plain, swept = over_seeds(results)
    p = plain["protocols"]["drop"]
    assert plain["variant"] == "" and p["seeds"] == 3 and p["seed_means"] == [10.0, 20.0, 30.0]
    assert p["mean"] == pytest.approx(20.0) and p["ci95"] == pytest.approx(4.303 * 10.0 / np.sqrt(3))
    assert p["median_of_medians"] == 20.0 and p["tests"] == 3 * n and p["broken"] == 0
    q = swept["protocols"]["drop"]
    assert swept["variant"] == "ddpg.anchor_weight=3" and q["broken"] == 1 and q["ci95"] == 0.0
    assert "Over training seeds" in markdown(results, 5.0) and "20.00 +- 24.84" in markdown(results, 5.0)
    assert np.isnan(mean_ci95([1.0])[1])


def test_mot_file_is_a_valid_opensim_motion(episode, tmp_path):
    path = export.write_mot(tmp_path / "ep.mot", episode)
    header, cols, data = export.read_mot(path)
    assert path.read_text().splitlines()[0]  # the name line
    assert header["version"] == "1" and header["inDegrees"] == "yes"
    assert int(header["nRows"]) == len(episode["time"]) == data.shape[0]
    assert int(header["nColumns"]) == len(cols) == data.shape[1] == 15
    assert cols == ["time"] + list(COORDINATES)
    np.testing.assert_allclose(data[:, 0], episode["time"], atol=1e-7)
    q = export.coordinates(episode)
    j = COORDINATES.index("knee_angle_r")
    np.testing.assert_allclose(data[:, 1 + j], np.rad2deg(q[:, j]), atol=1e-5)  # degrees
    j = COORDINATES.index("pelvis_ty")
    np.testing.assert_allclose(data[:, 1 + j], q[:, j], atol=1e-6)  # metres
    assert 0.5 < data[0, 1 + j] < 1.1
    try:
        import opensim
    except ImportError:
        return
    opensim.Logger.setLevelString("error")
    table = opensim.TimeSeriesTable(str(path))
    assert table.getNumRows() == data.shape[0]
    assert list(table.getColumnLabels()) == list(COORDINATES)
    assert table.getTableMetaDataAsString("inDegrees") == "yes"


def test_npz_export(episode, tmp_path):
    path = export.write_npz(tmp_path / "ep.npz", episode)
    z = np.load(path)
    n = len(episode["time"])
    assert z["body_pos"].shape == (n, 14, 3) and z["activation"].shape == (n, 22)
    assert z["grf_vertical"].shape == (n, 2) and z["coordinates"].shape == (n, 14)
    assert bool(z["fell"]) == episode["fell"]


def test_evaluate_and_render_cli(smoke_run, tmp_path):
    from mjx_posture.eval import evaluate, render

    run, _ = smoke_run
    out = tmp_path / "eval"
    # HORIZON and the 3 s episode: the same compiled functions as the fixtures above
    # (loaded from the compilation cache instead of compiled again), render's too.
    assert evaluate.main(["--run", str(run), "--protocol", "all", "--horizon", str(HORIZON),
                          "--per-condition", "1", "--seeds", "10638", "--episode-seconds",
                          str(EPISODE_SECONDS), "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    agent = next(iter(res))
    assert set(res[agent]["protocols"]) == {"drop", "noise", "incline", "oblique"}
    for stat in ("mean", "median", "min", "max"):
        assert stat in res[agent]["protocols"]["drop"]
    assert "| drop | all |" in (out / "results.md").read_text()
    for fig in ("standing_per_agent.png", "noise.png", "drop.png", "incline.png",
                f"activation_{agent}.png", f"coordinator_{agent}.png"):
        assert (out / fig).stat().st_size > 5000, fig
    assert (out / f"{agent}_episode.mot").is_file() and (out / f"{agent}_episode.npz").is_file()
    video = tmp_path / "v.mp4"
    assert render.main(["--run", str(run), "--drop", str(EPISODE_DROP), "--seconds", str(EPISODE_SECONDS),
                        "--width", "160", "--height", "120", "--out", str(video)]) == 0
    import imageio.v2 as imageio

    reader = imageio.get_reader(video)
    first = reader.get_data(0)
    assert reader.count_frames() >= 15 and first.shape == (120, 160, 3)
    assert np.std(first) > 5  # an actual picture, not a blank frame
    reader.close()


def test_missing_checkpoint_and_unknown_protocol(smoke_run, tmp_path):
    from mjx_posture.eval import evaluate, render

    run, _ = smoke_run
    with pytest.raises(SystemExit, match=r"no checkpoint 'nope'; available: .*best_median10"):
        evaluate.main(["--run", str(run), "--checkpoint", "nope", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match=r"unknown \['stairs'\]; allowed: all, drop, noise"):
        evaluate.main(["--run", str(run), "--protocol", "stairs", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="not a training run"):
        evaluate.main(["--run", str(tmp_path), "--out", str(tmp_path)])
    # --compare takes RUN or RUN:CHECKPOINT; each agent's checkpoint is checked.
    with pytest.raises(SystemExit, match=r"no checkpoint 'nope'; available: .*best_median10"):
        evaluate.main(["--compare", str(run), f"{run}:nope", "--out", str(tmp_path)])
    agents = evaluate.agents_from([str(run), f"{run}:refine_best_reward"], "best_median10")
    assert [(a[1], a[2]) for a in agents] == [("best_median10", run.name),
                                            ("refine_best_reward", f"{run.name}:refine_best_reward")]
    with pytest.raises(SystemExit, match="named twice"):
        evaluate.agents_from([str(run), str(run)], "best_median10")
    with pytest.raises(SystemExit, match=r"no checkpoint 'nope'; available"):
        render.main(["--run", str(run), "--checkpoint", "nope", "--out", str(tmp_path / "x.mp4")])


def test_the_shipped_agent_stands_on_a_fresh_install(tmp_path, capsys):
    # The package's own agent (mjx_posture.eval.pretrained): no run, no training. HORIZON
    # and the 3 s episode, as above: the same compiled programs (the same networks).
    from mjx_posture.eval import evaluate, pretrained, render

    assert "clone_es" in pretrained.available()
    out = tmp_path / "pre"
    assert evaluate.main(["--pretrained", "--protocol", "drop", "--horizon", str(HORIZON), "--per-condition", "1",
                          "--seeds", "10638", "--episode-seconds", str(EPISODE_SECONDS), "--no-figures",
                          "--strict", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())["pretrained:clone_es"]
    drop = res["protocols"]["drop"]
    assert drop["min"] == HORIZON and drop.get("nonfinite", 0) == 0 and drop.get("implausible", 0) == 0
    assert res["meta"]["checkpoint"] == "pretrained:clone_es"
    video = tmp_path / "pre.mp4"
    assert render.main(["--pretrained", "--drop", str(EPISODE_DROP), "--seconds", str(EPISODE_SECONDS),
                        "--width", "160", "--height", "120", "--out", str(video)]) == 0
    assert "stood" in capsys.readouterr().out
    with pytest.raises(SystemExit, match=r"no pretrained agent 'nope'; available: clone_es"):
        evaluate.main(["--pretrained", "nope", "--out", str(tmp_path)])
    # Exactly the cloned run's parameters.
    agent, actors, norm, cfg, meta = pretrained.load()
    assert jax.tree_util.tree_leaves(actors)[0].shape[0] == 1 and norm.mean.shape == (1, 169)
    assert meta["source_checkpoint"] == "imitation" and "DAgger" in meta["note"]


@pytest.mark.parametrize("name, clone_name, estimator", [
    ("iterative_refined", "clone_es", "none"), ("iterative_refined_kin", "clone_kin", "kinematic")])
def test_the_shipped_rl_agents_are_anchored_iterative_refined(name, clone_name, estimator):
    # iterative_refined and iterative_refined_kin (issue 12): the paper's iterative
    # schedule and refinement, trained by DDPG from a clone with the actor anchored to it
    # (the second under perception noise, reading the fitted pose, as its clone does).
    # Its networks are the clone's; its normaliser is the clone's, untouched (the recipe
    # never trains 'normalizer'); its excitations moved from the clone's, but only within
    # the anchor's reach. Its standing is RESULTS.md's (the CPU evaluation of the
    # README's command).
    from mjx_posture.eval import pretrained

    assert {clone_name, name} <= set(pretrained.available())
    agent, actors, norm, cfg, meta = pretrained.load(name)
    _, clone, clone_norm, clone_cfg, _ = pretrained.load(clone_name)
    assert meta["source_checkpoint"] == "refine_best_reward" and "Iterative Refined" in meta["note"]
    assert cfg.network == clone_cfg.network and cfg.ddpg.anchor_weight > 0
    assert cfg.env.obs_estimator == clone_cfg.env.obs_estimator == estimator
    assert jax.tree_util.tree_structure(actors) == jax.tree_util.tree_structure(clone)
    np.testing.assert_array_equal(norm.mean, clone_norm.mean)
    np.testing.assert_array_equal(norm.var, clone_norm.var)
    one = lambda t: jax.tree_util.tree_map(lambda x: x[0], t)
    rng = np.random.default_rng(0)
    sd = np.sqrt(clone_norm.var[0])
    obs = (clone_norm.mean[0] + 0.5 * sd * rng.standard_normal((256, sd.size))).astype(np.float32)
    moved = agent.policy(one(actors), one(norm), obs) - agent.policy(one(clone), one(clone_norm), obs)
    rms = float(jnp.sqrt(jnp.mean(moved ** 2)))
    assert 1e-4 < rms < 0.05, rms  # 0.019 for both shipped files


def test_the_passive_body_is_the_reference(tmp_path):
    # --passive: every excitation 0, no run. The reference row every standing time is read
    # against: it falls well inside the horizon, on flat ground and on an incline, and no
    # test of it breaks.
    from mjx_posture.eval import evaluate

    out = tmp_path / "passive"
    assert evaluate.main(["--passive", "--protocol", "drop,incline", "--horizon", str(HORIZON),
                          "--per-condition", "1", "--seeds", "10638", "--block", str(CONST_BLOCK),
                          "--episode-seconds", "0", "--no-figures", "--strict", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())["passive"]
    for proto in ("drop", "incline"):
        r = res["protocols"][proto]
        assert r["max"] < 1.5 and r["nonfinite"] == 0 and r["implausible"] == 0, (proto, r)
    assert res["meta"]["checkpoint"] == "passive" and res["meta"]["n_tests"] == 10 + 6
    with pytest.raises(SystemExit):  # one agent source at a time
        evaluate.parse_args(["--passive", "--pretrained", "--out", str(tmp_path)])


def test_a_killed_evaluation_resumes_from_its_finished_blocks(tmp_path, monkeypatch):
    # The passive body's drop protocol (10 tests) in blocks of 4: 3 blocks, each kept in
    # OUT/.blocks as it finishes. Killed before results.json, the blocks stay; --resume
    # reads them back instead of running them (one is marked to show it), and the folder
    # goes once results.json is written. Without --resume nothing is read back.
    from mjx_posture.eval import evaluate

    out = tmp_path / "p"
    argv = ["--passive", "--protocol", "drop", "--horizon", str(HORIZON), "--per-condition", "1",
            "--seeds", "10638", "--block", "4", "--episode-seconds", "0", "--no-figures", "--out", str(out)]

    def killed(*a, **k):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(evaluate, "_write_results", killed)
        with pytest.raises(KeyboardInterrupt):
            evaluate.main(argv)
    blocks = sorted((out / ".blocks").glob("*.npz"))
    assert len(blocks) == 3 and not (out / "results.json").exists()
    with np.load(blocks[0]) as f:
        standing, code = f["standing"], f["code"]
    np.savez(blocks[0], standing=standing + 100.0, code=code)

    def standing_of(res):
        return [v for c in res["protocols"]["drop"]["conditions"].values() for v in c["standing"]]

    assert evaluate.main(argv + ["--resume"]) == 0
    res = json.loads((out / "results.json").read_text())["passive"]
    assert res["meta"]["resumed_blocks"] == 3 and not (out / ".blocks").exists()
    marked = standing_of(res)
    assert sum(v > 100 for v in marked) == 4  # the marked block's four tests
    assert evaluate.main(argv) == 0
    res = json.loads((out / "results.json").read_text())["passive"]
    fresh = standing_of(res)
    assert "resumed_blocks" not in res["meta"] and max(fresh) < 1.5
    assert sorted(v - 100 if v > 100 else v for v in marked) == pytest.approx(sorted(fresh), abs=1e-5)  # float32 + 100


def test_shipping_an_agent_keeps_its_parameters_exactly(smoke_run, tmp_path, capsys):
    from mjx_posture.eval import pretrained

    run, _ = smoke_run
    f = pretrained.export(f"{run}:best_median10", "mine", note="a smoke agent", directory=tmp_path)
    agent, actors, norm, cfg, meta = pretrained.load(f)
    _, want, want_norm, want_cfg, _ = ck.load_policy(run, "best_median10")
    for a, b in zip(jax.tree_util.tree_leaves(actors), jax.tree_util.tree_leaves(want)):
        np.testing.assert_array_equal(a, np.asarray(b)[:1])
    np.testing.assert_array_equal(norm.var, np.asarray(want_norm.var)[:1])
    assert cfg.network == want_cfg.network and cfg.num_seeds == 1
    assert meta["note"] == "a smoke agent" and meta["checkpoint"] == "pretrained:mine"
    with pytest.raises(ValueError, match=r"--seed-index 3: .* has seeds 0..0"):
        pretrained.export(f"{run}:best_median10", "x", seed_index=3, directory=tmp_path)
    assert pretrained.main(["--list"]) == 0
    assert "clone_es: runs/bc2:imitation" in capsys.readouterr().out


def test_shipping_the_best_seed_of_an_evaluation(smoke_run, tmp_path, capsys):
    from mjx_posture.eval import pretrained

    run, _ = smoke_run
    source = f"{run}:best_median10"

    def result(run, i, mean, broken=0):
        return dict(meta=dict(run=str(run), checkpoint="best_median10", seed_index=i),
                    protocols=dict(noise=dict(mean=mean, nonfinite=broken, implausible=0)))

    res = {"s#0": result(run, 0, 2.0), "s#1": result(run, 1, 9.0, broken=1), "s#2": result(run, 2, 5.0),
           "s#3": result(run, 3, 5.0), "other": result("runs/elsewhere", 0, 99.0)}
    f = tmp_path / "results.json"
    f.write_text(json.dumps(res))
    # Seed 1 stood longest but broke once; 2 and 3 tie, the lower index wins; another run's
    # agents are not candidates.
    assert pretrained.best_seed(f, source, "noise") == (2, 5.0)
    with pytest.raises(ValueError, match=r"--by drop: .* on noise only"):
        pretrained.best_seed(f, source, "drop")
    with pytest.raises(ValueError, match="holds no evaluation of it"):
        pretrained.best_seed(f, f"{run}:refine_best_reward", "noise")
    f.write_text(json.dumps({"s": result(run, 0, 2.0)}))  # the smoke run has one seed
    assert pretrained.main(["--from", source, "--name", "best", "--best-in", str(f), "--by", "noise",
                            "--dir", str(tmp_path)]) == 0
    assert "(seed index 0)" in capsys.readouterr().out
    meta = pretrained.load(tmp_path / "best.npz")[-1]
    assert "best of its seeds on noise" in meta["note"] and meta["seed_index"] == 0
    with pytest.raises(SystemExit, match="go together"):
        pretrained.main(["--from", source, "--name", "x", "--by", "noise", "--dir", str(tmp_path)])


def test_pool_summarises_separate_runs_as_training_seeds(tmp_path):
    """evaluate --pool: PPO's two training seeds, each its own run and evaluation (the
    records in docs/results), become one run's seeds; mismatched tests are refused."""
    from pathlib import Path

    from mjx_posture.eval import evaluate

    docs = Path(__file__).parent.parent / "docs" / "results"
    paths = [docs / "ppo_actor_h200" / "eval_drop60" / "results.json",
             docs / "ppo_actor_s1_h200" / "eval_drop60" / "results.json"]
    out = tmp_path / "pooled"
    assert evaluate.main(["--pool", *map(str, paths), "--name", "ppo", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert sorted(res) == ["ppo#0", "ppo#1"]
    assert res["ppo#1"]["meta"]["source_run"] == "runs/ppo_actor_s1"
    (g,) = json.loads((out / "over_seeds.json").read_text())
    p = g["protocols"]["drop"]
    seed_means = [json.loads(q.read_text())[k]["protocols"]["drop"]["mean"]
                  for q, k in zip(paths, ("ppo_actor", "ppo_actor_s1"))]
    assert p["seeds"] == 2 and p["tests"] == 1000 and p["broken"] == 0
    np.testing.assert_allclose(p["seed_means"], seed_means)
    np.testing.assert_allclose(p["mean"], np.mean(seed_means))
    assert "| ppo | ppo_params | - | drop | 2 |" in (out / "results.md").read_text()
    # The same seed twice, or other tests, are errors that say so.
    with pytest.raises(SystemExit, match=r"training seeds \[1, 1\] repeat"):
        evaluate.main(["--pool", str(paths[1]), str(paths[1]), "--out", str(tmp_path / "x")])
    other = json.loads(paths[1].read_text())
    other["ppo_actor_s1"]["protocols"]["drop"]["conditions"]["drop 0-1 cm"]["n"] = 49
    (tmp_path / "other.json").write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="ran different tests"):
        evaluate.main(["--pool", str(paths[0]), str(tmp_path / "other.json"), "--out", str(tmp_path / "y")])
    with pytest.raises(SystemExit, match="two or more evaluated agents"):
        evaluate.main(["--pool", str(paths[0]), "--out", str(tmp_path / "z")])
    # An older results.json without the variant field pools with one that has it empty.
    old = json.loads(paths[0].read_text())
    del old["ppo_actor"]["meta"]["variant"]
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert evaluate.main(["--pool", str(tmp_path / "old.json"), str(paths[1]), "--out", str(tmp_path / "v")]) == 0
    other["ppo_actor_s1"]["meta"]["horizon"] = 30.0
    (tmp_path / "h30.json").write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="has horizon 30.0"):
        evaluate.main(["--pool", str(paths[0]), str(tmp_path / "h30.json"), "--out", str(tmp_path / "u")])
    # --name names a pooled result only; elsewhere it would be silently ignored.
    with pytest.raises(SystemExit):
        evaluate.parse_args(["--run", "runs/x", "--name", "ppo", "--out", str(tmp_path / "w")])
    assert evaluate.parse_args(["--pool", str(paths[0]), "--out", "o"]).name is None
