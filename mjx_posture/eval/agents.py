"""Where an evaluated agent comes from: a training run's checkpoint, an ES run's controller,
a Brax PPO run's policy, an agent shipped in the package, or the passive body.

Every source gives :func:`load_agent`'s tuple, so :mod:`mjx_posture.eval.evaluate` treats
them alike: an agent with ``policy(params, norm, obs)``, its parameters stacked over
training seeds, the normaliser (or None), the env config it acts in, the training seed
and a meta dict.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

PASSIVE = Path("<passive body>")  # --passive's agent; never a directory a user names


def _one_seed(tree):
    """One agent's parameters as a run's stack of one training seed."""
    import jax

    return jax.tree_util.tree_map(lambda x: np.asarray(x)[None], tree)


def _sweep_config(meta: dict):
    """The TrainConfig of a checkpoint whose run swept settings, else None."""
    from mjx_posture import config as cfgmod

    data = meta.get("config")
    if not isinstance(data, dict) or not data.get("sweep"):
        return None
    return cfgmod.from_dict(cfgmod.TrainConfig, {k: v for k, v in data.items() if k not in cfgmod.RETIRED_KEYS})


def describe_agents(meta: dict, n: int) -> list[str]:
    """What each of a checkpoint's ``n`` agents is: a sweep's values and seed index
    (:func:`mjx_posture.sweep.describe`), else "" (seeds alone are labelled #i)."""
    from mjx_posture import sweep as sw

    cfg = _sweep_config(meta)
    return [""] * n if cfg is None else [sw.describe(cfg, i) for i in range(n)]


def agent_variants(meta: dict, n: int) -> list[str]:
    """Each agent's sweep values alone (:func:`mjx_posture.sweep.variant_label`), the key
    that pools its seeds in ``over_seeds``; "" without a sweep."""
    from mjx_posture import sweep as sw

    cfg = _sweep_config(meta)
    return [""] * n if cfg is None else [sw.variant_label(cfg, i) for i in range(n)]


def is_controller_run(run: Path) -> bool:
    """An ES run (:mod:`mjx_posture.learn.es`): a controller.npz and no training config."""
    return (Path(run) / "controller.npz").is_file() and not (Path(run) / "config.yaml").is_file()


def is_ppo_run(run: Path) -> bool:
    """A Brax PPO run (:mod:`mjx_posture.learn.ppo`)."""
    from mjx_posture.learn.ppo import PARAMS

    return (Path(run) / PARAMS).is_file() and (Path(run) / "ppo.json").is_file()


def is_training_run(run: Path) -> bool:
    """Whether ``run`` names a training run, whose checkpoints ``--checkpoint`` picks from
    (every other source is one agent, :func:`load_agent`)."""
    from mjx_posture.eval.pretrained import is_pretrained_file

    return not (run == PASSIVE or is_pretrained_file(run) or is_controller_run(run) or is_ppo_run(run))


def load_agent(run: Path, checkpoint: str):
    """(agent, actor params [seeds, ...], normaliser, env config, training seed, meta) of
    a training run's checkpoint, or of a shipped agent's file, an ES run's controller, a
    PPO run's policy or :data:`PASSIVE` (one seed; no separate normaliser but the shipped
    agent's; ``checkpoint`` is ignored). The training seed is the
    run's (a training run's seeds are ``fold_in`` of it by their index); an ES run of
    several searches lists each one's in ``meta["train_seeds"]``."""
    import jax

    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.learn import controllers
    from mjx_posture.eval import pretrained
    from mjx_posture.config import EnvConfig
    from mjx_posture.eval.pretrained import is_pretrained_file

    if run == PASSIVE:  # one "seed" of all-zero excitations on the default env
        return (controllers.Constant(), _one_seed(controllers.Constant.passive_params()), None,
                EnvConfig(), None, {"checkpoint": "passive"})
    if is_pretrained_file(run):
        agent, actors, norm, cfg, meta = pretrained.load(run)
        return agent, actors, norm, cfg.env, cfg.seed, meta
    if is_controller_run(run):
        ctrl, params, data = controllers.load(run / "controller.npz")
        es_args = run / "es.json"
        seed = json.loads(es_args.read_text()).get("seed") if es_args.is_file() else None
        meta = {"checkpoint": "controller"}
        # One seed's W is (22, F); an ES run of several seeds stacks them, and each of its
        # searches has its own integer seed (--seed, --seed + 1, ...), which the file keeps.
        if np.ndim(params["W"]) == 2:
            params = _one_seed(params)
        elif "seeds" in data:
            meta["train_seeds"] = [int(x) for x in np.atleast_1d(data["seeds"])]
        # ES trains on the default env (drops aside); each test sets its own scenario.
        return ctrl, jax.tree_util.tree_map(np.asarray, params), None, EnvConfig(), seed, meta
    if is_ppo_run(run):
        from mjx_posture.learn import ppo

        policy, params, meta = ppo.load_policy(run)
        env = ppo.env_config(meta["config"])
        return policy, _one_seed(params), None, env, meta.get("seed"), {"checkpoint": "ppo_params"}
    agent, actors, norm, cfg, meta = ck.load_policy(run, checkpoint)
    return agent, actors, norm, cfg.env, cfg.seed, meta


def agents_from(runs, default_checkpoint: str):
    """``RUN`` or ``RUN:CHECKPOINT`` -> [(run, checkpoint, label)]; the label names the
    checkpoint only where one was given, and must be unique."""
    agents = []
    for r in runs:
        text = str(r)
        if ":" in text and not Path(text).is_dir():
            path, name = text.rsplit(":", 1)
            agents.append((Path(path), name, f"{Path(path).name}:{name}"))
        else:
            agents.append((Path(text), default_checkpoint, Path(text).name))
    labels = [a[2] for a in agents]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise SystemExit(f"--compare: {', '.join(dup)} named twice; give each run a distinct "
                         "directory name or checkpoint (RUN:CHECKPOINT)")
    return agents
