"""Behaviour cloning (DAgger) of a teacher into the paper's modular actor."""

from __future__ import annotations

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture.learn import checkpoint as ck
from mjx_posture import config as cfgmod
from mjx_posture.learn import imitation
from mjx_posture.learn.ddpg import Normalizer
from mjx_posture.sim.env import OBS_SIZE


def test_fit_drives_the_actor_to_the_teacher():
    """Adam on the MSE takes the paper's actor (smoke network) to a linear teacher on
    random observations; zero-weight samples are never drawn."""
    agent = ck.make_agent(cfgmod.load("smoke"))
    actor = agent.init(jax.random.PRNGKey(0)).actor
    obs = jax.random.normal(jax.random.PRNGKey(1), (512, OBS_SIZE))
    W = 0.3 * jax.random.normal(jax.random.PRNGKey(2), (OBS_SIZE, 22)) / np.sqrt(OBS_SIZE)
    target = jax.nn.sigmoid(obs @ W)
    norm = Normalizer.create(OBS_SIZE).update(obs)
    before = float(jnp.mean((agent.policy(actor, norm, obs) - target) ** 2))
    fit = imitation.make_fit(agent, batch=64, lr=3e-3)
    weight = jnp.ones(512).at[256:].set(0.0)
    bad = target.at[256:].set(jnp.nan)  # would poison the fit if a zero-weight row were drawn
    fitted, loss = fit(actor, norm, obs, bad, weight, jax.random.PRNGKey(3), 300)
    after = float(jnp.mean((agent.policy(fitted, norm, obs[:256]) - target[:256]) ** 2))
    assert np.isfinite(float(loss)) and after < 0.2 * before, (before, after)


def test_collect_keeps_states_and_counts_falls_and_breaks():
    """On the toy env: a policy that turns NaN breaks its episodes; their states are not
    valid. A fine policy's states all are."""
    from mjx_posture.sim.toy_env import PointReach

    class Breaking(PointReach):
        def _step(self, state, action):
            new = super()._step(state, action)
            bad = jnp.any(jnp.isnan(action)).astype(jnp.float32)
            return new.replace(done=jnp.maximum(new.done, bad),
                               info=dict(new.info, nonfinite=new.info["nonfinite"] + bad,
                                         terminated=jnp.maximum(new.info["terminated"], bad)))

    env = Breaking(horizon=5, auto_reset=False)
    act = lambda p, o: jnp.broadcast_to(p, o.shape[:-1] + (2,))  # noqa: E731
    obs, valid, fell = imitation.collect(env, act, jnp.float32(0.1), 3, 7, jax.random.PRNGKey(0))
    assert obs.shape[:2] == (7, 3) and bool(jnp.all(valid))
    assert not bool(jnp.any(fell))  # 5-step episodes end by their time limit, not a fall
    assert np.unique(np.asarray(obs[:, 0, -1])).size > 1  # fresh episodes follow
    obs, valid, fell = imitation.collect(env, act, jnp.float32(jnp.nan), 3, 7, jax.random.PRNGKey(0))
    assert not bool(jnp.any(valid)) and not bool(jnp.any(fell))  # broken, never a fall


@pytest.mark.slow
def test_imitation_cli_writes_an_evaluable_run(tmp_path):
    """End to end on the real env (slow: four compiled programs)."""
    out = tmp_path / "bc"
    assert imitation.main(["--config", "smoke", "--envs", "2", "--seconds", "0.05", "--rounds", "2",
                           "--fit-steps", "5", "--batch", "8", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "imitation.csv").open()))
    assert [r["rollout_by"] for r in rows] == ["teacher", "student"]
    assert int(rows[1]["states"]) == 2 * 2 * 5 and rows[0]["broken_states"] == "0"
    agent, actors, norm, cfg, meta = ck.load_policy(out, "imitation")
    assert norm.mean.shape == (1, OBS_SIZE) and meta["rounds"] == 2
    with pytest.raises(SystemExit, match="already holds an imitation run"):
        imitation.main(["--config", "smoke", "--out", str(out)])
