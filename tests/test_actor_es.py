"""The paper's actor as a controller for ES: ``es --actor``."""

from __future__ import annotations

import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture.learn import checkpoint as ck
from mjx_posture.learn import es, shipped
from mjx_posture.learn.actor_controller import ActorController
from mjx_posture.sim.env import OBS_SIZE


def test_actor_controller_searches_only_what_it_names_and_acts_as_the_actor():
    ctrl, cfg, _ = ActorController.load("pretrained:clone_es", train=["coordinator/dense_1", "ptanh"])
    assert sorted(ctrl.init()) == ["coordinator/dense_1/bias", "coordinator/dense_1/kernel",
                                   "ptanh/k/bias", "ptanh/k/kernel", "ptanh/x0/bias", "ptanh/x0/kernel"]
    assert sum(x.size for x in ctrl.init().values()) == 256 * 8 + 8 + 2 * (22 * 22 + 22)
    _, clone, clone_norm, _, _ = shipped.load("clone_es")
    full = jax.tree_util.tree_map(lambda x: jnp.asarray(x[0]), clone)
    obs = jax.random.normal(jax.random.PRNGKey(0), (3, OBS_SIZE))
    want = ctrl.agent.policy(full, jax.tree_util.tree_map(lambda x: x[0], clone_norm), obs)
    np.testing.assert_array_equal(np.asarray(ctrl.policy(ctrl.init(), None, obs)), np.asarray(want))
    # A changed searched layer changes the action; the rest stays the source's.
    moved = jax.tree_util.tree_map(lambda x: x + 0.1, ctrl.init())
    assert not np.allclose(np.asarray(ctrl.policy(moved, None, obs)), np.asarray(want))
    # With a leading seed axis the frozen parameters are broadcast to it.
    whole = ctrl.actor(jax.tree_util.tree_map(lambda x: jnp.stack([x, x + 1.0]), ctrl.init()))
    assert jax.tree_util.tree_structure(whole) == jax.tree_util.tree_structure(full)
    np.testing.assert_array_equal(np.asarray(whole["coordinator"]["dense_0"]["kernel"][1]),
                                  np.asarray(full["coordinator"]["dense_0"]["kernel"]))
    np.testing.assert_array_equal(np.asarray(whole["coordinator"]["dense_1"]["bias"][1]),
                                  np.asarray(full["coordinator"]["dense_1"]["bias"]) + 1.0)
    # Whole parts and modules too; a name that matches nothing is refused with the choices.
    ctrl2, _, _ = ActorController.load("pretrained:clone_es", train=["coordinator", "policy_3"])
    assert {k.split("/")[0] for k in ctrl2.init()} == {"coordinator", "policy_3"}
    with pytest.raises(ValueError, match=r"\['critic'\] names no actor parameters; allowed: observers, "
                                         r"policies, coordinator, ptanh, a module \(coordinator, "):
        ActorController.load("pretrained:clone_es", train=["critic"])


def test_es_on_the_actor_writes_a_policy_checkpoint_evaluate_reads(tmp_path):
    """``es --actor``: the search starts exactly at the source (generation 0's mean is the
    clone), scores members in the env ``--set`` gives, and leaves config.yaml and the
    ``es_mean`` policy checkpoint, which load like a training run's."""
    out = tmp_path / "es_actor"
    args = ["--actor", "pretrained:clone_es", "--train", "ptanh", "--popsize", "2",
            "--envs-per-member", "1", "--seconds", "0.03", "--generations", "1", "--seeds", "2",
            "--set", "obs_noise=0.01", "--drop", "0.0", "0.01", "--out", str(out)]
    assert es.main(args) == 0
    rows = list(csv.DictReader((out / "es.csv").open()))
    assert [int(r["seed"]) for r in rows] == [0, 1] and all(int(r["broken"]) == 0 for r in rows)
    record = json.loads((out / "es.json").read_text())
    assert record["sigma"] == es.SIGMA["actor"] and record["env"]["obs_noise"] == 0.01
    agent, actors, norm, cfg, meta = ck.load_policy(out, es.ACTOR_CHECKPOINT)
    assert cfg.num_seeds == 2 and cfg.env.time_limit == pytest.approx(1.03)
    assert meta["generation"] == 1 and meta["searched"] == ["ptanh"]
    _, clone, clone_norm, _, _ = shipped.load("clone_es")
    for s in range(2):  # one Adam step moved the searched part only; the normaliser is the clone's
        np.testing.assert_array_equal(np.asarray(actors["policy_3"]["dense_1"]["kernel"][s]),
                                      np.asarray(clone["policy_3"]["dense_1"]["kernel"][0]))
        np.testing.assert_array_equal(np.asarray(norm.mean[s]), np.asarray(clone_norm.mean[0]))
        assert not np.array_equal(np.asarray(actors["ptanh"]["k"]["kernel"][s]),
                                  np.asarray(clone["ptanh"]["k"]["kernel"][0]))
    with pytest.raises(SystemExit, match="names no actor parameters; allowed: observers"):
        es.main(args[:2] + ["--train", "critic", "--out", str(tmp_path / "bad")])
    with pytest.raises(SystemExit, match="unknown key 'obs_nois'"):
        es.main(args[:2] + ["--set", "obs_nois=0.1", "--out", str(tmp_path / "bad")])
