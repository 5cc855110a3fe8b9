"""The drop-test environment: contract, reward, stability, bad input."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from conftest import BATCH, CHUNK, HORIZON
from mjx_posture import OBS_GROUPS, OBS_SIZE, Scenario, make_env, rollout
from mjx_posture.config import ConfigError, EnvConfig, RewardConfig
from mjx_posture.sim import kinematics as kin
from mjx_posture.sim.env import REWARD_TERMS, euler_xyz

T = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # OpenSim -> MuJoCo


def scenarios(n, key, drop=(0.0, 0.10), incline=10.0, time_limit=10.0):
    k1, k2, k3 = jax.random.split(key, 3)
    return Scenario.make(
        drop_height=jax.random.uniform(k1, (n,), minval=drop[0], maxval=drop[1]),
        incline_forward=jnp.deg2rad(jax.random.uniform(k2, (n,), minval=-incline, maxval=incline)),
        incline_lateral=jnp.deg2rad(jax.random.uniform(k3, (n,), minval=-incline, maxval=incline)),
        time_limit=time_limit, shape=(n,))


def test_obs_groups_layout():
    sizes = {k: s.stop - s.start for k, s in OBS_GROUPS.items()}
    assert list(sizes) == ["body_pos", "body_rot", "joint_pos", "joint_vel", "joint_acc",
                           "activation"]
    assert list(sizes.values()) == [42, 42, 21, 21, 21, 22]
    stops = [s.stop for s in OBS_GROUPS.values()]
    starts = [s.start for s in OBS_GROUPS.values()]
    assert starts[0] == 0 and starts[1:] == stops[:-1] and stops[-1] == OBS_SIZE == 169


def test_reset_and_step_jit_and_vmap(env, batched):
    """The default reset, jitted and vmapped, then stepped by the shared batched rollout
    (the vmapped step inside ``lax.scan``: one compiled program for the whole module)."""
    _, roll = batched
    s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), BATCH))
    assert s.obs.shape == (BATCH, 169) and s.reward.shape == (BATCH,) and s.done.shape == (BATCH,)
    _, rec = roll(s, jnp.full((CHUNK, BATCH, 22), 0.05))
    assert rec["obs"].shape == (CHUNK, BATCH, 169)
    assert "standing_time" in rec["metrics"] and rec["metrics"]["standing_time"].shape == (CHUNK, BATCH)
    np.testing.assert_allclose(np.asarray(rec["metrics"]["standing_time"][0]), 0.01, atol=1e-7)
    assert np.all(np.isfinite(np.asarray(rec["obs"][0])))
    # Default scenario: drop 2 +- 2 cm above 0.94 m.
    h0 = np.asarray(s.data.qpos[:, env.info.pelvis_ty_qpos])
    assert h0.min() >= 0.94 - 1e-6 and h0.max() <= 0.98 + 1e-6 and h0.std() > 0.005


def test_reward_equals_paper_equations(env):
    rng = np.random.default_rng(0)
    mg = env.body_weight
    for _ in range(20):
        m = rng.uniform(0, 1, 22)
        H = rng.uniform(0.5, 1.0)
        grf = rng.uniform(0, 1.2 * mg, 2) * (rng.uniform() > 0.2)
        r, terms, pen, both = env.reward(jnp.asarray(m), jnp.asarray(H), jnp.asarray(grf))
        WR, WL = grf / mg
        R_grf = float(grf[0] > 1.0 and grf[1] > 1.0)
        expect = dict(activation=np.sum(m ** 2), height=16 * (H - 0.94) ** 2,
                      foot_left=64 * (1 - WL / 0.65) ** 2, foot_right=64 * (1 - WR / 0.65) ** 2,
                      contact=128 * (1 - R_grf))
        penalty = sum(expect.values())
        assert float(r) == pytest.approx(2 * R_grf - penalty / 273, rel=1e-5, abs=1e-5)
        assert float(pen) == pytest.approx(penalty, rel=1e-5, abs=1e-5)
        assert list(terms) == list(REWARD_TERMS)
        for k, v in expect.items():
            assert float(terms[k]) == pytest.approx(v, rel=1e-5, abs=1e-5), k
        assert float(both) == R_grf


def test_observation_matches_mujoco_kinematics(env, step1):
    s = env.reset_with(jax.random.PRNGKey(1), Scenario.make(drop_height=0.03))
    for _ in range(3):
        s = step1(s, jnp.full(22, 0.2))
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(s.data.qpos)
    mujoco.mj_kinematics(m, d)
    obs = np.asarray(s.obs)
    pos = obs[OBS_GROUPS["body_pos"]].reshape(14, 3)
    rot = obs[OBS_GROUPS["body_rot"]].reshape(14, 3)
    np.testing.assert_allclose(pos[0], 0)  # ground
    np.testing.assert_allclose(rot[0], 0)
    for k, bid in enumerate(env.info.obs_body_ids):
        np.testing.assert_allclose(T @ pos[k + 1], d.xpos[bid], atol=1e-5)
        R = T.T @ d.xmat[bid].reshape(3, 3) @ T
        np.testing.assert_allclose(rot[k + 1], np.asarray(euler_xyz(jnp.asarray(R))), atol=1e-4)
    jp = obs[OBS_GROUPS["joint_pos"]].reshape(7, 3)
    q = {m.joint(i).name: d.qpos[m.jnt_qposadr[i]] for i in range(m.njnt)}
    np.testing.assert_allclose(jp[0], [q["pelvis_tilt"], q["pelvis_list"], q["pelvis_rotation"]], atol=1e-6)
    np.testing.assert_allclose(jp[1], [q["hip_flexion_r"], q["hip_adduction_r"], 0.0], atol=1e-6)
    np.testing.assert_allclose(jp[2], [q["knee_angle_r"], 0, 0], atol=1e-6)
    np.testing.assert_allclose(jp[6], [q["ankle_angle_l"], 0, 0], atol=1e-6)
    np.testing.assert_allclose(obs[OBS_GROUPS["activation"]], np.asarray(s.muscle.activation))
    # The tendons' constant wrap fields are set at reset, not every physics step: still
    # MuJoCo's (and the tree's, which test_kinematics holds to MJX's) after stepping.
    mujoco.mj_tendon(m, d)
    for name in ("ten_wrapadr", "ten_wrapnum"):
        np.testing.assert_array_equal(np.asarray(getattr(s.data._impl, name)), getattr(d, name),
                                      err_msg=name)
    np.testing.assert_array_equal(np.asarray(s.data._impl.wrap_obj),
                                  np.asarray(kin.tendon_constants(env.info.tree)["_impl.wrap_obj"]))


def test_euler_xyz_roundtrip():
    rng = np.random.default_rng(0)
    for _ in range(10):
        a, b, c = rng.uniform(-1.2, 1.2, 3)
        Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
        Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
        np.testing.assert_allclose(np.asarray(euler_xyz(jnp.asarray(Rx @ Ry @ Rz))), [a, b, c], atol=1e-5)


def test_zero_excitation_falls_within_a_few_seconds(env, batched):
    reset_with, roll = batched
    key = jax.random.PRNGKey(5)
    s = reset_with(jax.random.split(key, BATCH), scenarios(BATCH, key, incline=5.0))
    s, rec = roll(s, jnp.zeros((HORIZON, BATCH, 22)))
    term = np.asarray(rec["terminated"])
    assert np.all(term.max(axis=0) == 1.0), "every env must fall within 3 s"
    first = term.argmax(axis=0)
    # The episode ends exactly when the pelvis first goes below 0.6 m or first rolls
    # past termination_roll_deg.
    h = np.asarray(rec["qpos"])[:, :, env.info.pelvis_ty_qpos]
    roll_deg = np.rad2deg(np.asarray(rec["metrics"]["pelvis_roll"]))
    fell = (h < 0.6) | (roll_deg > env.config.termination_roll_deg)
    for e in range(BATCH):
        assert fell[first[e], e] and not np.any(fell[: first[e], e])
    assert np.any(h[first, np.arange(BATCH)] < 0.6)  # the paper's rule still does most
    # standing_time is exact to the control step.
    st = np.asarray(rec["metrics"]["standing_time"])[first, np.arange(BATCH)]
    np.testing.assert_allclose(st, (first + 1) * 0.01, atol=1e-6)


def test_time_limit_truncates_not_terminates(env, batched):
    reset_with, roll = batched
    key = jax.random.PRNGKey(6)
    s = reset_with(jax.random.split(key, BATCH), scenarios(BATCH, key, drop=(0.0, 0.0),
                                                           incline=0.0, time_limit=0.05))
    s, rec = roll(s, jnp.full((CHUNK, BATCH, 22), 0.05))
    trunc = np.asarray(rec["truncated"])
    assert np.all(trunc[4] == 1.0) and np.all(trunc[:4] == 0.0)
    assert np.all(np.asarray(rec["terminated"])[:5] == 0.0)
    assert np.all(np.asarray(rec["done"])[4] == 1.0)


def test_standing_start_reaction_supports_the_body(env, batched):
    """Feet on the ground at rest carry the body weight (both feet, symmetric)."""
    reset_with, roll = batched
    s = reset_with(jax.random.split(jax.random.PRNGKey(0), BATCH), Scenario.make(shape=(BATCH,)))
    s, rec = roll(s, jnp.full((CHUNK, BATCH, 22), 0.05))
    grf = np.asarray(rec["metrics"]["grf_right"]) + np.asarray(rec["metrics"]["grf_left"])
    # Averaged over the first 0.3 s the vertical GRF is the body weight (the COM hardly
    # moves), and both feet carry it equally.
    assert grf[:30].mean(axis=0) == pytest.approx(np.full(BATCH, env.body_weight), rel=0.06)
    np.testing.assert_allclose(np.asarray(rec["metrics"]["grf_right"])[:30],
                               np.asarray(rec["metrics"]["grf_left"])[:30], rtol=1e-3, atol=0.5)
    assert np.all(np.asarray(rec["metrics"]["both_feet"])[:30] == 1.0)


def test_deterministic_for_a_key(env, step1):
    s = env.reset(jax.random.PRNGKey(9))
    a = jax.random.uniform(jax.random.PRNGKey(1), (22,))
    o1 = np.asarray(step1(s, a).obs)
    o2 = np.asarray(step1(env.reset(jax.random.PRNGKey(9)), a).obs)
    np.testing.assert_array_equal(o1, o2)


def test_a_step_leaves_qacc_where_mjx_leaves_it(env, step1):
    """The substep loop does not carry qacc_smooth and qacc_warmstart (each a copy per
    physics step on a GPU): the step sets them once, to the last physics step's qacc, as
    physics_step and MJX's Euler step left them."""
    d = step1(env.reset(jax.random.PRNGKey(2)), jax.random.uniform(jax.random.PRNGKey(3), (22,))).data
    assert np.abs(np.asarray(d.qacc)).max() > 0
    np.testing.assert_array_equal(np.asarray(d.qacc_smooth), np.asarray(d.qacc))
    np.testing.assert_array_equal(np.asarray(d.qacc_warmstart), np.asarray(d.qacc))


def test_physics_is_traced_at_float32_whatever_the_callers_precision(env):
    """On a GPU the default matmul precision lets XLA use TF32; the env pins its own, so
    training (which sets ``matmul_precision``), evaluation and benchmarks step the same
    physics."""
    s = env.reset(jax.random.PRNGKey(0))
    with jax.default_matmul_precision("bfloat16"):
        jaxpr = str(jax.make_jaxpr(env.step)(s, jnp.zeros(22)))
    dots = jaxpr.count("dot_general[")
    assert dots > 0 and jaxpr.count("Precision.HIGHEST, Precision.HIGHEST") == dots


def test_one_env_per_config():
    """make_env gives back the same env for the same config (its jitted step traced once
    per process); a bad config raises every time, never a cached env."""
    env = make_env()
    assert make_env() is env and make_env(EnvConfig()) is env
    assert make_env(time_limit=env.config.time_limit) is env
    other = make_env(time_limit=0.02, drop_height=0.0)
    assert other is not env and other.config.time_limit == 0.02
    assert make_env(time_limit=0.02, drop_height=0.0, auto_reset=True) is not other
    for _ in range(2):
        with pytest.raises(ConfigError, match=r"tendon: 'wobbly' is not one of \['elastic', 'rigid'\]"):
            make_env(tendon="wobbly")


def test_auto_reset_keeps_final_obs():
    env = make_env(auto_reset=True, time_limit=0.02, drop_height=0.0)
    s = env.reset(jax.random.PRNGKey(0))
    s = env.step(s, jnp.zeros(22))
    assert float(s.done) == 0.0 and int(s.info["steps"]) == 1
    s = env.step(s, jnp.zeros(22))
    assert float(s.done) == 1.0 and float(s.info["truncated"]) == 1.0
    assert int(s.info["steps"]) == 0  # already reset
    assert float(s.metrics["standing_time"]) == pytest.approx(0.02)
    assert not np.allclose(np.asarray(s.info["final_obs"]), np.asarray(s.obs))


def test_noise_scenarios(env):
    sc = Scenario.make(obs_sigma=0.1)
    a = np.asarray(env.reset_with(jax.random.PRNGKey(0), sc).obs)
    b = np.asarray(env.reset_with(jax.random.PRNGKey(0), Scenario.make()).obs)
    assert 0.05 < np.std(a - b) < 0.15


def test_rollout_resets_finished_episodes_and_records_steps():
    """reset_done: an env whose episode ended starts a fresh one; keep sees the state
    acted in, the action, the policy's aux and the next state. On the toy env: the loop
    is env-agnostic, and the posture env runs through it in every recorded episode
    (``eval.trials.record_episode``, tests/test_evaluate.py). Through the public name,
    ``from mjx_posture import rollout``."""
    from mjx_posture.sim.toy_env import PointReach

    env = PointReach(horizon=4, auto_reset=False)

    def policy(p, obs, key):
        return jnp.full((2,), p), jax.random.uniform(key)

    keep = lambda t: dict(t=t.state.info["steps"], done=t.next.done, a=t.action, aux=t.aux)  # noqa: E731
    _, rec = rollout(env, policy, 0.3, jax.random.PRNGKey(0), 2, 10, keep=keep, reset_done=True, with_aux=True)
    np.testing.assert_array_equal(np.asarray(rec["t"][:, 0]), [0, 1, 2, 3, 0, 1, 2, 3, 0, 1])
    assert np.asarray(rec["done"])[3].all() and rec["a"].shape == (10, 2, 2)
    assert np.unique(np.asarray(rec["aux"])).size == 20  # a policy key per env and step
    _, rec = rollout(env, policy, 0.3, jax.random.PRNGKey(0), 2, 10, keep=keep, with_aux=True)
    assert np.asarray(rec["t"][-1, 0]) == 9  # without reset_done it runs on past the end
    with pytest.raises(ValueError, match="auto_reset"):
        rollout(PointReach(auto_reset=True), policy, 0.3, jax.random.PRNGKey(0), 2, 3, reset_done=True)


def test_bad_input_is_reported_clearly(env):
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['dorp_height'\].*allowed"):
        make_env(dorp_height=0.1)
    with pytest.raises(ConfigError, match=r"obs_noise.*\[0.0, 1.0\]"):
        make_env(obs_noise=2.0)
    with pytest.raises(ConfigError, match="obs_noise"):
        make_env(obs_noise={"normal": [0.0, 0.1]})  # unbounded normal can go negative
    with pytest.raises(ConfigError, match=r"tendon.*not one of \['elastic', 'rigid'\]"):
        make_env(tendon="springy")
    with pytest.raises(ConfigError, match="substeps"):
        make_env(substeps=0)
    with pytest.raises(ConfigError, match=r"obs_estimator.*not one of \['none', 'kinematic'\]"):
        make_env(obs_estimator="kalman")
    with pytest.raises(ValueError, match=r"action must have shape \(22,\)"):
        env.step(env.reset(jax.random.PRNGKey(0)), jnp.zeros(21))
    assert isinstance(EnvConfig().reward, RewardConfig)


def test_rigid_body_option_reaches_the_step(env, monkeypatch):
    """``rigid_body: mjx`` hands the physics step MJX's generic functions: the smooth
    dynamics without the tree, the contact Jacobians by ``mjx.jac`` and the observation's
    kinematics by ``mjx.kinematics``. Their values are the tree's
    (``test_rigid_body_mjx_steps_like_the_tree``, marked slow); here the env's wiring,
    recorded while tracing its step with the tree's functions in their place (MJX's
    pipeline takes ~25 s to trace on a CPU and 3-4x the tree's compile)."""
    from mujoco import mjx

    from mjx_posture.sim import contact as hc
    from mjx_posture.sim import kinematics as kin
    from mjx_posture.sim import physics

    seen = []
    smooth, contact, kinematics = (physics._smooth_dynamics, hc.sphere_forces_and_slopes,
                                   kin.kinematics)

    def smooth_spy(m, d, tree):
        seen.append(("smooth", tree is None))
        return smooth(m, d, env.info.tree)

    def contact_spy(*args, generic_jacobians=False):
        seen.append(("jac", generic_jacobians))
        return contact(*args)

    def kinematics_spy(m, d):
        seen.append(("obs", True))
        return kinematics(m, d, env.info.tree)

    monkeypatch.setattr(physics, "_smooth_dynamics", smooth_spy)
    monkeypatch.setattr(hc, "sphere_forces_and_slopes", contact_spy)
    monkeypatch.setattr(mjx, "kinematics", kinematics_spy)
    s, u = env.reset(jax.random.PRNGKey(0)), jnp.zeros(22)
    # auto is the tree, on every backend (resolve_rigid_body below).
    for kind, generic in (("tree", False), ("mjx", True), ("auto", False)):
        seen.clear()
        jax.make_jaxpr(make_env(rigid_body=kind)._step)(s, u)
        assert sorted(set(seen)) == sorted({("smooth", generic), ("jac", generic)}
                                           | ({("obs", True)} if generic else set())), (kind, seen)
    with pytest.raises(ConfigError, match=r"rigid_body.*not one of \['auto', 'tree', 'mjx'\]"):
        make_env(rigid_body="brax")
    assert [physics.resolve_rigid_body(k) for k in ("auto", "tree", "mjx")] == ["tree", "tree", "mjx"]
    with pytest.raises(ValueError, match=r"rigid_body must be one of \['auto', 'tree', 'mjx'\]"):
        physics.resolve_rigid_body("brax")


def test_substep_unroll_reaches_the_loop(env):
    """``substep_unroll`` is the unroll of the env step's loop over its physics steps (the
    same physics: ``test_unrolled_substeps_step_like_the_loop``)."""
    import re

    s, u = env.reset(jax.random.PRNGKey(0)), jnp.zeros(22)
    for n in (1, 2):
        jaxpr = str(jax.make_jaxpr(make_env(substep_unroll=n)._step)(s, u))
        assert set(re.findall(r"unroll=\w+", jaxpr)) == {f"unroll={n}"}
    with pytest.raises(ConfigError, match=r"substep_unroll: must be an integer >= 1, got 0"):
        make_env(substep_unroll=0)


def test_unrolled_substeps_step_like_the_loop(env):  # ~20 s on 2 CPU cores
    """40 steps from a 5 cm drop under constant excitation, two physics steps per loop
    iteration: the same physics to float32 rounding."""
    key, u = jax.random.PRNGKey(3), jnp.full(22, 0.3, jnp.float32)

    def run(e):
        s = e.reset_with(key, Scenario.make(drop_height=0.05))
        return jax.jit(lambda s: jax.lax.scan(lambda s, _: (e.step(s, u), None), s, None, 40)[0])(s)

    a, b = run(env), run(make_env(substep_unroll=2))
    np.testing.assert_allclose(np.asarray(b.data.qpos), np.asarray(a.data.qpos), atol=1e-5)
    np.testing.assert_allclose(np.asarray(b.data.qvel), np.asarray(a.data.qvel), atol=1e-3)
    np.testing.assert_allclose(np.asarray(b.muscle.activation), np.asarray(a.muscle.activation), atol=1e-5)
    assert float(b.reward) == pytest.approx(float(a.reward), rel=1e-5)


@pytest.mark.slow  # MJX's pipeline: ~2.5 min of compile on 2 CPU cores; run with -m slow
def test_rigid_body_mjx_steps_like_the_tree(env):
    """40 steps from a 5 cm drop under constant excitation: the same physics with MJX's
    generic functions, to float32 rounding (joint accelerations relative to their size)."""
    key, u = jax.random.PRNGKey(3), jnp.full(22, 0.3, jnp.float32)

    def run(e):
        s = e.reset_with(key, Scenario.make(drop_height=0.05))
        return jax.jit(lambda s: jax.lax.scan(lambda s, _: (e.step(s, u), None), s, None, 40)[0])(s)

    a, b = run(env), run(make_env(rigid_body="mjx"))
    np.testing.assert_allclose(np.asarray(b.data.qpos), np.asarray(a.data.qpos), atol=1e-5)
    np.testing.assert_allclose(np.asarray(b.data.qvel), np.asarray(a.data.qvel), atol=1e-3)
    acc = OBS_GROUPS["joint_acc"]
    np.testing.assert_allclose(np.delete(np.asarray(b.obs), np.r_[acc]), np.delete(np.asarray(a.obs), np.r_[acc]),
                               atol=1e-3)
    # The stiff contact's accelerations carry float32 rounding at ~1 % of their largest
    # (0.065 of 7.2 rad/s^2 here; qvel above, their integral, agrees to 1e-3).
    scale = float(np.abs(np.asarray(a.obs[acc])).max())
    np.testing.assert_allclose(np.asarray(b.obs[acc]), np.asarray(a.obs[acc]), atol=0.02 * scale)
    assert float(b.reward) == pytest.approx(float(a.reward), rel=1e-5)


def test_kinematic_estimator_option_refits_the_noisy_pose(env):
    """``obs_estimator: kinematic``: a noise-free observation is the default env's; under
    noise the pose values move less and the rest is the default's noisy observation."""
    from mjx_posture.sim.estimation import POSE_SIZE

    est_env = make_env(obs_estimator="kinematic")
    key = jax.random.PRNGKey(3)
    clean = env.reset_with(key, Scenario.make(drop_height=0.05)).obs
    np.testing.assert_allclose(np.asarray(est_env.reset_with(key, Scenario.make(drop_height=0.05)).obs),
                               np.asarray(clean), atol=2e-5)
    noisy = env.reset_with(key, Scenario.make(drop_height=0.05, obs_sigma=0.02)).obs
    fitted = est_env.reset_with(key, Scenario.make(drop_height=0.05, obs_sigma=0.02)).obs
    np.testing.assert_array_equal(np.asarray(fitted[POSE_SIZE:]), np.asarray(noisy[POSE_SIZE:]))
    err = lambda o: float(jnp.sqrt(jnp.mean((o[:POSE_SIZE] - clean[:POSE_SIZE]) ** 2)))  # noqa: E731
    assert err(fitted) < 0.8 * err(noisy)


def test_the_pose_fit_traces_dots_whatever_form_the_physics_takes(env):
    """The estimator's kinematics trace as XLA dots (``estimation.CONTRACTIONS``) under
    either contraction form of the physics: unrolled, as a GPU traces the step, they
    made a training chunk for an H100 start 2.8x as slowly (BENCHMARKS.md)."""
    from mjx_posture.sim import contraction as ct
    from mjx_posture.sim import estimation
    from mjx_posture.sim import kinematics as kin

    est = estimation.KinematicEstimator(env, iterations=1)
    q = est.q_ref
    fit, bare = {}, {}
    for form in ("einsum", "unrolled"):
        with ct.contractions(form):
            fit[form] = str(jax.make_jaxpr(est.pose_values)(q))
            bare[form] = str(jax.make_jaxpr(
                lambda q: kin.kinematics(est._m, est._data.replace(qpos=q), est._tree).xpos)(q))
    assert bare["unrolled"] != bare["einsum"]  # the forms differ where nothing pins one
    assert fit["unrolled"] == fit["einsum"]
    assert "dot_general" in fit["unrolled"]


def test_the_clip_bias_of_actuation_noise_is_its_expectation():
    """benchmarks/ppo_clip_bias.py's E[clip(u + s N, 0, 1)] (RESULTS.md, PPO seed 1):
    the env's clip raises a low excitation by s / sqrt(2 pi) at 0 and lowers a high one."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
    from ppo_clip_bias import clipped_mean

    u, s = jnp.linspace(0.0, 1.0, 11), 0.04
    draws = jnp.clip(u + s * jax.random.normal(jax.random.PRNGKey(0), (400_000, 11)), 0.0, 1.0)
    np.testing.assert_allclose(np.asarray(clipped_mean(u, s)), np.asarray(draws.mean(0)), atol=3e-4)
    np.testing.assert_allclose(float(clipped_mean(0.0, s)), s / np.sqrt(2 * np.pi), rtol=1e-5)
    np.testing.assert_allclose(float(clipped_mean(0.5, s)), 0.5, atol=1e-7)
