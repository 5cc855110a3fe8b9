"""SHAC (mjx_posture.learn.apg): its returns, its learning and its refusal of broken
physics, on the toy task (nothing heavy compiles); the simulator's own gradients are
checked in test_physics.py."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture import config as C
from mjx_posture.config import NetworkConfig
from mjx_posture.learn import apg, apg_cli
from mjx_posture.learn.ddpg import DDPG
from mjx_posture.sim.toy_env import PointReach

NET = dict(observer_sizes=[16], num_policies=2, policy_hidden=16, coordinator_hidden=16,
           critic_sizes=[16], normalize_obs=True)


def toy_agent(env):
    return DDPG(C.DDPGConfig(), C.from_dict(NetworkConfig, NET), env.obs_groups,
                env.observation_size, env.action_size)


def test_lambda_returns_match_a_reference_loop():
    rng = np.random.default_rng(0)
    T, N, gamma, lam = 7, 5, 0.9, 0.8
    r = rng.normal(size=(T, N))
    v = rng.normal(size=(T, N))
    term = (rng.random((T, N)) < 0.15).astype(float)
    trunc = ((rng.random((T, N)) < 0.15) & (term == 0)).astype(float)
    got = np.asarray(apg.lambda_returns(jnp.asarray(r), jnp.asarray(v), jnp.asarray(term),
                                        jnp.asarray(trunc), gamma, lam))
    want = np.zeros((T, N))
    for n in range(N):
        g_next = v[-1, n]
        for t in reversed(range(T)):
            if term[t, n]:
                g = r[t, n]
            elif trunc[t, n] or t == T - 1:
                g = r[t, n] + gamma * v[t, n]
            else:
                g = r[t, n] + gamma * ((1 - lam) * v[t, n] + lam * g_next)
            want[t, n] = g_next = g
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


@pytest.fixture(scope="module")
def toy_learner():
    env = PointReach(horizon=40)
    cfg = apg.APGConfig(envs=16, horizon=10, actor_lr=1e-2, value_lr=3e-3, value_sizes=(32,),
                        value_batches=2, value_iters=4, bootstrap=False)
    return env, apg.SHAC(env, toy_agent(env), cfg)


def test_analytic_gradient_steers_the_point_to_the_origin(toy_learner):
    """The window's return is differentiated through the toy's dynamics: the reward per
    step (1 - |x|^2; a still point from the start distribution earns ~0.33) rises to ~1
    within 60 windows. Plain truncated APG (``bootstrap=False``): on this toy the value
    bootstrap is exploited through the last action, which the observation holds."""
    env, learner = toy_learner
    st = learner.init_seeds([0, 1], warmup_steps=20)
    first = None
    for i in range(60):
        st, stats = learner.iterations(st)
        if i == 0:
            first = np.asarray(stats["reward_mean"])
    last = np.asarray(stats["reward_mean"])
    assert np.all(last > first + 0.2) and np.all(last > 0.8), (first, last)
    assert np.all(np.asarray(st.skipped) == 0) and np.all(np.asarray(stats["broken"]) == 0)
    assert np.all(np.asarray(st.env_steps) == 60 * 16 * 10)
    assert np.all(np.isfinite(np.asarray(stats["value_loss"])))


def test_window_loss_is_the_discounted_return_plus_bootstraps():
    """The actor's loss against a reference built episode by episode: rewards discounted
    from each episode's start in the window, gamma^k V(final state) after a time-limit
    truncation, nothing after a fall, gamma^k V(s_T) for episodes still running."""
    env = PointReach(horizon=4)  # truncations inside a window of 10
    cfg = apg.APGConfig(envs=6, horizon=10, gamma=0.9, value_sizes=(8,), value_batches=2)
    learner = apg.SHAC(env, toy_agent(env), cfg)
    st = learner.init(jax.random.PRNGKey(5), warmup_steps=3)
    loss, (_, rec) = learner.window(st.actor, st)
    # The same window step by step, outside the learner.
    V = lambda obs: np.asarray(learner.value(st.value_target, st.norm, obs))  # noqa: E731
    s = st.envs
    step = jax.jit(jax.vmap(env.step))
    act = jax.jit(jax.vmap(lambda o: learner.agent.policy(st.actor, st.norm, o)))
    r, trunc, term, v_final = [], [], [], []
    for _ in range(cfg.horizon):
        s = step(s, act(s.obs))
        r.append(np.asarray(s.reward))
        trunc.append(np.asarray(s.info["truncated"]))
        term.append(np.asarray(s.info["terminated"]))
        v_final.append(V(s.info["final_obs"]))
    v_end = V(s.obs)
    assert np.sum(trunc) > 0
    total = 0.0
    for n in range(cfg.envs):
        k, acc = 0, 0.0
        for t in range(cfg.horizon):
            acc += cfg.gamma ** k * r[t][n]
            k += 1
            if trunc[t][n] or term[t][n]:
                total += acc + (cfg.gamma ** k * v_final[t][n] if trunc[t][n] else 0.0)
                k, acc = 0, 0.0
        total += acc + cfg.gamma ** k * v_end[n]
    np.testing.assert_allclose(float(loss), -total / (cfg.envs * cfg.horizon), rtol=1e-5)
    # Rewards are O(1): one float32 ULP of 1 (the window and the step-by-step loop are two
    # programs, and on an AMD EPYC one reward near 0 came out 1.2e-7 apart).
    np.testing.assert_allclose(np.asarray(rec["reward"]), np.stack(r), rtol=1e-6, atol=2.4e-7)


def test_a_broken_window_updates_neither_actor_nor_normaliser():
    """A window in which an env breaks (here: the toy's point sent to NaN) moves neither
    the actor nor the normaliser; it is counted, and V learns only from sound steps."""
    class BreakingReach(PointReach):
        def _step(self, state, action):
            bad = (state.info["steps"] == 3) & (state.obs[0] > 0.0)
            return super()._step(state, jnp.where(bad, jnp.nan, action))

    env = BreakingReach(horizon=40)
    cfg = apg.APGConfig(envs=8, horizon=6, value_sizes=(16,), value_batches=2, value_iters=2)
    learner = apg.SHAC(env, toy_agent(env), cfg)
    st = learner.init(jax.random.PRNGKey(3), warmup_steps=2)
    actor0, norm0 = jax.device_get((st.actor, st.norm))  # the state is donated
    st, stats = learner.iteration(st)
    assert int(stats["broken"]) > 0 and int(st.skipped) == 1
    for a, b in zip(jax.tree_util.tree_leaves(actor0), jax.tree_util.tree_leaves(st.actor)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(norm0.mean), np.asarray(st.norm.mean))
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(st.value))
    assert np.isfinite(float(stats["value_loss"]))


def test_frozen_normaliser_and_value_warmup():
    """``update_norm=False``: the normaliser never moves. ``value_warmup=2``: the actor
    waits two windows while V learns, then trains."""
    env = PointReach(horizon=40)
    cfg = apg.APGConfig(envs=8, horizon=6, value_sizes=(16,), value_batches=2, value_iters=2,
                        update_norm=False, value_warmup=2)
    learner = apg.SHAC(env, toy_agent(env), cfg)
    st = learner.init(jax.random.PRNGKey(3), warmup_steps=2)
    copy = lambda t: jax.tree_util.tree_map(np.array, t)  # noqa: E731  (the state is donated)
    mean0, actor0, value0 = np.array(st.norm.mean), copy(st.actor), copy(st.value)
    same = lambda a, b: all(np.array_equal(x, np.asarray(y)) for x, y in  # noqa: E731
                            zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))
    for _ in range(2):
        st, _ = learner.iteration(st)
    assert same(actor0, st.actor) and not same(value0, st.value) and int(st.skipped) == 0
    st, _ = learner.iteration(st)
    assert not same(actor0, st.actor)
    np.testing.assert_array_equal(mean0, np.asarray(st.norm.mean))


def test_clip_rows_bounds_each_rows_cotangent_and_nothing_else():
    """Forward: the identity. Backward: each row (env) scaled to norm <= c over all its
    floating leaves together; rows already inside pass unchanged; integers pass."""
    tree = dict(x=jnp.ones((3, 2)), y=jnp.ones((3,)), n=jnp.arange(3))
    out, vjp = jax.vjp(lambda t: apg.clip_rows(t, 1.0), tree)
    np.testing.assert_array_equal(np.asarray(out["x"]), np.ones((3, 2)))
    g = dict(x=jnp.array([[3.0, 0.0], [0.1, 0.2], [0.0, 0.0]]), y=jnp.array([4.0, 0.2, 0.0]),
             n=np.zeros(3, jax.dtypes.float0))
    (ct,) = vjp(g)
    norms = np.sqrt(np.sum(np.asarray(ct["x"]) ** 2, axis=1) + np.asarray(ct["y"]) ** 2)
    np.testing.assert_allclose(norms, [1.0, 0.3, 0.0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(ct["x"])[0], [0.6, 0.0], rtol=1e-6)  # direction kept
    np.testing.assert_array_equal(np.asarray(ct["x"])[1], np.asarray(g["x"])[1])
    # The probe's cotangent reads each row's norm before the clip.
    _, vjp = jax.vjp(lambda t, p: apg.clip_rows(t, 1.0, p), tree, jnp.zeros(3))
    ct, norm = vjp((g, jnp.zeros(3)))
    np.testing.assert_allclose(np.asarray(norm), [5.0, 0.3, 0.0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(ct["y"]), [0.8, 0.2, 0.0], rtol=1e-6)


def test_state_grad_clip_bounds_the_window_gradient_only_through_later_steps():
    """A loose bound leaves the window's gradient as it was; a tight one shrinks it and
    keeps it finite; the loss itself (the forward pass) is unchanged by either; the
    iteration logs the cotangents' size and the share clipped."""
    env = PointReach(horizon=40)
    grads, losses = [], []
    for clip in (0.0, 1e6, 1e-4):
        cfg = apg.APGConfig(envs=6, horizon=10, value_sizes=(8,), value_batches=2,
                            state_grad_clip=clip)
        learner = apg.SHAC(env, toy_agent(env), cfg)
        st = learner.init(jax.random.PRNGKey(5), warmup_steps=3)
        (loss, _), g = jax.value_and_grad(learner.window, has_aux=True)(st.actor, st)
        losses.append(float(loss))
        grads.append(float(jnp.sqrt(sum(jnp.sum(x ** 2) for x in jax.tree_util.tree_leaves(g)))))
    assert losses[0] == losses[1] == losses[2]
    np.testing.assert_allclose(grads[1], grads[0], rtol=1e-6)
    assert 0.0 < grads[2] < 0.9 * grads[0], grads
    _, stats = learner.iteration(st)
    assert float(stats["state_grad_max"]) > 1e-4 and float(stats["state_grad_clipped"]) > 0.5
    assert float(stats["state_grad_median"]) <= float(stats["state_grad_max"])


@pytest.mark.parametrize("field,value", [("envs", 0), ("gamma", 1.5), ("value_batches", 7),
                                         ("target_alpha", 1.0), ("value_sizes", ()),
                                         ("state_grad_clip", -1.0), ("betas", (0.9, 1.0)),
                                         ("value_warmup", -1)])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"apg.{field}"):
        apg.APGConfig(**{field: value}).validate()


def test_cli_flags_reach_the_learner():
    d = apg_cli.learner_config(apg_cli.parse_args([]))
    assert d == apg.APGConfig(envs=d.envs) and d.bootstrap and d.update_norm
    cfg = apg_cli.learner_config(apg_cli.parse_args(
        ["--no-bootstrap", "--freeze-norm", "--value-warmup", "5", "--state-grad-clip", "10",
         "--betas", "0.7", "0.95", "--no-remat"]))
    assert (cfg.bootstrap, cfg.update_norm, cfg.value_warmup, cfg.state_grad_clip, cfg.betas,
            cfg.remat) == (False, False, 5, 10.0, (0.7, 0.95), False)


def test_cli_rejects_a_mismatched_actor(tmp_path):
    """--actor must fit --config's networks: the shipped clone is the paper's actor (8
    sub-policies), this config's has 2."""
    with pytest.raises(SystemExit, match="networks differ"):
        apg_cli.main(["--config", "smoke", "--set", "network.num_policies=2", "--actor", "pretrained:clone_es",
                  "--out", str(tmp_path / "x"), "--iterations", "0"])


def test_best_tracker_keeps_each_seeds_best_actor():
    """apg_best: row i is seed i's actor at the checkpoint after which its training
    episodes (episode-weighted) stood longest; intervals without an ended episode judge
    nothing."""
    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.learn.ddpg import Normalizer

    def state(v):
        return ck.policy_tree(dict(w=jnp.asarray(v, jnp.float32)[:, None]),
                              Normalizer(jnp.zeros((2, 3)), jnp.ones((2, 3)), jnp.zeros(2)))

    def rows(a, b):
        return [dict(standing_time_mean=x, episodes=n) for x, n in (a, b)]

    best = apg_cli.BestTracker(2)
    best.add(rows((1.0, 2), (3.0, 1)))
    best.add(rows((2.0, 2), (0.0, 0)))
    best.update(state([10.0, 20.0]), 10)  # seed 0: 1.5 s, seed 1: 3.0 s
    best.add(rows((2.0, 4), (1.0, 5)))
    best.update(state([11.0, 21.0]), 20)  # seed 0 better (2.0), seed 1 worse (1.0)
    best.add(rows((0.0, 0), (0.0, 0)))
    best.update(state([12.0, 22.0]), 30)  # nothing ended: nothing judged
    np.testing.assert_array_equal(best.tree["actor"]["w"][:, 0], [11.0, 20.0])
    assert best.score == [2.0, 3.0] and best.iteration == [20, 10]
    again = apg_cli.BestTracker(2)
    again.restore(best.tree, best.meta([0, 1]))
    assert again.score == best.score and again.iteration == best.iteration


def test_resume_refuses_other_settings(tmp_path):
    """A resume with another learning rate (or config, overrides, start actor) would train
    another learner from the run's state: refused, naming what differs, before any work."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "apg.json").write_text(__import__("json").dumps(dict(
        config="baseline", overrides=[], actor=None, seed=0,
        apg=__import__("dataclasses").asdict(apg.APGConfig()))))
    with pytest.raises(SystemExit, match=r"actor_lr 0.002 \(now 0.0005\)"):
        apg_cli.main(["--actor-lr", "5e-4", "--out", str(out), "--resume"])
