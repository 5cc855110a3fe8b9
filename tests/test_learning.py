"""Networks, replay buffer, masked DDPG updates, schedules and the training loop."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture import OBS_GROUPS, config as C
from mjx_posture.learn import replay, schedule
from mjx_posture.config import NetworkConfig, StageConfig
from mjx_posture.learn.ddpg import DDPG
from mjx_posture.learn.flat import UpdateState
from mjx_posture.learn.networks import Critic, ModularActor, num_params, per_muscle_coordinator
from mjx_posture.sim.toy_env import PointReach
from mjx_posture.train import TIMING_FIELDS, Trainer

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


def toy_config(**kw):
    base = dict(
        name="toy", num_envs=32, chunk_steps=100,
        network=dict(observer_sizes=[32, 32], num_policies=2, policy_hidden=64,
                     coordinator_hidden=32, critic_sizes=[64, 64], normalize_obs=False),
        ddpg=dict(batch_size=128, buffer_size=20000, warmup_steps=1000, updates_per_step=1,
                  actor_lr=1e-3, critic_lr=1e-3, noise_sigma=0.1),
        stages=[dict(name="s1", episodes=1500)])
    base.update(kw)
    return C.from_dict(C.TrainConfig, base)


# The short runs below. A Trainer compiles its training chunk once per config (~25 s on
# 2 cores; the stages' budgets and trained parts are data, not part of the program), so tests of one config share
# that program through the compilation cache instead of compiling it again.
SMALL_NETWORK = dict(observer_sizes=[32, 32], num_policies=2, policy_hidden=64,
                     coordinator_hidden=32, critic_sizes=[64, 64])
SMALL_DDPG = dict(batch_size=32, buffer_size=4000, warmup_steps=16, updates_per_step=2,
                  actor_lr=1e-3, critic_lr=1e-3, noise_sigma=0.1)
# Sharded over 4 devices (test_sharding) and one: several updates per step.
SHARDED = dict(num_envs=16, chunk_steps=50, ddpg=dict(
    batch_size=64, buffer_size=8000, warmup_steps=200, updates_per_step=2, actor_lr=1e-3,
    critic_lr=1e-3, noise_sigma=0.1))


def short_config(num_seeds=1, normalize_obs=True, **kw):
    """A few chunks of 40 iterations of 8 envs, two updates per iteration from the third
    iteration on."""
    return toy_config(num_seeds=num_seeds, num_envs=8, chunk_steps=40,
                      network=dict(SMALL_NETWORK, normalize_obs=normalize_obs), ddpg=SMALL_DDPG,
                      **kw)


# ------------------------------------------------------------------------ networks
@pytest.mark.parametrize("per_muscle", [False, True])
def test_actor_shapes_ranges_and_names(per_muscle):
    net = NetworkConfig(per_muscle_coordination=per_muscle)
    actor = ModularActor(OBS_GROUPS, 22, net)
    params = actor.init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]
    names = list(params)
    assert names == [f"observer_{g}" for g in OBS_GROUPS] + [f"policy_{k}" for k in range(8)] + [
        "coordinator", "ptanh"]
    assert params["observer_body_pos"]["dense_0"]["kernel"].shape == (42, 64)
    assert params["observer_activation"]["dense_2"]["kernel"].shape == (64, 64)
    assert params["policy_3"]["dense_0"]["kernel"].shape == (384, 256)
    assert params["policy_3"]["dense_1"]["kernel"].shape == (256, 22)
    n_out = 8 * 22 if per_muscle else 8
    assert params["coordinator"]["dense_1"]["kernel"].shape == (256, n_out)
    obs = 20.0 * jax.random.normal(jax.random.PRNGKey(1), (64, 169))  # far out of range
    a, det = actor.apply({"params": params}, obs, return_details=True)
    assert a.shape == (64, 22)
    assert float(a.min()) >= 0.0 and float(a.max()) <= 1.0
    w = det["weights"]
    assert w.shape == ((64, 8, 22) if per_muscle else (64, 8))
    axis = -2 if per_muscle else -1
    np.testing.assert_allclose(np.asarray(w.sum(axis)), 1.0, rtol=1e-5)
    assert float(w.min()) >= 0.0


def test_a_shared_coordinator_starts_a_per_muscle_actor_with_the_same_actions():
    shared = ModularActor(OBS_GROUPS, 22, NetworkConfig())
    per_muscle = ModularActor(OBS_GROUPS, 22, NetworkConfig(per_muscle_coordination=True))
    params = shared.init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]
    params = jax.tree_util.tree_map(lambda x: x + 0.1 * jax.random.normal(jax.random.PRNGKey(2), x.shape),
                                    params)  # coordinator weights far from uniform
    rows = jax.tree_util.tree_map(lambda x: np.stack([x, x]), params)  # two agents' rows
    wide = per_muscle_coordinator(rows, 8)
    assert wide["coordinator"]["dense_1"]["kernel"].shape == (2, 256, 8 * 22)
    assert wide["policy_3"] is rows["policy_3"]
    assert per_muscle_coordinator(wide, 8) is wide  # per-muscle already: unchanged
    obs = jax.random.normal(jax.random.PRNGKey(1), (64, 169))
    a, det = shared.apply({"params": params}, obs, return_details=True)
    b, det_b = per_muscle.apply({"params": jax.tree_util.tree_map(lambda x: x[1], wide)}, obs,
                                return_details=True)
    assert float(jnp.std(det["weights"])) > 0.01
    np.testing.assert_allclose(np.asarray(det_b["weights"]),
                               np.repeat(np.asarray(det["weights"])[..., None], 22, -1), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="coordinator: its last layer is 8 wide"):
        per_muscle_coordinator(rows, 4)


def test_batched_actor_equals_its_modules_one_by_one():
    """The observers and sub-policies run as batched einsums; each module applied on its
    own (the parameters' meaning) gives the same features, outputs and gradients."""
    actor = ModularActor(OBS_GROUPS, 22, NetworkConfig())
    params = actor.init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]
    obs = jax.random.normal(jax.random.PRNGKey(2), (32, 169))

    def one_by_one(p):
        def mlp(q, x, n, final):
            for i in range(n):
                x = x @ q[f"dense_{i}"]["kernel"] + q[f"dense_{i}"]["bias"]
                x = jnp.tanh(x) if (i < n - 1 or final) else x
            return x
        h = jnp.concatenate([mlp(p[f"observer_{g}"], obs[:, s], 3, True)
                             for g, s in OBS_GROUPS.items()], -1)
        return h, jnp.stack([mlp(p[f"policy_{k}"], h, 2, False) for k in range(8)], -2)

    h_ref, outs_ref = one_by_one(params)
    _, det = actor.apply({"params": params}, obs, return_details=True)
    h = actor.apply({"params": params}, obs, method=ModularActor.features)
    np.testing.assert_allclose(np.asarray(h), np.asarray(h_ref), atol=1e-5)
    np.testing.assert_allclose(np.asarray(det["policy_outputs"]), np.asarray(outs_ref), atol=1e-5)
    g = jax.grad(lambda p: jnp.sum(actor.apply({"params": p}, obs, return_details=True)[1]["policy_outputs"] ** 2))(params)
    g_ref = jax.grad(lambda p: jnp.sum(one_by_one(p)[1] ** 2))(params)
    for name in [f"observer_{k}" for k in OBS_GROUPS] + [f"policy_{k}" for k in range(8)]:
        for a, b in zip(jax.tree_util.tree_leaves(g[name]), jax.tree_util.tree_leaves(g_ref[name])):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)


def test_ptanh_is_parameterised_tanh():
    actor = ModularActor(OBS_GROUPS, 22, NetworkConfig())
    params = actor.init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 169))
    a, det = actor.apply({"params": params}, obs, return_details=True)
    z = det["mixed"]
    pt = params["ptanh"]
    k = jax.nn.sigmoid(z @ pt["k"]["kernel"] + pt["k"]["bias"]) + 0.25
    x0 = z @ pt["x0"]["kernel"] + pt["x0"]["bias"]
    np.testing.assert_allclose(np.asarray(a), np.asarray((1 + jnp.tanh(k * (z - x0) / 2)) / 2),
                               rtol=1e-5, atol=1e-6)
    assert float(k.min()) >= 0.25 and float(k.max()) <= 1.25


def test_critic_shape_and_name():
    critic = Critic(NetworkConfig())
    p = critic.init(jax.random.PRNGKey(0), jnp.zeros(169), jnp.zeros(22))["params"]
    assert list(p) == ["critic"]
    assert p["critic"]["dense_0"]["kernel"].shape == (191, 256)
    assert p["critic"]["dense_3"]["kernel"].shape == (256, 1)
    assert critic.apply({"params": p}, jnp.zeros((7, 169)), jnp.zeros((7, 22))).shape == (7,)
    assert num_params(p) == 191 * 256 + 256 + 2 * (256 * 256 + 256) + 257


@pytest.mark.parametrize("precision", ["tf32", "bfloat16"])
def test_network_precision_keeps_the_parameters_and_approximates_float32(precision):
    """network.precision changes only how the products are computed: the same parameter
    tree (float32), float32 outputs and gradients, close to the float32 network's, and
    every matrix product of the float32 network is traced at HIGHEST whatever the
    process-wide default (the physics' setting must not decide the network's)."""
    exact, fast = (ModularActor(OBS_GROUPS, 22, NetworkConfig(precision=p)) for p in ("float32", precision))
    params = exact.init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]
    assert jax.tree_util.tree_structure(fast.init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]) \
        == jax.tree_util.tree_structure(params)
    obs = jax.random.normal(jax.random.PRNGKey(1), (16, 169))
    a, a_fast = (m.apply({"params": params}, obs) for m in (exact, fast))
    assert a_fast.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(a_fast), np.asarray(a), atol=0.02)
    g = jax.grad(lambda p: jnp.sum(fast.apply({"params": p}, obs)))(params)
    assert all(x.dtype == jnp.float32 for x in jax.tree_util.tree_leaves(g))
    with jax.default_matmul_precision("bfloat16"):
        jaxpr = str(jax.make_jaxpr(lambda o: exact.apply({"params": params}, o))(obs))
    dots = jaxpr.count("dot_general[")
    assert dots > 0 and jaxpr.count("Precision.HIGHEST, Precision.HIGHEST") == dots


def test_bfloat16_saved_activations_change_only_the_backward_pass():
    """network.saved_activations: bfloat16 gives the bfloat16 network's outputs exactly
    (each next product read the rounded output already) and its gradients to bfloat16
    rounding (the activations' derivatives read the rounded outputs); float32 gradients,
    the same parameter tree; only with bfloat16 products."""
    cfg = NetworkConfig(precision="bfloat16", observer_sizes=(16, 16), policy_hidden=32,
                        coordinator_hidden=16, critic_sizes=(32, 32))
    saved = dataclasses.replace(cfg, saved_activations="bfloat16")
    actors = [ModularActor(OBS_GROUPS, 22, c) for c in (cfg, saved)]
    critics = [Critic(c) for c in (cfg, saved)]
    pa = actors[0].init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]
    pc = critics[0].init(jax.random.PRNGKey(1), jnp.zeros(169), jnp.zeros(22))["params"]
    assert jax.tree_util.tree_structure(actors[1].init(jax.random.PRNGKey(0), jnp.zeros(169))["params"]) \
        == jax.tree_util.tree_structure(pa)
    obs = jax.random.normal(jax.random.PRNGKey(2), (64, 169))
    # the tree's batched parts are stacked on the fly, through the same layers as the
    # flat updates' stacked form
    a = [jax.jit(m.apply)({"params": pa}, obs) for m in actors]
    np.testing.assert_array_equal(np.asarray(a[1]), np.asarray(a[0]))
    g = [jax.jit(jax.grad(lambda q, m=m: jnp.sum(m.apply({"params": q}, obs) ** 2)))(pa) for m in actors]
    for x, y in zip(jax.tree_util.tree_leaves(g[0]), jax.tree_util.tree_leaves(g[1])):
        assert y.dtype == jnp.float32
        np.testing.assert_allclose(np.asarray(y), np.asarray(x), rtol=0, atol=0.02 * float(jnp.abs(x).max()) + 1e-6)
    q = [jax.jit(m.apply)({"params": pc}, obs, a[0]) for m in critics]
    np.testing.assert_array_equal(np.asarray(q[1]), np.asarray(q[0]))
    gq = [jax.jit(jax.grad(lambda p, m=m: jnp.sum(m.apply({"params": p}, obs, a[0]) ** 2)))(pc)
          for m in critics]
    for x, y in zip(jax.tree_util.tree_leaves(gq[0]), jax.tree_util.tree_leaves(gq[1])):
        np.testing.assert_allclose(np.asarray(y), np.asarray(x), rtol=0, atol=0.02 * float(jnp.abs(x).max()) + 1e-6)
    with pytest.raises(C.ConfigError, match="network.saved_activations: bfloat16 needs network.precision"):
        C.from_dict(C.TrainConfig, dict(network=dict(saved_activations="bfloat16")))


# -------------------------------------------------------------------------- replay
def test_replay_ring_and_sampling():
    buf = replay.init(capacity=10, num_envs=3, obs_size=3, action_size=2)  # 3 rows of 3 envs
    assert (buf.rows, buf.num_envs) == (3, 3)
    for i in range(4):  # 4 rows into 3: the oldest row is overwritten
        b = replay.Transition(obs=jnp.full((3, 3), i), action=jnp.full((3, 2), i),
                              reward=jnp.arange(3.0) + 10 * i, next_obs=jnp.full((3, 3), i + 1),
                              terminal=jnp.array([0.0, 1.0, 0.0]), valid=jnp.ones(3))
        buf = replay.insert(buf, b)
    assert int(buf.size) == 9 and int(buf.row) == 1
    np.testing.assert_array_equal(np.asarray(buf.data.reward[:, 0]), [30, 10, 20])
    s = replay.sample(buf, jax.random.PRNGKey(0), 256)
    assert s.obs.shape == (256, 3) and s.terminal.shape == (256,)
    np.testing.assert_array_equal(np.asarray(s.next_obs[:, 0]), np.asarray(s.obs[:, 0]) + 1)
    # terminal follows the env column it was stored with
    np.testing.assert_array_equal(np.asarray(s.terminal), (np.asarray(s.reward) % 10 == 1).astype(float))
    assert set(np.unique(np.asarray(s.obs[:, 0]))) == {1.0, 2.0, 3.0}  # row 0 (i=0) is gone
    with pytest.raises(ValueError, match="one transition per env"):
        replay.insert(buf, jax.tree_util.tree_map(lambda x: x[:2], b))


def test_sample_then_insert_reads_before_writing():
    buf = replay.init(capacity=6, num_envs=2, obs_size=1, action_size=1)
    row = lambda v: replay.Transition(obs=jnp.full((2, 1), v), action=jnp.full((2, 1), v),  # noqa: E731
                                      reward=jnp.full(2, v), next_obs=jnp.full((2, 1), v),
                                      terminal=jnp.zeros(2), valid=jnp.ones(2))
    buf = replay.insert(buf, row(1.0))
    s, buf = replay.sample_then_insert(buf, jax.random.PRNGKey(0), 64, row(2.5))
    assert set(np.unique(np.asarray(s.reward))) == {1.0}  # the new row is not in the sample
    np.testing.assert_array_equal(np.asarray(buf.data.reward[:2]), [[1.0, 1.0], [2.5, 2.5]])
    assert int(buf.size) == 4


@pytest.mark.parametrize("updates_per_step", [1, 2])
def test_training_loop_writes_the_replay_buffer_in_place(request, tmp_path, updates_per_step):
    """A copy of the buffer per iteration once cost 280 ms at the paper's 1e6 transitions
    on a CPU; the compiled chunk must hold no copy of a buffer-sized array. (The programs
    of the toy run below, one update per step, and of the short runs, two: compiled
    again here they load from the compilation cache.)"""
    if updates_per_step == 1:
        tr = request.getfixturevalue("toy_run")[3]
    else:
        tr = Trainer(short_config(), tmp_path, env=PointReach(), progress=False, devices=1)
    cfg = tr.cfg
    assert cfg.ddpg.updates_per_step == updates_per_step
    carry = tr.init_carry()
    hlo = tr._chunk.lower(carry, tr.plan, tr.hparams, {}).compile().as_text()
    rows = cfg.ddpg.buffer_size // cfg.num_envs
    copies = [ln for ln in hlo.splitlines() if f",{rows},{cfg.num_envs}" in ln and " copy(" in ln]
    assert not copies, copies[:3]


# ------------------------------------------------------------------- masked updates
@pytest.fixture(scope="module")
def agent_and_batch():
    agent = DDPG(C.DDPGConfig(batch_size=32), NetworkConfig(), OBS_GROUPS, 169, 22)
    ts = agent.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 5)
    batch = replay.Transition(jax.random.normal(k[0], (32, 169)), jax.random.uniform(k[1], (32, 22)),
                              jax.random.normal(k[2], (32,)), jax.random.normal(k[3], (32, 169)),
                              (jax.random.uniform(k[4], (32,)) < 0.1).astype(jnp.float32),
                              jnp.ones(32))
    batches = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 3), batch)
    update = jax.jit(lambda ts, spec: agent.update_many(  # three updates, as training does them
        ts, batches, spec, schedule.active_policy(spec, jnp.arange(3), 8))[0])
    return agent, ts, update


def _adam_moments(opt_state):
    """(mu, nu) of optax.adam's state."""
    st = opt_state[0]
    return st.mu, st.nu


def _same(a, b):
    return all(np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


def _changed(a, b):
    return all(not np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


@pytest.mark.parametrize("stage,trainable", [
    (StageConfig(cycle_policies=True, cycle_every=1000),
     {"observer_", "policy_0", "coordinator", "ptanh", "critic"}),
    (StageConfig(train=("coordinator",)), {"coordinator"}),
    (StageConfig(), {"observer_", "policy_", "coordinator", "ptanh", "critic"}),
])
def test_frozen_leaves_stay_bit_identical(agent_and_batch, stage, trainable):
    agent, ts0, update = agent_and_batch
    ts1 = update(ts0, schedule.StageSpec.from_config(stage))

    def trains(name):
        return any(name == t or (t.endswith("_") and name.startswith(t)) for t in trainable)

    mu0, nu0 = _adam_moments(ts0.actor_opt)
    mu1, nu1 = _adam_moments(ts1.actor_opt)
    for name in ts0.actor:
        pair = (ts0.actor[name], ts1.actor[name])
        moments = ((mu0[name], mu1[name]), (nu0[name], nu1[name]))
        if trains(name):
            assert _changed(*pair), name
            assert all(_changed(*m) for m in moments), name
        else:
            assert _same(*pair), name
            assert all(_same(*m) for m in moments), name
    cmu0, cnu0 = _adam_moments(ts0.critic_opt)
    cmu1, cnu1 = _adam_moments(ts1.critic_opt)
    if "critic" in trainable:
        assert _changed(ts0.critic, ts1.critic) and _changed(cmu0, cmu1)
    else:
        assert _same(ts0.critic, ts1.critic) and _same(cmu0, cmu1) and _same(cnu0, cnu1)


@pytest.mark.parametrize("flat", [False, True])
def test_disabled_updates_return_the_state_exactly(flat):
    """update_many(enabled=False), as the training loop calls it during warm-up: every
    leaf of the state comes back bit-identical (networks, targets, Adam's moments and
    step count, the update count) and the metrics are zero; enabled=True updates."""
    env = PointReach()
    agent = DDPG(C.DDPGConfig(batch_size=16, flat_updates=flat), NetworkConfig(**SMALL_NETWORK),
                 env.obs_groups, env.observation_size, env.action_size)
    ts0 = agent.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 4)
    o, a = env.observation_size, env.action_size
    batch = replay.Transition(jax.random.normal(k[0], (2, 16, o)), jax.random.uniform(k[1], (2, 16, a)),
                              jax.random.normal(k[2], (2, 16)), jax.random.normal(k[3], (2, 16, o)),
                              jnp.zeros((2, 16)), jnp.ones((2, 16)))
    spec = schedule.StageSpec.from_config(StageConfig())
    update = jax.jit(lambda ts, on: agent.update_many(ts, batch, spec, jnp.zeros(2, jnp.int32),
                                                      enabled=on))
    ts_off, m_off = update(ts0, jnp.asarray(False))
    assert jax.tree_util.tree_structure(ts_off) == jax.tree_util.tree_structure(ts0)
    assert _same(ts_off, ts0)
    assert all(float(v) == 0.0 for v in m_off.values())
    ts_on, m_on = update(ts0, jnp.asarray(True))
    assert int(ts_on.updates) == 2 and float(m_on["critic_loss"]) > 0
    assert _changed(ts_on.actor, ts0.actor) and _changed(ts_on.critic, ts0.critic)
    assert _changed(ts_on.actor_target, ts0.actor_target)


def test_td3_options_twin_critics_target_noise_and_policy_delay():
    """TD3's departures from DDPG: two critics on a leading axis (targets take the smaller
    Q), target-policy noise drawn from the update's key, the actor and the targets moving
    only on every policy_delay-th update."""
    env = PointReach()
    net = C.from_dict(NetworkConfig, dict(observer_sizes=[16], num_policies=2, policy_hidden=16,
                                          coordinator_hidden=16, critic_sizes=[32], normalize_obs=False))
    cfg = C.DDPGConfig(batch_size=16, twin_critics=True, target_noise=0.2, target_noise_clip=0.3,
                       policy_delay=2, actor_lr=1e-2, critic_lr=1e-2)
    agent = DDPG(cfg, net, env.obs_groups, env.observation_size, env.action_size)
    ts0 = agent.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 3)
    B, n_obs, n_act = 16, env.observation_size, env.action_size
    batch = replay.Transition(jax.random.normal(k[0], (B, n_obs)), jax.random.uniform(k[1], (B, n_act)),
                              jnp.ones(B), jax.random.normal(k[2], (B, n_obs)), jnp.zeros(B), jnp.ones(B))
    leaves = jax.tree_util.tree_leaves_with_path(ts0.critic)
    assert leaves and all(leaf.shape[0] == 2 for _, leaf in leaves)  # two critics, stacked
    kernels = [leaf for path, leaf in leaves if "kernel" in jax.tree_util.keystr(path)]
    assert kernels and all(not np.array_equal(x[0], x[1]) for x in kernels)  # initialised apart
    q_all = agent._q_all(ts0.critic, ts0.norm, batch.obs, batch.action)
    assert q_all.shape == (2, B) and agent.q_value(ts0, batch.obs, batch.action).shape == (B,)
    np.testing.assert_array_equal(agent.q_value(ts0, batch.obs, batch.action), q_all[0])
    spec = schedule.StageSpec.from_config(StageConfig())
    update = jax.jit(lambda ts, key: agent.update(ts, batch, spec, jnp.int32(-1), key=key)[0])
    ts1 = update(ts0, jax.random.PRNGKey(2))
    # update 1 of 2: the critics learn, the actor and both targets wait
    assert _changed(ts0.critic, ts1.critic)
    assert _same(ts0.actor, ts1.actor) and _same(ts0.actor_target, ts1.actor_target)
    assert _same(ts0.critic_target, ts1.critic_target)
    ts2 = update(ts1, jax.random.PRNGKey(3))
    assert _changed(ts1.actor, ts2.actor) and _changed(ts1.actor_target, ts2.actor_target)
    assert _changed(ts1.critic_target, ts2.critic_target)
    # the target noise comes from the key
    other = update(ts0, jax.random.PRNGKey(4))
    assert not _same(ts1.critic, other.critic)
    plain = DDPG(C.DDPGConfig(batch_size=16), net, env.obs_groups, n_obs, n_act)
    p0 = plain.init(jax.random.PRNGKey(0))
    pu = jax.jit(lambda ts, key: plain.update(ts, batch, spec, jnp.int32(-1), key=key)[0])
    assert _same(pu(p0, jax.random.PRNGKey(2)), pu(p0, jax.random.PRNGKey(4)))  # DDPG draws nothing


def _tiny_agent_and_batch(anchored=None, obs_groups=None, **ddpg):
    env = PointReach()
    net = C.from_dict(NetworkConfig, dict(observer_sizes=[16], num_policies=2, policy_hidden=16,
                                          coordinator_hidden=16, critic_sizes=[32], normalize_obs=False))
    agent = DDPG(C.DDPGConfig(batch_size=16, actor_lr=1e-2, critic_lr=1e-2, **ddpg), net,
                 obs_groups or env.obs_groups, env.observation_size, env.action_size, anchored=anchored)
    k = jax.random.split(jax.random.PRNGKey(1), 3)
    B, n_obs, n_act = 16, env.observation_size, env.action_size
    batch = replay.Transition(jax.random.normal(k[0], (B, n_obs)), jax.random.uniform(k[1], (B, n_act)),
                              jnp.ones(B), jax.random.normal(k[2], (B, n_obs)), jnp.zeros(B), jnp.ones(B))
    return agent, agent.init(jax.random.PRNGKey(0)), batch


def test_flat_updates_are_the_tree_updates_in_a_row():
    """ddpg.flat_updates (parameters, targets and Adam's moments as one vector per network
    during DDPG.update_many) gives DDPG.update's tree updates one after another, to float32
    rounding; the tree state goes through the vectors and back exactly, and what a stage
    freezes stays bit-identical."""
    # observation groups of unequal widths (3 and 1), so that the actor's vector, in the
    # stacked form its batched products read, holds padding rows of the first observer layer
    opts = dict(twin_critics=True, policy_delay=2, max_grad_norm=1.0,
                obs_groups={"wide": slice(0, 3), "narrow": slice(3, 4)})
    tree, ts0, batch = _tiny_agent_and_batch(**opts)
    flat, ts0_flat, _ = _tiny_agent_and_batch(flat_updates=True, **opts)
    assert _same(ts0, ts0_flat)
    us = UpdateState.of(ts0, flat.actor_layout, flat.critic_layout)
    padding = 2 * 16  # the narrow group's first kernel: 2 zero rows of 16 to the wide one's 3
    assert us.actor.shape == (num_params(ts0.actor) + padding,)
    assert us.critic.shape == (num_params(ts0.critic),)
    assert us.actor_opt[1][0].mu.shape == us.actor.shape  # Adam's moments, one vector too
    back = us.into(ts0, flat.actor_layout, flat.critic_layout)
    assert jax.tree_util.tree_structure(back) == jax.tree_util.tree_structure(ts0) and _same(back, ts0)
    laid = flat.to_layout(ts0)  # the training chunk's form between control steps
    assert laid.actor.shape == us.actor.shape and _same(flat.to_trees(laid), ts0)
    np.testing.assert_array_equal(flat.q_value(laid, batch.obs, batch.action),
                                  tree.q_value(ts0, batch.obs, batch.action))
    form = flat.actor_layout.view(us.actor)  # what the network reads: stacked, padded
    assert form["observers"]["dense_0"]["kernel"].shape == (2, 3, 16)
    assert form["policies"]["dense_0"]["kernel"].shape == (2, 16 * 2, 16)
    np.testing.assert_array_equal(flat.policy(form, ts0.norm, batch.obs),
                                  tree.policy(ts0.actor, ts0.norm, batch.obs))

    spec = schedule.StageSpec.from_config(StageConfig(cycle_policies=True, cycle_every=1))
    actives = schedule.active_policy(spec, jnp.arange(3), 2)
    batches = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 3), batch)
    many = jax.jit(lambda ts, spec: flat.update_many(ts, batches, spec, actives))
    got, summed = many(ts0, spec)
    one = jax.jit(lambda ts, active: tree.update(ts, batch, spec, active))
    ts, metrics = ts0, []
    for i in range(3):
        ts, m = one(ts, actives[i])
        metrics.append(m)
    assert int(got.updates) == int(ts.updates) == 3
    got_laid, _ = jax.jit(lambda ts, spec: flat.update_many(ts, batches, spec, actives))(laid, spec)
    assert got_laid.actor.shape == us.actor.shape  # given in the layout's form: returned so
    for x, y in zip(jax.tree_util.tree_leaves(flat.to_trees(got_laid)), jax.tree_util.tree_leaves(got)):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)
    for x, y in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(ts)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)  # steps of lr = 1e-2
    for k, v in summed.items():
        np.testing.assert_allclose(v, sum(m[k] for m in metrics), rtol=1e-5, atol=1e-6)
    assert _changed(ts0.critic, got.critic) and not _same(ts0.actor, got.actor)
    # ddpg.unroll_updates: two updates per loop iteration (and the third one left over) are
    # the same updates in the same order (XLA may fuse the unrolled body differently)
    unrolled, _, _ = _tiny_agent_and_batch(flat_updates=True, unroll_updates=2, **opts)
    got_u, summed_u = jax.jit(lambda ts, spec: unrolled.update_many(ts, batches, spec, actives))(laid, spec)
    assert int(got_u.updates) == 3
    for x, y in zip(jax.tree_util.tree_leaves(got_u), jax.tree_util.tree_leaves(got_laid)):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)
    for k, v in summed_u.items():
        np.testing.assert_allclose(v, summed[k], rtol=1e-6, atol=1e-7)

    refine, _ = many(ts0, schedule.StageSpec.from_config(StageConfig(train=("coordinator",))))
    adam = lambda opt: opt[1][0]  # noqa: E731 (after the gradient clip's empty state)
    for name in ts0.actor:
        frozen = name != "coordinator"
        assert _same(ts0.actor[name], refine.actor[name]) == frozen, name
        for m in ("mu", "nu"):
            assert _same(getattr(adam(ts0.actor_opt), m)[name], getattr(adam(refine.actor_opt), m)[name]) == frozen
    assert _same(ts0.critic, refine.critic)
    assert _same(adam(ts0.critic_opt).mu, adam(refine.critic_opt).mu)
    assert _same(adam(ts0.critic_opt).nu, adam(refine.critic_opt).nu)


def test_bc_weight_pulls_the_actor_to_the_replay_actions():
    """TD3+BC: at bc_weight 0 the actor loss is the paper's -mean Q; above 0 it is
    -Q / mean|Q| + bc_weight * MSE(pi(s), a), and a strong pull fits the batch's actions."""
    spec = schedule.StageSpec.from_config(StageConfig(train=tuple(C.ACTOR_PARTS)))
    plain, ts0, batch = _tiny_agent_and_batch(anchored=True)  # measures, does not pull
    # Every update jitted, its first call included: run eagerly, an update dispatches
    # (and compiles) its many small ops one by one, slower than compiling it whole.
    plain_update = jax.jit(lambda t: plain.update(t, batch, spec, jnp.int32(-1)))
    _, m = plain_update(ts0)
    @jax.jit
    def action_and_q(t):
        a = plain.policy(t.actor, t.norm, batch.obs)
        return a, plain.q_value(t, batch.obs, a)

    a0, q = action_and_q(ts0)
    np.testing.assert_allclose(m["actor_loss"], -np.mean(q), rtol=1e-6)
    np.testing.assert_allclose(m["bc_mse"], np.mean((a0 - batch.action) ** 2), rtol=1e-5)

    bc, ts, _ = _tiny_agent_and_batch(bc_weight=100.0)
    update = jax.jit(lambda ts: bc.update(ts, batch, spec, jnp.int32(-1)))
    _, m = update(ts)
    np.testing.assert_allclose(m["actor_loss"], -np.mean(q) / np.mean(np.abs(q)) + 100.0 * m["bc_mse"],
                               rtol=1e-5)
    first = None
    for _ in range(200):
        ts, m = update(ts)
        first = float(m["bc_mse"]) if first is None else first
    assert float(m["bc_mse"]) < 0.2 * first
    plain_ts = ts0
    for _ in range(200):
        plain_ts, pm = plain_update(plain_ts)
    assert float(m["bc_mse"]) < 0.5 * float(pm["bc_mse"])  # Q alone does not fit the actions
    # anchor_weight pulls toward the actor the run started from (here its initial one)
    anchored, ts, _ = _tiny_agent_and_batch(anchor_weight=100.0)
    update = jax.jit(lambda ts: anchored.update(ts, batch, spec, jnp.int32(-1)))
    ts, m = update(ts)
    assert float(m["anchor_mse"]) == 0.0 and float(pm["anchor_mse"]) > 0.0
    for _ in range(200):
        ts, m = update(ts)
    assert 0.0 < float(m["anchor_mse"]) < 0.1 * float(pm["anchor_mse"])


def test_stage_tau_overrides_the_agents_tau():
    """StageConfig.tau (ours): the targets' rate in that stage; 0 keeps ddpg.tau."""
    agent, ts0, batch = _tiny_agent_and_batch(tau=0.01)

    # One compiled update for the three stages (a spec is data, not part of the program).
    update = jax.jit(lambda spec: agent.update(ts0, batch, spec, jnp.int32(-1))[0])

    def target_step(stage_tau):
        return update(schedule.StageSpec.from_config(StageConfig(tau=stage_tau)))

    ts1 = target_step(1.0)
    assert _same(ts1.critic_target, ts1.critic) and _same(ts1.actor_target, ts1.actor)
    for stage_tau, want in ((0.0, 0.01), (0.3, 0.3)):
        ts1 = target_step(stage_tau)
        expect = jax.tree_util.tree_map(lambda o, n: (1 - want) * o + want * n, ts0.critic_target,
                                        ts1.critic)
        for a, b in zip(jax.tree_util.tree_leaves(ts1.critic_target), jax.tree_util.tree_leaves(expect)):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)


def test_td3_learns_the_toy_task(tmp_path):
    cfg = toy_config(ddpg=dict(batch_size=128, buffer_size=20000, warmup_steps=1000, updates_per_step=1,
                               actor_lr=1e-3, critic_lr=1e-3, noise_sigma=0.1, twin_critics=True,
                               target_noise=0.1, policy_delay=2))
    Trainer(cfg, tmp_path, env=PointReach(), progress=False, devices=1).run(checkpoint_every=1000)
    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    last = [float(r["episode_return_mean"]) for r in rows[-3:] if r["episode_return_mean"]]
    assert np.mean(last) > 40.0  # of a maximum of 50 per episode, as DDPG


def test_the_fast_gpu_variant_learns_the_toy_task(tmp_path):
    """Flat updates, bfloat16 products and bfloat16 saved activations (the GPU's fastest
    update, BENCHMARKS.md) learn the toy task as the float32 per-leaf updates do."""
    net = dict(observer_sizes=[32, 32], num_policies=2, policy_hidden=64, coordinator_hidden=32,
               critic_sizes=[64, 64], normalize_obs=False, precision="bfloat16",
               saved_activations="bfloat16")
    cfg = toy_config(network=net, ddpg=dict(batch_size=128, buffer_size=20000, warmup_steps=1000,
                                            updates_per_step=1, actor_lr=1e-3, critic_lr=1e-3,
                                            noise_sigma=0.1, flat_updates=True))
    Trainer(cfg, tmp_path, env=PointReach(), progress=False, devices=1).run(checkpoint_every=1000)
    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    last = [float(r["episode_return_mean"]) for r in rows[-3:] if r["episode_return_mean"]]
    assert np.mean(last) > 40.0  # of a maximum of 50 per episode, as DDPG


def test_active_policy_cycles():
    spec = schedule.StageSpec.from_config(StageConfig(cycle_policies=True, cycle_every=5))
    got = [int(schedule.active_policy(spec, jnp.int32(u), 8)) for u in (0, 4, 5, 39, 40, 41)]
    assert got == [0, 0, 1, 7, 0, 0]
    assert int(schedule.active_policy(schedule.StageSpec.from_config(StageConfig()), 3, 8)) == -1


# --------------------------------------------------------------------- training loop
@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("toy")
    compiles = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, secs, **kw: compiles.append(kw.get("fun_name", "")) if event == COMPILE_EVENT else None)
    cfg = toy_config(stages=[dict(name="s1", episodes=900, cycle_policies=True, cycle_every=150),
                             dict(name="s2", episodes=600, train=["coordinator", "ptanh"],
                                  selection="reward", init_from="best_median10")])
    tr = Trainer(cfg, out, env=PointReach(), progress=False, devices=1)
    tr.run(checkpoint_every=1000)
    with (out / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    # A copy: the listener stays registered, and later tests compile this program again.
    return out, rows, list(compiles), tr


def test_ddpg_learns_the_toy_task(toy_run):
    _, rows, _, _ = toy_run
    first = [float(r["episode_return_mean"]) for r in rows[:2] if r["episode_return_mean"]]
    last = [float(r["episode_return_mean"]) for r in rows[-3:] if r["episode_return_mean"]]
    assert max(first) < 10.0  # random behaviour: wanders off
    assert np.mean(last) > 40.0  # of a maximum of 50 per episode


def test_stages_and_cycling_never_recompile(toy_run):
    _, rows, compiles, tr = toy_run
    assert {r["stage"] for r in rows} == {"s1", "s2"}
    assert len({r["active_policy"] for r in rows if r["stage"] == "s1"}) == 2  # both cycled in
    assert {r["active_policy"] for r in rows if r["stage"] == "s2"} == {"-1"}
    assert len(rows) > 10
    # The training chunk compiled exactly once although stages switched, the trainable
    # sub-policy cycled and a checkpoint was loaded between chunks.
    assert sum("chunk" in name for name in compiles) == 1, compiles


def test_checkpoints_written_and_round_trip(toy_run):
    from mjx_posture.learn import checkpoint as ck

    out, _, _, _ = toy_run
    names = ck.available(out)
    for n in ("best_reward", "best_mean10", "best_median10", "stage_s1_end", "stage_s2_end",
              "s2_best_reward", "latest"):
        assert n in names
    tree, meta = ck.load(out, "best_median10")
    assert meta["rule"] == "median10" and meta["stage"] == "s1" and meta["num_seeds"] == 1
    assert tree["actor"]["policy_0"]["dense_0"]["kernel"].shape[0] == 1  # seed axis
    # Round trip: save what we loaded under another name, load it back identically.
    ck.save(out, "copy", tree, meta, step=1)
    again, meta2 = ck.load(out, "copy")
    assert _same(tree, again) and meta2["value"] == meta["value"]
    with pytest.raises(ck.CheckpointError, match="available: .*best_median10"):
        ck.load(out, "best_everything")


def test_the_next_stage_starts_from_the_previous_stages_best_on_the_device(toy_run):
    """The stage machine runs inside the compiled chunk: s2 (coordinator and PTanh only)
    began from s1's best-median-of-10 point, so its frozen observers and sub-policies
    at its end are that checkpoint's, bit for bit."""
    from mjx_posture.learn import checkpoint as ck

    out, rows, _, _ = toy_run
    best, _ = ck.load(out, "best_median10")
    end, meta = ck.load(out, "stage_s2_end")
    frozen = [n for n in best["actor"] if not n.startswith(("coordinator", "ptanh"))]
    assert frozen and all(_same(best["actor"][n], end["actor"][n]) for n in frozen)
    assert not _same(best["actor"]["coordinator"], end["actor"]["coordinator"])
    s1_end, m1 = ck.load(out, "stage_s1_end")
    assert not _same(s1_end["actor"], best["actor"])  # the best point, not where s1 stopped
    # s1 ended at the chunk in which its 900th episode finished
    s1 = [r for r in rows if r["stage"] == "s1"]
    assert int(s1[-1]["episodes"]) >= 900 > int(s1[-2]["episodes"])
    assert m1["env_steps"] == [int(s1[-1]["env_steps"])] and meta["seed_done"] == [True]


@pytest.fixture(scope="module")
def src_run(tmp_path_factory):
    """Another run to warm-start from: two chunks of the short config."""
    src = tmp_path_factory.mktemp("src")
    Trainer(short_config(stages=[dict(name="s1", episodes=10000)]), src,
            env=PointReach(), progress=False, devices=1).run(checkpoint_every=100, stop_after_chunks=2)
    return src


def later_stage_config(src, s1=20, s2=20, train=("critic",)):
    """Two seeds and two stages, the second starting from ``src``'s best_reward (one seed
    filling both): the program of the warm-start and the resume tests below (episodes
    and trained parts are data)."""
    return short_config(num_seeds=2, stages=[dict(name="s1", episodes=s1),
                                dict(name="s2", episodes=s2, train=list(train),
                                     init_from=f"{src}:best_reward")])


def test_a_later_stage_warm_starts_from_another_run(tmp_path, src_run):
    """``init_from: RUN_DIR:NAME`` in a later stage: the host loads it once, the compiled
    loop puts it in place when the stage begins."""
    from mjx_posture.learn import checkpoint as ck

    tree, _ = ck.load(src_run, "best_reward")
    carry = Trainer(later_stage_config(src_run), tmp_path / "run", env=PointReach(), progress=False,
                    devices=1).run(checkpoint_every=100)
    assert np.asarray(carry.finished).all() and list(np.asarray(carry.stage)) == [1, 1]
    for s in range(2):
        for got, want in zip(jax.tree_util.tree_leaves(carry.ts.actor), jax.tree_util.tree_leaves(tree["actor"])):
            np.testing.assert_array_equal(np.asarray(got)[s], np.asarray(want)[0])
        np.testing.assert_array_equal(np.asarray(carry.ts.norm.var)[s], np.asarray(tree["normalizer"]["var"])[0])


@pytest.mark.parametrize("stages, match", [
    ([dict(name="a"), dict(name="b", init_from="best_everything")],
     r"stages\[1\].init_from: 'best_everything' is not a best-policy checkpoint of the previous stage "
     r"\('a'\): use one of \['best_reward', 'best_mean10', 'best_median10'\]"),
    ([dict(name="a"), dict(name="b", selection="reward"), dict(name="c", init_from="b_best_median10")],
     r"stages\[2\].init_from: .*use one of \['b_best_reward'\]"),
])
def test_init_from_names_a_checkpoint_of_the_previous_stage(stages, match):
    with pytest.raises(C.ConfigError, match=match):
        C.validate(toy_config(stages=stages))


def test_resume_reproduces_uninterrupted_run(tmp_path, src_run):
    # The second stage starts from another run, which a resumed run loads again.
    cfg = later_stage_config(src_run, s1=60, s2=30, train=["coordinator"])
    a, b = tmp_path / "a", tmp_path / "b"
    # Only the interrupted run needs a checkpoint at every chunk (its kill point's);
    # orbax saves are most of this test's time.
    Trainer(cfg, a, env=PointReach(), progress=False, devices=1).run(checkpoint_every=100)
    Trainer(cfg, b, env=PointReach(), progress=False, devices=1).run(checkpoint_every=1, stop_after_chunks=5)
    Trainer(cfg, b, env=PointReach(), progress=False, devices=1).run(resume=True, checkpoint_every=100)

    def rows(p):
        with (p / "metrics.csv").open() as f:
            return [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in csv.DictReader(f)]

    assert rows(a) == rows(b) and len(rows(a)) > 5
    # --budget-s: a clean stop after the chunk that passes the wall time, latest written
    # whatever checkpoint_every says; resuming it gives the same run again.
    c = tmp_path / "c"
    tr = Trainer(cfg, c, env=PointReach(), progress=False, devices=1)
    tr.run(checkpoint_every=100, budget_s=0.0)
    assert tr.out_of_time and tr.chunk_index == 1 and (c / "checkpoints" / "latest").is_dir()
    Trainer(cfg, c, env=PointReach(), progress=False, devices=1).run(resume=True, checkpoint_every=100)
    assert rows(c) == rows(a)


def test_the_normaliser_learns_only_where_a_stage_lists_it():
    from mjx_posture.config import PARTS, StageConfig

    def learns(train):
        return bool(schedule.normalizer_trains(schedule.StageSpec.from_config(StageConfig(train=train))))

    assert learns(PARTS) and StageConfig().train == PARTS  # the default: everything learns
    assert not learns(("observers", "policies", "coordinator", "ptanh", "critic"))
    assert not learns(("coordinator",)) and not learns(("critic",))


def test_locked_critic_stage_freezes_the_normaliser(tmp_path):
    """Refinement (coordinator only, critic locked): Q(s, a) on a fixed batch is
    bit-identical across chunks, normaliser included, and the frozen observers stay
    bit-identical, while the coordinator trains."""
    cfg = short_config(stages=[dict(name="refine", episodes=10000, train=["coordinator"])])
    env = PointReach()
    k = jax.random.split(jax.random.PRNGKey(3), 2)
    obs = jax.random.normal(k[0], (16, env.observation_size))
    act = jax.random.uniform(k[1], (16, env.action_size))
    snaps = []
    for n in (2, 4):  # chunks
        tr = Trainer(cfg, tmp_path / str(n), env=PointReach(), progress=False, devices=1)
        carry = tr.run(checkpoint_every=100, stop_after_chunks=n)
        ts = jax.tree_util.tree_map(lambda x: x[0], carry.ts)
        observers = {name: v for name, v in ts.actor.items() if name.startswith("observer")}
        snaps.append(dict(q=tr.agent._q(ts.critic, ts.norm, obs, act), norm=ts.norm,
                          observers=observers, action=tr.agent.policy(ts.actor, ts.norm, obs),
                          updates=int(ts.updates)))
    a, b = jax.tree_util.tree_map(np.asarray, snaps)
    assert 0 < a["updates"] < b["updates"]
    np.testing.assert_array_equal(a["q"], b["q"])
    for x, y in zip(jax.tree_util.tree_leaves((a["norm"], a["observers"])),
                    jax.tree_util.tree_leaves((b["norm"], b["observers"]))):
        np.testing.assert_array_equal(x, y)
    assert float(b["norm"].count) == 0.0  # never moved from its start
    assert not np.array_equal(a["action"], b["action"])  # the coordinator did train


def test_warm_start_from_another_runs_policy_checkpoint(tmp_path, src_run):
    """``stages[0].init_from = RUN_DIR:NAME``: every seed starts from that run's actor and
    normaliser (a one-seed checkpoint fills all seeds), target included; a critic-only
    first stage keeps them exactly. (The source normalises its observations, so its
    normaliser is not the initial one; the warm-started run does not, so nothing moves it.)"""
    from mjx_posture.learn import checkpoint as ck

    src = src_run
    tree, _ = ck.load(src, "best_reward")
    assert float(np.asarray(tree["normalizer"]["count"])[0]) > 0
    cfg = short_config(num_seeds=3, normalize_obs=False,
                       stages=[dict(name="warmup", episodes=10000, train=["critic"],
                                    init_from=f"{src}:best_reward")])
    carry = Trainer(cfg, tmp_path / "warm", env=PointReach(), progress=False,
                    devices=1).run(checkpoint_every=100, stop_after_chunks=1)
    for s in range(3):
        for got, want in zip(jax.tree_util.tree_leaves(carry.ts.actor),
                             jax.tree_util.tree_leaves(tree["actor"])):
            np.testing.assert_array_equal(np.asarray(got)[s], np.asarray(want)[0])
        for got, want in zip(jax.tree_util.tree_leaves(carry.ts.actor_target),
                             jax.tree_util.tree_leaves(tree["actor"])):
            np.testing.assert_allclose(np.asarray(got)[s], np.asarray(want)[0], rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(np.asarray(carry.ts.norm.mean)[s], np.asarray(tree["normalizer"]["mean"])[0])
    assert int(np.asarray(carry.ts.updates).min()) > 0  # the critic did train
    with pytest.raises(C.ConfigError, match=r"stages\[0\].init_from.*RUN_DIR:NAME"):
        C.validate(toy_config(stages=[dict(name="s", init_from="best_reward")]))


def test_seeds_train_independently(tmp_path):
    # The warm start's config above: one compiled program for both.
    cfg = short_config(num_seeds=3, normalize_obs=False, stages=[dict(name="s1", episodes=40)])
    Trainer(cfg, tmp_path, env=PointReach(), progress=False, devices=1).run(checkpoint_every=100)
    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    seeds = {r["seed"] for r in rows}
    assert seeds == {"0", "1", "2"}
    returns = {s: [r["episode_return_mean"] for r in rows if r["seed"] == s] for s in seeds}
    assert returns["0"] != returns["1"] != returns["2"]
    from mjx_posture.learn import checkpoint as ck

    tree, _ = ck.load(tmp_path, "best_reward")
    assert tree["actor"]["coordinator"]["dense_0"]["kernel"].shape[0] == 3


def test_progress_counts_whichever_budget_ends_the_stage():
    from mjx_posture.learn.trainer_report import progress_fraction

    cfg = toy_config(num_seeds=2, num_envs=8, stages=[
        dict(name="s1", episodes=100),
        dict(name="s2", episodes=10**9, env_steps=800)])

    def frac(stage, episodes, iterations, finished=(False, False)):
        return progress_fraction(cfg, dict(stage=np.array(stage), stage_episodes=np.array(episodes),
                                           stage_iterations=np.array(iterations),
                                           finished=np.array(finished)))

    assert frac([0, 0], [50, 100], [10, 20]) == pytest.approx((0.5 + 1.0) / 4)
    # Agent 0: 400 of 800 env steps of stage 2 (its episode budget is far off).
    assert frac([1, 1], [50, 20], [50, 120]) == pytest.approx((1.5 + 2.0) / 4)
    assert frac([1, 1], [50, 20], [50, 120], finished=(True, True)) == 1.0


# ------------------------------------------------------------------------- config/CLI
def test_shipped_configs_load():
    paths = sorted((Path(__file__).parent.parent / "configs").glob("*.yaml"))
    assert len(paths) >= 7, paths  # baseline, iterative, their refinements, gpu_*, smoke
    for path in paths:
        cfg = C.load(path)
        assert cfg.stages and cfg.num_envs >= 1, path
        assert cfg.name == path.stem, path  # a config built on a base names itself
        again = C.from_dict(C.TrainConfig, C.to_dict(cfg))
        assert again == cfg, path
    # Shipped with the package: by name or as configs/NAME.yaml from any directory.
    assert C.builtin_configs() == sorted(p.stem for p in paths)
    import os

    here = os.getcwd()
    try:
        os.chdir(Path(__file__).parent / "fixtures")
        for name in ("smoke", "smoke.yaml", "configs/smoke.yaml"):
            assert C.load(name) == C.load(paths[[p.stem for p in paths].index("smoke")]), name
        with pytest.raises(C.ConfigError, match=r"'nope.yaml' does not exist; built-in configs: .*smoke"):
            C.load("nope.yaml")
    finally:
        os.chdir(here)


def test_config_base_states_only_the_change(tmp_path):
    (tmp_path / "parent.yaml").write_text(
        "name: parent\nseed: 3\nnum_envs: 8\nenv: {time_limit: 4.0, drop_height: {uniform: [0.0, 0.1]}}\n"
        "ddpg: {batch_size: 64, actor_lr: 0.001}\n"
        "stages:\n  - {name: a, episodes: 5, train: [critic]}\n  - {name: b, episodes: 7, cycle_every: 9}\n")
    (tmp_path / "child.yaml").write_text(
        "name: child\nbase: parent\nenv: {drop_height: 0.02, obs_noise: {uniform: [0.0, 0.04]}}\n"
        "ddpg: {batch_size: 32}\nstages: {1: {cycle_every: 3}}\n")
    (tmp_path / "grandchild.yaml").write_text("base: child.yaml\nstages:\n  - {name: only, episodes: 2}\n")
    parent, child = C.load(tmp_path / "parent.yaml"), C.load(tmp_path / "child.yaml")
    # Sections merge key by key; a distribution is replaced whole; stages patch by index.
    assert child == C.replace(
        parent, name="child",
        env=C.replace(parent.env, drop_height=C.fixed(0.02), obs_noise=C.uniform(0.0, 0.04)),
        ddpg=C.replace(parent.ddpg, batch_size=32),
        stages=(parent.stages[0], C.replace(parent.stages[1], cycle_every=3)))
    # Two levels; a list of stages replaces the base's; a name not restated is inherited.
    grand = C.load(tmp_path / "grandchild.yaml")
    assert grand == C.replace(child, stages=(C.StageConfig(name="only", episodes=2),))
    # The dumped config is whole: it loads alike without its base beside it.
    C.dump(child, tmp_path / "run.yaml")
    (tmp_path / "parent.yaml").unlink()
    assert "base" not in (tmp_path / "run.yaml").read_text()
    assert C.load(tmp_path / "run.yaml") == child
    # A shipped config as the base, from any directory.
    (tmp_path / "s.yaml").write_text("base: smoke\nseed: 11\n")
    assert C.load(tmp_path / "s.yaml") == C.replace(C.load("smoke"), seed=11)


@pytest.mark.parametrize("text,match", [
    ("base: nope\n", r"base: config file 'nope' does not exist; built-in configs: .*smoke"),
    ("base: 3\n", r"base: expected the name of a config file or of a built-in config"),
    ("base: loop\n", r"base: 'loop' leads back to itself \(loop.yaml -> loop.yaml\)"),
    ("base: smoke\nstages: {7: {episodes: 1}}\n", r"stages: a mapping patches the base's stages by index; allowed: 0..\d+, got 7"),
    ("base: smoke\nstages: {first: {episodes: 1}}\n", r"allowed: 0..\d+, got 'first'"),
    ("base: smoke\nddpg: {batchsize: 3}\n", r"ddpg: unknown key\(s\) \['batchsize'\]"),
])
def test_config_base_errors_name_the_field(tmp_path, text, match):
    (tmp_path / "loop.yaml").write_text(text)
    with pytest.raises(C.ConfigError, match=match):
        C.load(tmp_path / "loop.yaml")


def test_ppo_config_base_merges_sections(tmp_path):
    """A PPO config states its change on a base (read without Brax; load_config then
    checks every key against Brax's functions, tests/test_ppo.py)."""
    from mjx_posture.learn import ppo

    default = ppo.read_config("default")
    (tmp_path / "small.yaml").write_text("base: default\nppo: {num_envs: 64}\nenv: {obs_noise: 0.01}\n")
    (tmp_path / "smaller.yaml").write_text("base: small\nppo: {batch_size: 8}\n")
    got = ppo.read_config(tmp_path / "smaller.yaml")
    want = {**default, "env": {**default["env"], "obs_noise": 0.01},
            "ppo": {**default["ppo"], "num_envs": 64, "batch_size": 8}}
    assert got == want and ppo.read_config("default") == default
    (tmp_path / "loop.yaml").write_text("base: loop\n")
    with pytest.raises(SystemExit, match=r"base: 'loop' leads back to itself"):
        ppo.read_config(tmp_path / "loop.yaml")
    (tmp_path / "nobase.yaml").write_text("base: nope\n")
    with pytest.raises(SystemExit, match="base: --config 'nope': no such file; built-in PPO configs: actor_from_clone, default"):
        ppo.read_config(tmp_path / "nobase.yaml")


@pytest.mark.parametrize("override,match", [
    ("ddpg.batchsize=3", r"unknown key 'ddpg.batchsize'.*allowed.*batch_size"),
    ("ddpg.batch_size=big", r"ddpg.batch_size: expected an integer"),
    ("ddpg.gamma=1.5", r"gamma: must be in \[0, 1\)"),
    ("stages.0.train=[observers, brains]", r"unknown part\(s\) \['brains'\]"),
    ("stages.0.train=[coordinator, normalizer]", r"'normalizer' learns only together with 'observers' and 'critic'"),
    ("env.obs_noise=-0.1", r"obs_noise: values must lie in \[0.0, 1.0\]"),
    ("network.num_policies=0", r"num_policies: must be >= 1"),
    ("ddpg.unroll_updates=0", r"ddpg.unroll_updates: must be an integer >= 1, got 0"),
])
def test_bad_config_fails_before_compiling(override, match, capsys):
    from mjx_posture.train import main

    with pytest.raises(SystemExit) as e:
        main(["--config", "configs/smoke.yaml", "--set", override, "--out", "/nonexistent/x"])
    assert e.value.code != 0
    import re

    assert re.search(match, str(e.value)), str(e.value)


def test_unknown_yaml_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nddpg: {batch: 3}\n")
    with pytest.raises(C.ConfigError, match=r"ddpg: unknown key\(s\) \['batch'\]"):
        C.load(p)
    with pytest.raises(C.ConfigError, match="does not exist"):
        C.load(tmp_path / "missing.yaml")


def test_cli_help(capsys):
    from mjx_posture.train import main

    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--config", "--out", "--set", "--seeds", "--resume"):
        assert flag in out


def test_monte_carlo_diagnostic_is_the_discounted_return_of_each_episode():
    from mjx_posture.learn import diagnostics as dg

    mc = dg.MonteCarlo.create(2)
    w = jnp.full((2, 8), 1 / 8)
    a = jnp.full((2, 22), 0.5)
    # env 0: an episode of rewards 1, 2, 3 ending in a fall; env 1 breaks at step 2.
    seq = [(True, [1.0, 5.0], [False, False], [True, True]),
           (False, [2.0, jnp.nan], [False, False], [True, False]),
           (False, [3.0, 1.0], [True, False], [True, True])]
    for t, (first, r, fell, valid) in enumerate(seq):
        mc, st = dg.step_stats(mc, jnp.array([first, first or t == 2]), jnp.array([7.0 + t, 9.0]),
                               jnp.array(r), jnp.array(fell), jnp.array(valid), a, w, {}, 0.5)
    assert float(st["mc_episodes"]) == 1
    assert float(st["q_start_sum"]) == pytest.approx(7.0)  # Q at the episode's first step
    assert float(st["mc_return_sum"]) == pytest.approx(1 + 0.5 * 2 + 0.25 * 3)
    assert float(mc.ret[1]) == pytest.approx(1.0)  # env 1 restarted after breaking
    assert float(st["entropy_sum"]) == pytest.approx(2 * np.log(8), rel=1e-5)
