"""Feedback controllers and the evolution strategy that tunes them."""

from __future__ import annotations

import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture import config as cfgmod
from mjx_posture.learn import controllers, es
from mjx_posture.eval import evaluate
from mjx_posture.learn.controllers import LinearFeedback
from mjx_posture.sim.env import OBS_GROUPS
from mjx_posture.sim.model import OBS_BODIES


def test_linear_feedback_is_a_policy_around_the_standing_pose(env, tmp_path):
    ref = LinearFeedback.standing_reference(env)
    ctrl = LinearFeedback(ref)
    params = ctrl.init(0.05)
    assert ctrl.num_features == 25 and len(set(ctrl.names)) == 25
    assert sum(x.size for x in jax.tree_util.tree_leaves(params)) == 22 * 25 + 22
    u = ctrl.policy(params, None, jnp.asarray(ref))
    np.testing.assert_allclose(np.asarray(u), 0.05, rtol=1e-5)  # no error, no feedback
    # The pelvis 2 cm forward of the feet (body_pos x of the pelvis) is 0.4 of the
    # balance feature, and moves the excitations through its column of W.
    fwd = ctrl.names.index("pelvis_over_feet_forward")
    obs = jnp.asarray(ref).at[OBS_GROUPS["body_pos"].start + 3 * OBS_BODIES.index("pelvis")].add(0.02)
    f = np.asarray(ctrl.features(obs))
    np.testing.assert_allclose(f[fwd], 0.4, rtol=1e-4)
    assert np.abs(np.delete(f, fwd)).max() < 1e-5
    params = dict(params, W=params["W"].at[:, fwd].set(1.0))
    u2 = ctrl.policy(params, None, jnp.stack([obs, obs]))
    assert u2.shape == (2, 22) and np.all(np.asarray(u2) > 0.05)
    assert np.allclose(np.asarray(ctrl.rollout_fn()(params, obs, None)), np.asarray(u2[0]))
    # Saved and loaded whole; a file of another feature set is refused by name.
    path = controllers.save(tmp_path / "c.npz", ctrl, params, generation=3)
    back, p2, meta = controllers.load(path)
    assert back.names == ctrl.names and int(meta["generation"]) == 3
    np.testing.assert_array_equal(np.asarray(back.policy(p2, None, obs)), np.asarray(u2[0]))
    np.savez(tmp_path / "old.npz", W=np.zeros((22, 48)), b=np.zeros(22), reference=np.zeros(48))
    with pytest.raises(ValueError, match="not a LinearFeedback controller file"):
        controllers.load(tmp_path / "old.npz")


def test_kinematic_estimator_fits_the_pose_and_cuts_the_noise(env, tmp_path):
    import mujoco

    from mjx_posture.sim import estimation
    from mjx_posture.sim import observation as obsmod

    est = estimation.default()  # the one LinearFeedback(ref, 'kinematic') uses
    ref = LinearFeedback.standing_reference(env)
    assert est.rows.sum() == 89  # 13 bodies x (3 + 3) + 11 joint angles
    # Poses well away from standing (0.1 rad per joint, 5 cm), their noise-free
    # observations from MuJoCo's own kinematics: each comes back as it is.
    rng = np.random.default_rng(0)
    m, d = env.mj_model, mujoco.MjData(env.mj_model)
    poses = []
    for _ in range(3):
        d.qpos[:] = np.asarray(est.q_ref) + rng.normal(0.0, 0.1, 14) * np.r_[0.5, 0.5, 0.5, np.ones(11)]
        mujoco.mj_kinematics(m, d)
        pos, rot = obsmod._body_obs(env.info, d.xpos.astype(np.float32), d.xmat.astype(np.float32))
        poses.append(np.concatenate([pos, rot, obsmod._joint_obs(env.info, d.qpos.astype(np.float32)),
                                     rng.normal(0.0, 1.0, ref.size - estimation.POSE_SIZE)]))
    poses = jnp.asarray(np.stack(poses), jnp.float32)
    noisy = jnp.asarray(ref) + 0.02 * jax.random.normal(jax.random.PRNGKey(0), (256, ref.size))
    plain, fused = LinearFeedback(ref), LinearFeedback(ref, "kinematic")
    back, f_all = jax.jit(jax.vmap(lambda o: (est(o), fused.features(o))))(  # one compile
        jnp.concatenate([poses, noisy]))
    back, f_poses, f_noisy = back[:3], f_all[:3], f_all[3:]
    np.testing.assert_allclose(np.asarray(back), np.asarray(poses), atol=3e-5)
    np.testing.assert_array_equal(np.asarray(back)[:, estimation.POSE_SIZE:],
                                  np.asarray(poses)[:, estimation.POSE_SIZE:])
    np.testing.assert_allclose(np.asarray(f_poses), np.asarray(jax.vmap(plain.features)(poses)), atol=1e-3)
    # Under noise the controller's features move far less: four-fold for the balance errors.
    raw = np.sqrt(np.mean(np.asarray(jax.vmap(plain.features)(noisy)) ** 2, axis=0))
    est_f = np.sqrt(np.mean(np.asarray(f_noisy) ** 2, axis=0))
    for name in ("pelvis_over_feet_forward", "pelvis_over_feet_lateral", "pelvis_height"):
        i = plain.names.index(name)
        assert est_f[i] < 0.35 * raw[i], (name, raw[i], est_f[i])
    angles = [i for i, n in enumerate(plain.names) if n.startswith("angle:")]
    assert np.all(est_f[angles] < 0.8 * raw[angles])
    vel = [i for i, n in enumerate(plain.names) if n.startswith("velocity:")]
    np.testing.assert_allclose(est_f[vel], raw[vel], rtol=1e-5)  # not pose: as observed
    # The option is saved with the controller; a file without it (older) reads as observed.
    _, params, _ = controllers.pretrained()
    out = tmp_path / "kin"
    assert controllers.main(["--from", "pretrained", "--estimator", "kinematic", "--out", str(out)]) == 0
    back_ctrl, p2, meta = controllers.load(out / "controller.npz")
    assert back_ctrl.estimator == "kinematic" and str(meta["derived_from"]) == "pretrained"
    np.testing.assert_array_equal(np.asarray(p2["W"]), np.asarray(params["W"]))
    assert controllers.pretrained()[0].estimator == "none"
    with pytest.raises(ValueError, match="estimator: 'kalman' is not one of none, kinematic"):
        LinearFeedback(ref, "kalman")
    # ES with --set obs_estimator=kinematic: the linear controller reads through it and
    # the env does not (no second fit); the actor's env keeps it.
    cfg = cfgmod.replace(cfgmod.EnvConfig(), obs_estimator="kinematic")
    assert es.split_estimator(cfg, linear=True) == ("kinematic", cfgmod.EnvConfig())
    assert es.split_estimator(cfg, linear=False) == ("none", cfg)


def test_es_runs_and_resumes(tmp_path):
    out = tmp_path / "es"
    base = ["--popsize", "4", "--envs-per-member", "2", "--seconds", "0.05", "--out", str(out),
            "--checkpoint-every", "1", "--drop", "0.0", "0.02", "--seconds-start", "0.02",
            "--seeds", "2", "--seed", "5"]
    assert es.main(base + ["--generations", "2"]) == 0
    rows = list(csv.DictReader((out / "es.csv").open()))
    assert [(int(r["generation"]), int(r["seed"])) for r in rows] == [(1, 5), (1, 6), (2, 5), (2, 6)]
    # Nobody falls in 20 ms: the horizon doubles, 0.02 -> 0.04 s (-> 0.05 s, the cap).
    assert [round(float(r["horizon_s"]), 3) for r in rows] == [0.02, 0.02, 0.04, 0.04]
    for r in rows:
        h = float(r["horizon_s"])
        assert h - 1e-3 - 1e-6 <= float(r["fitness_min"]) <= float(r["fitness_max"]) <= h + 2e-3
        assert r["broken"] == "0" and int(r["env_steps"]) >= 5 * 2 * round(h / 0.01)
    first = np.load(out / "controller.npz")
    assert first["W"].shape == (2, 22, 25) and int(first["generation"]) == 2
    assert not np.array_equal(first["W"][0], first["W"][1])  # two searches, not one twice
    # evaluate takes every seed of the run
    agent, actors, *_ = evaluate.load_agent(out, "ignored")
    np.testing.assert_array_equal(actors["W"], first["W"])
    with pytest.raises(SystemExit, match="already holds an ES run"):
        es.main(base + ["--generations", "3"])
    with pytest.raises(SystemExit, match="holds 2 seed"):
        es.main(base[:-4] + ["--generations", "3", "--resume"])
    assert es.main(base + ["--generations", "3", "--resume"]) == 0
    rows = list(csv.DictReader((out / "es.csv").open()))
    assert [int(r["generation"]) for r in rows] == [1, 1, 2, 2, 3, 3]
    assert round(float(rows[-1]["horizon_s"]), 3) == 0.05  # the resumed horizon, capped
    assert not np.array_equal(np.load(out / "controller.npz")["W"], first["W"])  # it moved
    with pytest.raises(SystemExit, match="--resume: no checkpoint 'latest'"):
        es.main(base + ["--generations", "1", "--resume", "--out", str(tmp_path / "none")])
    with pytest.raises(SystemExit, match="popsize must be even"):
        es.main(base[:1] + ["5"] + base[2:] + ["--out", str(tmp_path / "odd")])
    # --init: both searches start from the shipped controller; Adam's first step moves
    # each parameter by at most its step size (0.05).
    _, shipped, _ = controllers.pretrained()
    warm = tmp_path / "warm"
    assert es.main(base + ["--generations", "1", "--init", "pretrained", "--out", str(warm)]) == 0
    got = np.load(warm / "controller.npz")
    for k in ("W", "b"):
        step = np.abs(got[k] - np.asarray(shipped[k])[None])
        assert step.max() <= 0.05 + 1e-4 and step.max() > 0, k
    assert json.loads((warm / "es.json").read_text())["init"] == "pretrained"
    with pytest.raises(SystemExit, match="give one of them"):
        es.main(base + ["--init", "pretrained", "--actor", "pretrained", "--out", str(tmp_path / "x")])
    with pytest.raises(SystemExit, match="error: .*nope.npz"):
        es.main(base + ["--init", str(tmp_path / "nope.npz"), "--out", str(tmp_path / "y")])


class _Constant:
    """A controller of two constant excitations, for ES on the toy env."""

    def init(self):
        return {"u": jnp.full((2,), 0.5)}

    def policy(self, params, norm, obs, details=False):
        return jnp.broadcast_to(params["u"], obs.shape[:-1] + (2,))


def test_es_scores_a_broken_episode_zero_and_counts_it():
    """A member whose episode breaks (here: NaN excitations) scores 0, counted as broken;
    on a toy env, so that nothing heavy compiles."""
    from mjx_posture.sim.toy_env import PointReach

    class BreakingReach(PointReach):
        def _step(self, state, action):
            new = super()._step(state, action)
            bad = jnp.any(jnp.isnan(action)).astype(jnp.float32)
            return new.replace(done=jnp.maximum(new.done, bad),
                               info=dict(new.info, nonfinite=new.info["nonfinite"] + bad))

    opt = es.OpenES(BreakingReach(auto_reset=False), _Constant(), popsize=2, envs_per_member=3, seconds=0.5)
    thetas = jnp.array([[jnp.nan, 0.5], [0.5, 0.5]])
    score, broken, ran = opt.fitness(thetas, jax.random.PRNGKey(1))
    assert np.all(np.asarray(broken[0])) and np.all(np.asarray(score[0]) == 0.0)
    assert not np.any(np.asarray(broken[1])) and np.all(np.asarray(score[1]) > 0.0)
    assert int(ran) >= opt.steps


def test_common_scenarios_give_every_member_the_same_envs():
    """--common-scenarios: member m's env e is scenario e for every m, so equal parameters
    score equally; by default every env draws its own start (PointReach: its position,
    which the reward tie-break sees)."""
    from mjx_posture.sim.toy_env import PointReach

    thetas = jnp.full((3, 2), 0.5)
    key = jax.random.PRNGKey(4)
    kw = dict(popsize=2, envs_per_member=4, seconds=0.3)
    same = es.OpenES(PointReach(auto_reset=False), _Constant(), common_scenarios=True, **kw)
    score, _, _ = same.fitness(thetas, key)
    np.testing.assert_array_equal(score[1:], np.broadcast_to(score[0], (2, 4)))
    assert len(np.unique(np.asarray(score[0]))) == 4  # four different scenarios
    own, _, _ = es.OpenES(PointReach(auto_reset=False), _Constant(), **kw).fitness(thetas, key)
    assert len(np.unique(np.asarray(own))) == 12
    assert es.parse_args(["--common-scenarios"]).common_scenarios
    assert not es.parse_args([]).common_scenarios


def test_shipped_controller_stands_after_every_drop(tmp_path):
    """The ES-tuned controller shipped with the package stands every drop test of 0-10 cm
    (3 s here; 360 s on a GPU, RESULTS.md); a passive body falls within about 1 s. It is
    loaded the way ``evaluate --run`` loads an ES run. (test_evaluate's constant
    excitations run through this same program: 3 s, blocks of 10.)"""
    import json

    from mjx_posture.eval import evaluate
    from mjx_posture.sim.env import make_env

    ctrl, params, meta = controllers.pretrained()
    run = tmp_path / "es"
    run.mkdir()
    controllers.save(run / "controller.npz", ctrl, params, **meta)
    (run / "es.json").write_text(json.dumps({"seed": 7}))
    assert evaluate.is_controller_run(run) and not evaluate.is_ppo_run(run)
    agent, actors, norm, env_cfg, seed, _ = evaluate.load_agent(run, "ignored")
    assert norm is None and seed == 7 and actors["W"].shape == (1, 22, 25)
    tests = evaluate.build_trials(["drop"], 1, (10638,))
    ev = evaluate.Evaluator(make_env(env_cfg, time_limit=3.0), agent, horizon=3.0, block=len(tests))
    st, broken = ev.standing_times(jax.tree_util.tree_map(lambda x: jnp.asarray(x[0]), actors), None, tests)
    assert np.all(broken == 0)
    np.testing.assert_allclose(st, 3.0, atol=1e-4)
    # An ES run of two searches (--seeds 2 --seed 7): each keeps its own training seed.
    two = jax.tree_util.tree_map(lambda x: np.stack([x, x]), params)
    controllers.save(run / "controller.npz", ctrl, two, generation=1, seeds=np.array([7, 8]))
    *_, seed, meta = evaluate.load_agent(run, "ignored")
    assert seed == 7 and meta["train_seeds"] == [7, 8]
