"""The trainer on the posture task: a kill/resume round trip on the real environment."""

from __future__ import annotations

import csv

import pytest

from conftest import SMOKE_COMPILED
from mjx_posture.learn import checkpoint as ck
from mjx_posture.sim.env import REWARD_TERMS
from mjx_posture.train import TIMING_FIELDS, Trainer


def _rows(path):
    with (path / "metrics.csv").open() as f:
        return [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in csv.DictReader(f)]


def test_smoke_run_writes_the_paper_checkpoints(smoke_run):
    out, cfg = smoke_run
    names = ck.available(out)
    for n in ("best_reward", "best_mean10", "best_median10", "stage_iterative_end",
              "refine_best_reward", "stage_refine_end", "latest"):
        assert n in names, names
    rows = _rows(out)
    assert {r["stage"] for r in rows} == {"iterative", "refine"}
    assert all(r["nonfinite"] == "0" for r in rows)
    assert (out / "config.yaml").is_file()
    # Diagnostics (mjx_posture.learn.diagnostics): named reward terms and what the actor does.
    import math

    for r in rows:
        terms = [float(r[f"penalty_{k}"]) for k in REWARD_TERMS]
        assert all(t >= 0 for t in terms) and 0 <= float(r["r_grf"]) <= 1
        assert float(r["penalty_contact"]) == pytest.approx(128 * (1 - float(r["r_grf"])), abs=1e-3)
        assert 0 <= float(r["excitation_mean"]) <= 1 and 0 <= float(r["excitation_saturated"]) <= 1
        shares = [float(r[f"coordinator_share_{k}"]) for k in range(8)]
        assert sum(shares) == pytest.approx(1.0, abs=1e-4)
        assert 0 <= float(r["coordinator_entropy"]) <= math.log(8) + 1e-5
    falls = [r for r in rows if int(r["mc_episodes"]) > 0]
    assert falls and all(math.isfinite(float(r["q_start_mean"])) for r in falls)
    assert all(r["q_start_mean"] == "" for r in rows if int(r["mc_episodes"]) == 0)


def test_resume_after_kill_reproduces_metrics(smoke_run, tmp_path):
    out, cfg = smoke_run
    # Killed after chunk 4 with the last checkpoint at chunk 3: the resumed run drops the
    # fourth row, redoes it and goes on; its first 8 rows are the uninterrupted run's.
    def trainer():
        t = Trainer(cfg, tmp_path, progress=False, devices=1)
        t._compiled = SMOKE_COMPILED["chunk"]  # the fixture's program, not traced again
        return t

    trainer().run(checkpoint_every=3, stop_after_chunks=4)
    assert len(_rows(tmp_path)) == 4
    trainer().run(resume=True, checkpoint_every=100, stop_after_chunks=5)
    full = _rows(out)
    assert len(full) > 8 and _rows(tmp_path) == full[:8]


def test_latest_restores_by_name_with_plain_orbax(smoke_run, tmp_path):
    """No mjx_posture needed to read a resume checkpoint: the learner's parts by name."""
    import shutil

    import orbax.checkpoint as ocp

    from mjx_posture.learn import learner_state

    out, cfg = smoke_run
    root = out / "checkpoints" / "latest"
    mngr = ocp.CheckpointManager(root.absolute())
    tree = mngr.restore(mngr.latest_step(), args=ocp.args.Composite(
        state=ocp.args.StandardRestore(), meta=ocp.args.JsonRestore()))
    state, meta = tree["state"], tree["meta"]
    assert meta["layout"] == learner_state.LAYOUT
    for part in ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt",
                 "normalizer", "replay", "env", "best", "key", "iterations", "episodes"):
        assert part in state, (part, sorted(state))
    actor = state["actor"]
    assert {"coordinator", "ptanh"} <= set(actor)
    assert {f"policy_{k}" for k in range(8)} <= set(actor)
    assert len([k for k in actor if k.startswith("observer_")]) == 6
    S = cfg.num_seeds
    assert actor["policy_3"]["dense_0"]["kernel"].shape[0] == S
    assert state["normalizer"]["mean"].shape == (S, 169)
    assert set(state["best"]) == {"reward", "mean10", "median10"}
    # A layout this version does not resume is refused, naming what to do.
    old = tmp_path / "old"
    shutil.copytree(out, old)
    from mjx_posture.learn import checkpoint as ck

    ck.save(old, "latest", {"leaf_0000": state["iterations"]}, dict(meta, layout=None), step=10**6)
    with pytest.raises(ck.CheckpointError, match="layout .* start a new run"):
        Trainer(cfg, old, progress=False, devices=1).run(resume=True)
    # A structure that changed is refused with the names that differ.
    del state["critic"]
    state["extra"] = {"x": state["iterations"]}
    ck.save(old, "latest", state, meta, step=10**6 + 1)
    with pytest.raises(ck.CheckpointError, match="missing: critic/.*unexpected: extra/x"):
        Trainer(cfg, old, progress=False, devices=1).run(resume=True)
