"""Brax's PPO on our env through the Brax wrapper (needs the optional extra ``brax``)."""

from __future__ import annotations

import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("brax")

from mjx_posture.learn import ppo  # noqa: E402

# One evaluation (after training): Brax's initial one (num_evals >= 2) compiles its
# evaluation unroll a second time, ~40 s on 2 cores (its first state is uncommitted, the
# unroll's output committed), and shows nothing more of ours.
TINY = ["--set", "ppo.num_timesteps=320", "--set", "ppo.num_envs=8", "--set", "ppo.episode_length=10",
        "--set", "ppo.unroll_length=5", "--set", "ppo.batch_size=8", "--set", "ppo.num_minibatches=2",
        "--set", "ppo.num_updates_per_batch=1", "--set", "ppo.num_evals=1", "--set", "ppo.num_eval_envs=4",
        "--set", "network.policy_hidden_layer_sizes=[16]", "--set", "network.value_hidden_layer_sizes=[16]"]


def test_ppo_trains_saves_and_evaluates(tmp_path):
    from mjx_posture.eval import evaluate

    out = tmp_path / "ppo"
    assert ppo.main(TINY + ["--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "progress.csv").open()))
    assert len(rows) == 1 and int(rows[-1]["env_steps"]) >= 320
    for r in rows:  # 10-step episodes: nobody falls, nothing breaks, 0.1 s standing
        assert float(r["episode_broken"]) == 0.0
        assert float(r["episode_standing_s"]) == pytest.approx(0.1, abs=1e-6)
    assert json.loads((out / "ppo.json").read_text())["config"]["ppo"]["num_envs"] == 8
    policy, params, _ = ppo.load_policy(out)
    obs = jnp.zeros((3, 169))
    u = np.asarray(policy.policy(params, None, obs))
    assert u.shape == (3, 22) and np.all((u >= 0) & (u <= 1))
    with pytest.raises(SystemExit, match="already holds a PPO run"):
        ppo.main(TINY + ["--out", str(out)])
    assert ppo.main(TINY + ["--out", str(out), "--resume"]) == 0  # all steps done: nothing to do
    # The paper's protocols on the PPO policy, like any agent (--episode-seconds 0: no
    # example episode recorded, so none is exported).
    assert evaluate.main(["--run", str(out), "--protocol", "drop", "--horizon", "0.2", "--per-condition", "1",
                          "--seeds", "10638", "--episode-seconds", "0", "--no-figures",
                          "--out", str(tmp_path / "eval")]) == 0
    res = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert res["ppo"]["protocols"]["drop"]["n"] == 10 and res["ppo"]["protocols"]["drop"]["nonfinite"] == 0
    assert not list((tmp_path / "eval").glob("*_episode.*"))


def test_a_run_killed_while_brax_evaluated_gets_its_row_on_resume(tmp_path, monkeypatch):
    """Brax saves an evaluation point's parameters (``policy_params_fn``) before it
    evaluates them (``progress_fn``), so a kill in between leaves parameters without their
    row, as a GPU call's time limit did (RESULTS.md, PPO seed 1). The resumed call's first
    evaluation (its step 0, with num_evals >= 2) is of those parameters and fills the row
    in; a row already written is never written twice. Brax's ``train`` is replaced by one
    that calls back in its order: its bookkeeping, not its learning, is under test."""
    import functools
    from types import SimpleNamespace

    from brax.training.agents.ppo import networks
    from brax.training.agents.ppo import train as brax_train

    class Killed(Exception):
        pass

    kill_at = [None]

    @functools.wraps(brax_train.train)  # its signature: the config's keys are checked against it
    def train(progress_fn, policy_params_fn, restore_params, num_timesteps, num_evals, **_):
        params = restore_params or ({}, {"w": np.zeros(2)}, {})
        progress_fn(0, {"eval/episode_standing_s": 0.1})  # Brax's first evaluation (num_evals >= 2)
        per = num_timesteps // (num_evals - 1)
        for i in range(1, num_evals):
            policy_params_fn(i * per, None, params)
            if i * per == kill_at[0]:
                raise Killed
            progress_fn(i * per, {"eval/episode_standing_s": 0.1})
        return None, params, {}

    monkeypatch.setattr(ppo, "_brax", lambda: (SimpleNamespace(train=train), networks))
    out, steps = tmp_path / "ppo", lambda: [int(r["env_steps"]) for r in csv.DictReader((out / "progress.csv").open())]
    args = ["--out", str(out), "--set", "ppo.num_evals=3"]
    kill_at[0] = 320
    with pytest.raises(Killed):
        ppo.main(args + ["--set", "ppo.num_timesteps=320"])
    assert steps() == [0, 160] and ppo.load_policy(out) is not None  # 320's parameters, no row
    kill_at[0] = None
    assert ppo.main(args + ["--set", "ppo.num_timesteps=640", "--resume"]) == 0
    assert steps() == [0, 160, 320, 480, 640]  # 320's row from the resumed call's first evaluation
    assert ppo.main(args + ["--set", "ppo.num_timesteps=800", "--resume"]) == 0
    assert steps() == [0, 160, 320, 480, 640, 720, 800]  # 640's row not repeated


def test_replicated_state_is_sharded_as_brax_pmap_returns_it():
    """The device_put_replicated that ppo provides where JAX removed it shards over a mesh
    named as Brax's pmap axis, so a pmapped function's output has its input's sharding
    and its second call reuses the first compilation (else every PPO run compiled its
    training epoch twice and its evaluation four times)."""
    from brax.training.agents.ppo import train as brax_train

    assert ppo.PMAP_AXIS == brax_train._PMAP_AXIS_NAME
    if hasattr(jax, "device_put_replicated"):
        pytest.skip("this JAX still has device_put_replicated")
    from jax import monitoring

    compiles = []

    def count(name, *_, **__):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles.append(name)

    with ppo._brax_on_new_jax():
        x = jax.device_put_replicated({"w": jnp.arange(3.0)}, jax.local_devices()[:1])
    f = jax.pmap(lambda t: {"w": t["w"] * 1.5 + 0.25}, axis_name=ppo.PMAP_AXIS)  # compiled here only
    monitoring.register_event_duration_secs_listener(count)
    try:
        y = f(x)
        first = len(compiles)
        f(y)
    finally:
        monitoring.unregister_event_duration_listener(count)
    assert y["w"].sharding == x["w"].sharding and first >= 1 and len(compiles) == first


def test_ppo_config_errors_name_the_key(tmp_path):
    with pytest.raises(SystemExit, match=r"config section 'ppo': unknown key\(s\) \['num_env'\]; allowed: .*num_envs"):
        ppo.load_config("default", ["ppo.num_env=4"])
    with pytest.raises(SystemExit, match="expected SECTION.KEY=VALUE"):
        ppo.load_config("default", ["num_envs=4"])
    with pytest.raises(SystemExit, match="built-in PPO configs: actor_from_clone, default"):
        ppo.load_config("nope")
    with pytest.raises(SystemExit, match="--resume: no ppo_params.pkl"):
        ppo.main(["--out", str(tmp_path / "none"), "--resume"])


def test_brax_wrapper_maps_actions_and_counts_endings():
    from brax.envs.wrappers.training import wrap

    from mjx_posture.learn.brax_env import BraxPostureEnv, excitation

    np.testing.assert_allclose(np.asarray(excitation(jnp.array([-1.0, 0.0, 1.0]))), [0, 0.5, 1])
    env = BraxPostureEnv(drop_height=0.0)
    assert (env.observation_size, env.action_size, env.backend) == (169, 22, "mjx")
    wrapped = wrap(env, episode_length=3, action_repeat=1)
    s = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    step = jax.jit(wrapped.step)
    for _ in range(3):
        s = step(s, jnp.zeros((2, 22)))
    # Brax's episode limit truncates (not a fall), and the sums are per-episode.
    assert np.all(np.asarray(s.info["truncation"]) == 1.0)
    ep = s.info["episode_metrics"]
    np.testing.assert_allclose(np.asarray(ep["standing_s"]), 0.03, atol=1e-6)
    assert np.all(np.asarray(ep["broken"]) == 0) and np.all(np.asarray(ep["fell"]) == 0)


# --- the paper's actor as PPO's policy (mjx_posture.learn.ppo_actor) --------------------

def _actor_config(tmp_path, **actor):
    import yaml

    cfg = dict(env=dict(drop_height=0.0), network=dict(value_hidden_layer_sizes=[16]),
               ppo=dict(num_timesteps=80, num_envs=8, episode_length=10, unroll_length=5, batch_size=8,
                        num_minibatches=1, num_updates_per_batch=1, num_evals=1, num_eval_envs=4,
                        normalize_observations=False, learning_rate=1e-3),
               actor=dict(init_from="pretrained:clone_es", **actor))
    path = tmp_path / "ppo_actor.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


@pytest.fixture(scope="module")
def clone_start():
    from mjx_posture.learn import ppo_actor

    return ppo_actor.start(ppo_actor.ActorSpec(), 0)


def test_papers_actor_policy_stops_the_gradient_of_what_it_does_not_train(clone_start):
    """Brax's PPO loss reaches the policy only through its network's apply: the gradient
    of the log-likelihood of fixed actions is zero on every leaf the actor section leaves
    out (the normaliser included), and on the whole policy during the value warm-up."""
    from brax.training.distribution import NormalDistribution

    from mjx_posture.learn import ppo_actor, treepaths
    from mjx_posture.learn.ddpg import Normalizer

    net, start = clone_start
    obs = jax.random.normal(jax.random.PRNGKey(1), (4, 169)) * 0.1
    act = jax.random.uniform(jax.random.PRNGKey(2), (4, 22), minval=-1.0, maxval=1.0)
    dist = NormalDistribution(22)

    def grads(frozen_policy, **actor):
        spec = ppo_actor.ActorSpec(**actor)
        nets = ppo_actor.make_factory(spec, net, start, {}, frozen_policy)(169, 22, lambda o, p: o)
        loss = lambda p: -dist.log_prob(nets.policy_network.apply(None, p, obs), act).sum()  # noqa: E731
        return {treepaths.join(k): float(jnp.abs(v).max()) for k, v in treepaths.flatten(jax.grad(loss)(start)).items()}

    g = grads(False, train=("coordinator",))
    assert all(v > 0 for k, v in g.items() if k.startswith("actor/coordinator/")), g
    assert all(v > 0 for k, v in g.items() if k == "log_std")
    assert all(v == 0 for k, v in g.items() if k.startswith(("norm/", "actor/policy_", "actor/observer_", "actor/ptanh")))
    assert all(v == 0 for v in grads(True).values())
    assert grads(False, learn_std=False)["log_std"] == 0
    # The deterministic action is the actor's own excitation, in Brax's [-1, 1].
    nets = ppo_actor.make_factory(ppo_actor.ActorSpec(), net, start, {})(169, 22, lambda o, p: o)
    loc, scale = nets.policy_network.apply(None, start, obs)
    from mjx_posture.learn.checkpoint import load_policy_source

    agent = load_policy_source("pretrained:clone_es")[0]
    u = agent.policy(start["actor"], Normalizer(**start["norm"]), obs)
    np.testing.assert_allclose(np.asarray(loc), 2 * np.asarray(u) - 1, atol=1e-6)
    np.testing.assert_allclose(np.asarray(scale), 2 * 0.04, rtol=1e-5)


def test_ppo_on_the_papers_actor_warms_up_the_value_then_resumes_training_what_it_names(tmp_path, clone_start):
    from mjx_posture.learn import treepaths
    from mjx_posture.learn.ddpg import Normalizer

    out = tmp_path / "ppo_actor"
    cfg = _actor_config(tmp_path, train=["coordinator"], value_warmup_steps=40)
    start = treepaths.flatten(clone_start[1])

    def moved():
        saved = treepaths.flatten(ppo.load_policy(out)[1][1])
        return sorted(treepaths.join(k) for k in start if not np.array_equal(np.asarray(start[k]), np.asarray(saved[k])))

    # A budget that ends with the warm-up (40 steps, one epoch): the policy is the clone's, bit for bit.
    assert ppo.main(["--config", cfg, "--out", str(out), "--set", "ppo.num_timesteps=40"]) == 0
    assert moved() == []
    # Resumed with a larger budget, it goes on in the training phase, which moves only what it names.
    assert ppo.main(["--config", cfg, "--out", str(out), "--set", "ppo.num_timesteps=80", "--resume"]) == 0
    rows = list(csv.DictReader((out / "progress.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [40, 80]  # one evaluation per call, no repeat
    assert all(float(r["episode_broken"]) == 0 for r in rows)
    changed = moved()
    assert changed and all(k.startswith(("actor/coordinator/", "log_std")) for k in changed), changed
    policy, params, meta = ppo.load_policy(out)
    assert meta["actor_network"]["num_policies"] == 8
    # evaluate's view of the run: the deterministic policy is the trained actor's output
    from mjx_posture.learn.checkpoint import load_policy_source

    obs = jax.random.normal(jax.random.PRNGKey(3), (3, 169)) * 0.1
    agent = load_policy_source("pretrained:clone_es")[0]
    np.testing.assert_allclose(np.asarray(policy.policy(params, None, obs)),
                               np.asarray(agent.policy(params[1]["actor"], Normalizer(**params[1]["norm"]), obs)),
                               atol=1e-6)


def test_a_fresh_papers_actor_has_the_clones_structure_and_a_unit_normaliser(clone_start):
    from mjx_posture.learn import ppo_actor

    net, fresh = ppo_actor.start(ppo_actor.ActorSpec(init_from=""), 0)
    assert jax.tree_util.tree_structure(fresh) == jax.tree_util.tree_structure(clone_start[1])
    np.testing.assert_array_equal(np.asarray(fresh["norm"]["mean"]), 0.0)
    np.testing.assert_array_equal(np.asarray(fresh["norm"]["var"]), 1.0)


def test_ppo_actor_config_errors_name_the_field(tmp_path):
    with pytest.raises(SystemExit, match=r"'actor': unknown key\(s\) \['trian'\]; allowed: init_from, train"):
        ppo.load_config(_actor_config(tmp_path), ["actor.trian=[coordinator]"])
    with pytest.raises(SystemExit, match="ppo.normalize_observations: must be false with actor.init_from"):
        ppo.load_config(_actor_config(tmp_path), ["ppo.normalize_observations=true"])
    with pytest.raises(SystemExit, match="ppo.normalize_observations: must be true with actor.init_from: ''"):
        ppo.load_config(_actor_config(tmp_path), ["actor.init_from=''"])
    with pytest.raises(SystemExit, match=r"'network': \['policy_hidden_layer_sizes'\] do not apply"):
        ppo.load_config(_actor_config(tmp_path), ["network.policy_hidden_layer_sizes=[8]"])
    with pytest.raises(SystemExit, match=r"actor.init_std: 0; allowed: a number in \(0.001, 1\]"):
        ppo.load_config(_actor_config(tmp_path), ["actor.init_std=0"])
    with pytest.raises(SystemExit, match=r"'actor': train: \['legs'\] names no actor parameters; allowed: observers"):
        ppo.main(["--config", _actor_config(tmp_path, train=["legs"]), "--out", str(tmp_path / "bad")])
    # A run without an actor section (Brax's MLP policy) cannot be resumed as the actor's.
    import pickle

    mlp = tmp_path / "mlp"
    mlp.mkdir()
    (mlp / "ppo.json").write_text(json.dumps(dict(config={}, seed=0)))
    (mlp / ppo.PARAMS).write_bytes(pickle.dumps(dict(params=(None, {}, None), env_steps=0)))
    with pytest.raises(SystemExit, match="--resume: .* was not trained with an 'actor' section"):
        ppo.main(["--config", _actor_config(tmp_path), "--out", str(mlp), "--resume"])
