"""Feedback controllers and the evolution strategy that tunes them."""

from __future__ import annotations

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture import es
from mjx_posture.controllers import LinearFeedback


def test_linear_feedback_is_a_policy_around_the_standing_pose(env):
    ref = LinearFeedback.standing_reference(env)
    ctrl = LinearFeedback(ref)
    params = ctrl.init(0.05)
    assert sum(x.size for x in jax.tree_util.tree_leaves(params)) == 1078
    u = ctrl.policy(params, None, jnp.asarray(ref))
    np.testing.assert_allclose(np.asarray(u), 0.05, rtol=1e-5)  # no error, no feedback
    # A pelvis pitched forward (body_rot of the pelvis) moves the excitations by W.
    params = dict(params, W=params["W"].at[:, -3].set(1.0))
    obs = jnp.asarray(ref).at[ctrl.index[-3]].add(0.5)
    u2 = ctrl.policy(params, None, jnp.stack([obs, obs]))
    assert u2.shape == (2, 22) and np.all(np.asarray(u2) > 0.05)
    assert np.allclose(np.asarray(ctrl.rollout_fn()(params, obs, None)), np.asarray(u2[0]))


def test_es_runs_and_resumes(tmp_path):
    out = tmp_path / "es"
    base = ["--popsize", "4", "--envs-per-member", "2", "--seconds", "0.05", "--out", str(out),
            "--checkpoint-every", "1", "--drop", "0.0", "0.02"]
    assert es.main(base + ["--generations", "2"]) == 0
    rows = list(csv.DictReader((out / "es.csv").open()))
    assert [int(r["generation"]) for r in rows] == [1, 2]
    assert all(float(r["fitness_max"]) <= 0.05 + 2e-3 and r["broken"] == "0" for r in rows)
    first = np.load(out / "controller.npz")
    assert first["W"].shape == (22, 48) and int(first["generation"]) == 2
    with pytest.raises(SystemExit, match="already holds an ES run"):
        es.main(base + ["--generations", "3"])
    assert es.main(base + ["--generations", "3", "--resume"]) == 0
    rows = list(csv.DictReader((out / "es.csv").open()))
    assert [int(r["generation"]) for r in rows] == [1, 2, 3]
    assert not np.array_equal(np.load(out / "controller.npz")["W"], first["W"])  # it moved
    with pytest.raises(SystemExit, match="--resume: no checkpoint 'latest'"):
        es.main(base + ["--generations", "1", "--resume", "--out", str(tmp_path / "none")])
    with pytest.raises(SystemExit, match="popsize must be even"):
        es.main(base[:1] + ["5"] + base[2:] + ["--out", str(tmp_path / "odd")])


def test_es_scores_a_broken_episode_zero_and_counts_it():
    """A member whose episode breaks (here: NaN excitations) scores 0, counted as broken;
    on a toy env, so that nothing heavy compiles."""
    from mjx_posture.toy_env import PointReach

    class BreakingReach(PointReach):
        def _step(self, state, action):
            new = super()._step(state, action)
            bad = jnp.any(jnp.isnan(action)).astype(jnp.float32)
            return new.replace(done=jnp.maximum(new.done, bad),
                               info=dict(new.info, nonfinite=new.info["nonfinite"] + bad))

    class Constant:
        def init(self):
            return {"u": jnp.full((2,), 0.5)}

        def policy(self, params, norm, obs, details=False):
            return jnp.broadcast_to(params["u"], obs.shape[:-1] + (2,))

    opt = es.OpenES(BreakingReach(auto_reset=False), Constant(), popsize=2, envs_per_member=3, seconds=0.5)
    thetas = jnp.array([[jnp.nan, 0.5], [0.5, 0.5]])
    score, broken = opt.fitness(thetas, jax.random.PRNGKey(1))
    assert np.all(np.asarray(broken[0])) and np.all(np.asarray(score[0]) == 0.0)
    assert not np.any(np.asarray(broken[1])) and np.all(np.asarray(score[1]) > 0.0)
