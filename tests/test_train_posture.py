"""The trainer on the posture task: a kill/resume round trip on the real environment."""

from __future__ import annotations

import csv

from mjx_posture import checkpoint as ck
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


def test_resume_after_kill_reproduces_metrics(smoke_run, tmp_path):
    out, cfg = smoke_run
    Trainer(cfg, tmp_path, progress=False, devices=1).run(checkpoint_every=1, stop_after_chunks=3)
    killed = _rows(tmp_path)
    assert len(killed) == 3
    Trainer(cfg, tmp_path, progress=False, devices=1).run(resume=True, checkpoint_every=1)
    assert _rows(tmp_path) == _rows(out)
