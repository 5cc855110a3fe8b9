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
    # The paper's protocols on the PPO policy, like any agent.
    assert evaluate.main(["--run", str(out), "--protocol", "drop", "--horizon", "0.2", "--per-condition", "1",
                          "--seeds", "10638", "--episode-seconds", "0.1", "--no-figures",
                          "--out", str(tmp_path / "eval")]) == 0
    res = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert res["ppo"]["protocols"]["drop"]["n"] == 10 and res["ppo"]["protocols"]["drop"]["nonfinite"] == 0


def test_ppo_config_errors_name_the_key(tmp_path):
    with pytest.raises(SystemExit, match=r"config section 'ppo': unknown key\(s\) \['num_env'\]; allowed: .*num_envs"):
        ppo.load_config("default", ["ppo.num_env=4"])
    with pytest.raises(SystemExit, match="expected SECTION.KEY=VALUE"):
        ppo.load_config("default", ["num_envs=4"])
    with pytest.raises(SystemExit, match="built-in PPO configs: default"):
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
