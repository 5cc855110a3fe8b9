"""Learning-curve figures from the CSV files the learners write (no JAX)."""

from __future__ import annotations

import csv

import pytest

from mjx_posture.eval import plots
from mjx_posture.learn.es import CSV_FIELDS as ES_FIELDS
from mjx_posture.learn.ppo import CSV_FIELDS as PPO_FIELDS

PNG = b"\x89PNG"


def _write(path, fields, rows):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fields)
        w.writeheader()
        w.writerows(rows)
    return path


def test_learning_curves_are_drawn_from_the_learners_csv_files(tmp_path):
    es_rows = [dict(generation=g, seed=s, horizon_s=2.5, fitness_mean=1.0 + g, fitness_max=2.0 + g,
                    fitness_min=0.5, centre_fitness=1.5 + g + s, broken=0, theta_norm=1.0,
                    env_steps=1000, wall_s=1.0, env_steps_per_s=1000.0)
               for g in (1, 2, 3) for s in (5, 6)]
    es_csv = _write(tmp_path / "es.csv", ES_FIELDS, es_rows)
    groups = plots._rows_by(es_csv, "seed")
    assert list(groups) == ["5", "6"] and [int(r["generation"]) for r in groups["6"]] == [1, 2, 3]
    assert plots.es_curve(es_csv, tmp_path / "es.png").read_bytes()[:4] == PNG
    # An es.csv from before --seeds (no seed column) is one seed.
    old = _write(tmp_path / "old.csv", [f for f in ES_FIELDS if f != "seed"],
                 [{k: v for k, v in r.items() if k != "seed"} for r in es_rows[:3]])
    assert list(plots._rows_by(old, "seed")) == ["0"]
    assert plots.es_curve(old, tmp_path / "old.png").read_bytes()[:4] == PNG
    # Runs of one recipe drawn together; the old file's seed comes from its es.json.
    (tmp_path / "es.json").write_text('{"seed": 4}')
    assert plots.es_curve([old, es_csv], tmp_path / "both.png").read_bytes()[:4] == PNG
    with pytest.raises(ValueError, match="seed 5 is in two"):
        plots.es_curve([es_csv, es_csv], tmp_path / "twice.png")
    metrics = [dict(chunk=c, seed=s, stage="a" if c < 3 else "b", env_steps=100 * c,
                    standing_time_mean="" if c == 1 else 1.0 + 0.1 * c)
               for c in (1, 2, 3, 4) for s in (0, 1)]
    m_csv = _write(tmp_path / "metrics.csv", list(metrics[0]), metrics)
    assert plots.training_curve(m_csv, tmp_path / "train.png").read_bytes()[:4] == PNG
    ppo = [dict(env_steps=s, wall_s=1.0, episode_reward=1.0, episode_standing_s=0.5 * s,
                episode_fell=1.0, episode_broken=0.0, episode_length=100, sps=1.0) for s in (0, 10)]
    p_csv = _write(tmp_path / "progress.csv", PPO_FIELDS, ppo)
    assert plots.ppo_curve(p_csv, tmp_path / "ppo.png").read_bytes()[:4] == PNG
    (tmp_path / "s1").mkdir()  # one line per training seed, the seed from ppo.json
    (tmp_path / "s1" / "ppo.json").write_text('{"seed": 1}')
    p1 = _write(tmp_path / "s1" / "progress.csv", PPO_FIELDS, ppo)
    assert plots.ppo_curve([p_csv, p1], tmp_path / "ppo2.png").read_bytes()[:4] == PNG
    apg_rows = [dict(iteration=i, seed=s, env_steps=64 * i, episodes=i % 3,
                     standing_time_mean=0.0 if i % 3 == 0 else 1.0 + 0.01 * i) for i in range(1, 41) for s in (0, 1)]
    a_csv = _write(tmp_path / "apg.csv", list(apg_rows[0]), apg_rows)
    assert plots.apg_curve(a_csv, tmp_path / "apg.png").read_bytes()[:4] == PNG
    for r in apg_rows:  # a log with the state cotangents: the lower panel
        r.update(state_grad_median=1.0 + r["iteration"], state_grad_max=1e3, state_grad_clipped=0.1)
    a_csv = _write(tmp_path / "apg2.csv", list(apg_rows[0]), apg_rows)
    assert plots.apg_curve(a_csv, tmp_path / "apg2.png").read_bytes()[:4] == PNG
