"""Policies named as sources: a shipped agent (``pretrained:NAME``) or a run's checkpoint."""

from __future__ import annotations

import jax
import numpy as np
import pytest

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

    host = SimpleNamespace(num_agents=3, cfg=SimpleNamespace(num_seeds=3))
    policy = TrainerCheckpoints.policy_rows(host, "pretrained:clone_es")
    _, actors, norm, _, _ = shipped.load("clone_es")
    for got, want in zip(jax.tree_util.tree_leaves((policy.actor, policy.norm)),
                         jax.tree_util.tree_leaves((actors, norm))):
        assert got.shape[0] == 3
        for row in range(3):
            np.testing.assert_array_equal(np.asarray(got[row]), np.asarray(want[0]))
