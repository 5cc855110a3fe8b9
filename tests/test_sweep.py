"""Hyper-parameter sweeps in one program (mjx_posture.sweep): configs, the trained
agents, and what checkpoints and evaluations say of them."""

import csv

import numpy as np
import pytest
import yaml

from mjx_posture import config as C
from mjx_posture import sweep as sw
from mjx_posture.sim.toy_env import PointReach
from mjx_posture.train import Trainer, resolve_config, parse_args

from test_learning import short_config

GRID = {"ddpg.actor_lr": [1e-3, 3e-4], "ddpg.gamma": [0.99, 0.9]}


def test_a_sweep_is_a_validated_grid_of_variants(tmp_path):
    cfg = C.replace(short_config(num_seeds=2), sweep=GRID)
    assert sw.num_agents(cfg) == 8
    assert [sw.agent_index(cfg, i) for i in (0, 1, 2, 7)] == [(0, 0), (0, 1), (1, 0), (3, 1)]
    assert sw.describe(cfg, 3) == "ddpg.actor_lr=0.001, ddpg.gamma=0.9, seed 1"
    a5 = sw.agent_config(cfg, 5)
    assert (a5.ddpg.actor_lr, a5.ddpg.gamma, a5.sweep) == (3e-4, 0.99, ())
    hp = sw.hparams(cfg)
    np.testing.assert_allclose(hp.actor_lr, [1e-3] * 4 + [3e-4] * 4, rtol=1e-6)
    np.testing.assert_allclose(hp.gamma, [0.99, 0.99, 0.9, 0.9] * 2, rtol=1e-6)
    assert hp.policy_delay.dtype == np.int32 and list(hp.policy_delay) == [1] * 8
    # YAML round trip, as a mapping (what config.yaml shows); 1e-4 (a string to YAML 1.1)
    # is a number.
    C.dump(cfg, tmp_path / "c.yaml")
    text = yaml.safe_load((tmp_path / "c.yaml").read_text())
    assert text["sweep"] == {"ddpg.actor_lr": [1e-3, 3e-4], "ddpg.gamma": [0.99, 0.9]}
    assert C.load(tmp_path / "c.yaml") == cfg
    (tmp_path / "d.yaml").write_text("sweep:\n  ddpg.critic_lr: [1e-4, 3e-4]\n")
    assert C.load(tmp_path / "d.yaml").sweep == (("ddpg.critic_lr", (1e-4, 3e-4)),)
    assert C.load(tmp_path / "d.yaml", ["ddpg.actor_lr=1e-4"]).ddpg.actor_lr == 1e-4


@pytest.mark.parametrize("sweep, match", [
    ({"ddpg.batch_size": [32, 64]}, r"'ddpg.batch_size' cannot be swept; allowed: ddpg.actor_lr"),
    ({"env.time_limit": [5, 10]}, r"cannot be swept"),
    ({"ddpg.gamma": [0.9, 1.5]}, r"sweep \{'ddpg.gamma': 1.5\}: gamma: must be in \[0, 1\)"),
    ({"ddpg.tau": []}, r"sweep.ddpg.tau: expected a non-empty list"),
    ({"ddpg.policy_delay": [1, 2.5]}, r"sweep.ddpg.policy_delay: expected integers"),
    ({"ddpg.tau": [0.01, 0.01]}, r"listed twice"),
    ("ddpg.tau", r"sweep: expected a mapping"),
])
def test_bad_sweeps_name_the_field_and_what_is_allowed(sweep, match):
    with pytest.raises(C.ConfigError, match=match):
        C.replace(short_config(), sweep=sweep)


def test_cli_sweep_sets_or_replaces_an_axis(tmp_path):
    (tmp_path / "c.yaml").write_text("sweep:\n  ddpg.tau: [0.005, 0.01]\n  ddpg.gamma: [0.9, 0.99]\n")
    cfg = resolve_config(parse_args(["--config", str(tmp_path / "c.yaml"), "--seeds", "3",
                                     "--sweep", "ddpg.gamma=0.95,0.98,0.99",
                                     "--sweep", "ddpg.actor_lr=1e-4,3e-4"]))
    assert cfg.sweep == (("ddpg.tau", (0.005, 0.01)), ("ddpg.gamma", (0.95, 0.98, 0.99)),
                         ("ddpg.actor_lr", (1e-4, 3e-4)))
    assert sw.num_agents(cfg) == 2 * 3 * 2 * 3
    with pytest.raises(C.ConfigError, match="expected KEY=V1,V2"):
        resolve_config(parse_args(["--sweep", "ddpg.tau"]))


def test_each_agent_of_a_sweep_trains_as_its_own_run_would(tmp_path):
    # Four variants in one program; the last one alone, as a plain run of its config: the
    # same learning curve (up to float reassociation under vmap), so that a sweep
    # measures what separate runs would.
    cfg = C.replace(short_config(normalize_obs=False, stages=[dict(name="s1", episodes=40)]), sweep=GRID)
    Trainer(cfg, tmp_path / "sweep", env=PointReach(), progress=False, devices=1).run(checkpoint_every=100)
    solo_cfg = sw.agent_config(cfg, 3)
    assert (solo_cfg.ddpg.actor_lr, solo_cfg.ddpg.gamma) == (3e-4, 0.9)
    Trainer(solo_cfg, tmp_path / "solo", env=PointReach(), progress=False, devices=1).run(checkpoint_every=100)

    def rows(p):
        with (p / "metrics.csv").open() as f:
            return list(csv.DictReader(f))

    swept = rows(tmp_path / "sweep")
    assert {r["seed"] for r in swept} == {"0", "1", "2", "3"}
    assert {r["variant"] for r in swept if r["seed"] == "3"} == {"ddpg.actor_lr=0.0003, ddpg.gamma=0.9"}
    mine = [r for r in swept if r["seed"] == "3"]
    solo = rows(tmp_path / "solo")
    assert len(solo) >= 3
    for a, b in zip(mine, solo):
        assert (a["env_steps"], a["episodes"], a["updates"]) == (b["env_steps"], b["episodes"], b["updates"])
        for k in ("episode_return_mean", "critic_loss", "q_mean", "mc_return_mean"):
            if b[k] != "":
                np.testing.assert_allclose(float(a[k]), float(b[k]), rtol=1e-4, atol=1e-5, err_msg=k)
    # Variants differ from each other (the values reach the learner).
    q = {s: [r["q_mean"] for r in swept if r["seed"] == s] for s in "0123"}
    assert len({tuple(v) for v in q.values()}) == 4

    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.eval.evaluate import describe_agents

    tree, meta = ck.load(tmp_path / "sweep", "best_reward")
    assert tree["actor"]["coordinator"]["dense_0"]["kernel"].shape[0] == 4
    assert meta["num_agents"] == 4
    assert describe_agents(meta, 4)[2] == "ddpg.actor_lr=0.0003, ddpg.gamma=0.99, seed 0"
