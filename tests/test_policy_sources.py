"""Policies named as sources: a shipped agent (``pretrained:NAME``) or a run's checkpoint."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from mjx_posture.config import NetworkConfig
from mjx_posture.learn import checkpoint as ck
from mjx_posture.learn import shipped


def test_a_policy_source_is_a_shipped_agent_or_a_runs_checkpoint():
    _, actors, norm, cfg, meta = shipped.load("clone_es")
    for source in ("pretrained:clone_es", "pretrained"):
        _, a2, n2, cfg2, meta2 = ck.load_policy_source(source)
        assert meta2["checkpoint"] == "pretrained:clone_es" and cfg2 == cfg
        for x, y in zip(jax.tree_util.tree_leaves((actors, norm)), jax.tree_util.tree_leaves((a2, n2))):
            np.testing.assert_array_equal(x, y)
    with pytest.raises(ck.CheckpointError, match="no pretrained agent 'nope'; available: clone_es"):
        ck.load_policy_source("pretrained:nope")
    with pytest.raises(ck.CheckpointError, match=r"expected RUN_DIR:NAME .* or pretrained\[:NAME\]"):
        ck.load_policy_source("runs/somewhere")


def test_a_warm_start_from_a_shipped_agent_fills_every_row():
    """``init_from: pretrained:NAME``: the trainer's warm start reads the shipped file."""
    from types import SimpleNamespace

    from mjx_posture.learn.trainer_checkpoints import TrainerCheckpoints

    host = SimpleNamespace(num_agents=3, cfg=SimpleNamespace(num_seeds=3, network=NetworkConfig()))
    policy = TrainerCheckpoints.policy_rows(host, "pretrained:clone_es")
    _, actors, norm, _, _ = shipped.load("clone_es")
    for got, want in zip(jax.tree_util.tree_leaves((policy.actor, policy.norm)),
                         jax.tree_util.tree_leaves((actors, norm))):
        assert got.shape[0] == 3
        for row in range(3):
            np.testing.assert_array_equal(np.asarray(got[row]), np.asarray(want[0]))
    # A run with the per-muscle coordinator starts from the same clone, its coordinator's
    # last layer repeated for each of the 22 muscles (the same actions: test_learning.py).
    host.cfg.network = NetworkConfig(per_muscle_coordination=True)
    wide = TrainerCheckpoints.policy_rows(host, "pretrained:clone_es").actor["coordinator"]["dense_1"]
    np.testing.assert_array_equal(np.asarray(wide["kernel"]),
                                  np.repeat(np.asarray(policy.actor["coordinator"]["dense_1"]["kernel"]), 22, -1))


def test_a_warm_start_from_a_runs_checkpoint_needs_no_config(tmp_path):
    """``init_from: RUN_DIR:NAME`` reads the checkpoint's arrays alone (a run copied
    without its config.yaml still warm-starts), two seed rows giving each seed its own."""
    from types import SimpleNamespace

    from mjx_posture.learn.trainer_checkpoints import TrainerCheckpoints

    _, actors, norm, _, _ = shipped.load("clone_es")
    two = jax.tree_util.tree_map(lambda x: np.concatenate([x, x + 1]), (actors, norm))
    ck.save(tmp_path, "imitation", ck.policy_tree(*two), {"note": "test"}, step=0)
    host = SimpleNamespace(num_agents=4, cfg=SimpleNamespace(num_seeds=2, network=NetworkConfig()))  # 2 x 2
    policy = TrainerCheckpoints.policy_rows(host, f"{tmp_path}:imitation")
    for got, want in zip(jax.tree_util.tree_leaves((policy.actor, policy.norm)), jax.tree_util.tree_leaves(two)):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want)[[0, 1, 0, 1]])
    with pytest.raises(ck.CheckpointError, match="it holds 2 agents; this run has 3"):
        TrainerCheckpoints.policy_rows(SimpleNamespace(num_agents=3, cfg=SimpleNamespace(
            num_seeds=3, network=NetworkConfig())),
                                       f"{tmp_path}:imitation")
    with pytest.raises(ck.CheckpointError, match="no checkpoint 'best_reward'"):
        ck.load_policy_params(f"{tmp_path}:best_reward")


def test_tree_paths_round_trip_without_touching_leaves():
    from mjx_posture.learn import treepaths

    tree = {"policy_3": {"dense_1": {"kernel": np.ones((2, 3), np.float64), "bias": np.zeros(3)}},
            "ptanh": {"alpha": jax.numpy.ones(2)}}
    flat = treepaths.flatten(tree)
    assert sorted(map(treepaths.join, flat)) == ["policy_3/dense_1/bias", "policy_3/dense_1/kernel", "ptanh/alpha"]
    back = treepaths.nest(flat)
    assert back["policy_3"]["dense_1"]["kernel"] is tree["policy_3"]["dense_1"]["kernel"]  # no cast, no copy
    assert jax.tree_util.tree_structure(back) == jax.tree_util.tree_structure(tree)
    assert treepaths.split("coordinator/dense_1") == ("coordinator", "dense_1")
    # under tracing too (ActorController rebuilds the actor inside jit)
    f = jax.jit(lambda t: treepaths.nest({p: 2 * v for p, v in treepaths.flatten(t).items()}))
    np.testing.assert_array_equal(f(tree)["ptanh"]["alpha"], 2 * np.ones(2))
