"""Orbax checkpoints of a run: ``<run>/checkpoints/<name>/`` (one orbax manager each).

Policy checkpoints (``best_reward``, ``best_mean10``, ``best_median10``,
``stage_<name>_end`` and their later-stage variants) hold ``{"actor": params,
"normalizer": {...}}`` with a leading seed axis, plus JSON metadata; ``latest`` holds the
whole learner state for ``--resume``, stored by name (:mod:`mjx_posture.learn.learner_state`). Orbax writes each save to a temporary directory
and renames it when complete, so a killed run never leaves a half-written checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

FORMAT_VERSION = 1


class CheckpointError(FileNotFoundError):
    pass


def _manager(directory: Path) -> ocp.CheckpointManager:
    return ocp.CheckpointManager(directory.absolute(),
                                 options=ocp.CheckpointManagerOptions(max_to_keep=1, create=True))


def save(run_dir: Path, name: str, tree, meta: dict, step: int) -> None:
    """Save ``tree`` (arrays) and ``meta`` (JSON) as checkpoint ``name``; waits for it."""
    meta = dict(meta, format_version=FORMAT_VERSION, name=name)
    mngr = _manager(Path(run_dir) / "checkpoints" / name)
    latest = mngr.latest_step()
    step = int(step) if latest is None else max(int(step), latest + 1)  # re-saves move on
    mngr.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(tree),
                                                 meta=ocp.args.JsonSave(meta)), force=True)
    mngr.wait_until_finished()
    mngr.close()


def available(run_dir: Path) -> list[str]:
    root = Path(run_dir) / "checkpoints"
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir()
                  if p.is_dir() and _manager(p).latest_step() is not None)


def load(run_dir: Path, name: str, target=None):
    """(tree, meta) of checkpoint ``name``; ``target`` (same structure) restores types."""
    path = Path(run_dir) / "checkpoints" / name
    mngr = _manager(path) if path.is_dir() else None
    step = mngr.latest_step() if mngr else None
    if step is None:
        have = available(run_dir)
        raise CheckpointError(f"no checkpoint {name!r} in {Path(run_dir) / 'checkpoints'}; "
                              f"available: {have or 'none'}")
    restore = ocp.args.StandardRestore(target) if target is not None else ocp.args.StandardRestore()
    out = mngr.restore(step, args=ocp.args.Composite(state=restore, meta=ocp.args.JsonRestore()))
    mngr.close()
    if out["meta"].get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{path}: format version {out['meta'].get('format_version')} "
                              f"(this code reads {FORMAT_VERSION})")
    return out["state"], out["meta"]


def policy_tree(actor, norm) -> dict:
    """What a policy checkpoint stores (host arrays): ``actor/...`` and
    ``normalizer/{mean,var,count}``, each with the leading seed axis."""
    return jax.device_get(dict(actor=actor, normalizer=dict(mean=norm.mean, var=norm.var, count=norm.count)))


def load_policy(run_dir: Path, name: str = "best_median10"):
    """Load a policy checkpoint: (agent, actor params [seeds, ...], normaliser, config, meta).

    ``agent.policy(jax.tree.map(lambda x: x[i], params), norm_i, obs)`` gives seed i's
    deterministic action.
    """
    from mjx_posture import config as cfgmod

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.yaml"
    if not cfg_path.is_file():
        raise CheckpointError(f"{run_dir} is not a training run (no config.yaml)")
    cfg = cfgmod.load(cfg_path)
    tree, meta = load(run_dir, name)
    return (make_agent(cfg), *_policy_arrays(tree), cfg, meta)


def _policy_arrays(tree):
    """(actor params, Normalizer) of a restored policy checkpoint, as host arrays."""
    from mjx_posture.learn.ddpg import Normalizer

    return (jax.tree_util.tree_map(np.asarray, tree["actor"]),
            Normalizer(**{k: np.asarray(v) for k, v in tree["normalizer"].items()}))


def _source(source: str):
    """("pretrained", NAME) for a shipped agent, else (run dir, checkpoint name)."""
    run, sep, name = source.rpartition(":")
    if not sep:
        run, name = source, ""
    if run == "pretrained":
        if (Path(run) / "config.yaml").is_file():
            raise CheckpointError(f"{source!r} is ambiguous: ./pretrained is a training run, and "
                                  "'pretrained:NAME' names a shipped agent; give the run as ./pretrained:NAME")
        return "pretrained", name
    if not sep or not name:
        raise CheckpointError(f"{source!r}: expected RUN_DIR:NAME (a run's policy checkpoint) "
                              "or pretrained[:NAME] (a shipped agent)")
    return Path(run), name


def _shipped(name: str):
    from mjx_posture.learn import shipped

    try:
        return shipped.load(name or shipped.DEFAULT)
    except FileNotFoundError as e:
        raise CheckpointError(str(e)) from None


def load_policy_source(source: str):
    """A policy named the way ``init_from`` and ``es --actor`` name one: ``RUN_DIR:NAME``
    (a policy checkpoint of a run) or ``pretrained[:NAME]`` (an agent shipped with the
    package, default ``clone_es``). Returns :func:`load_policy`'s tuple; the actor and the
    normaliser keep their leading row axis (1 for a shipped agent)."""
    run, name = _source(source)
    return _shipped(name) if run == "pretrained" else load_policy(run, name)


def load_policy_params(source: str):
    """(actor params, normaliser) of a policy source as :func:`load_policy_source` names
    it, host arrays with their leading row axis: what a warm start needs. A run's
    checkpoint is read without its ``config.yaml`` (the arrays alone say their shapes)."""
    run, name = _source(source)
    if run == "pretrained":
        _, actor, norm, _, _ = _shipped(name)
        return actor, norm
    return _policy_arrays(load(run, name)[0])


def make_agent(cfg):
    from mjx_posture.learn.ddpg import DDPG
    from mjx_posture.sim.env import ACTION_SIZE
    from mjx_posture.sim.observation import OBS_GROUPS, OBS_SIZE

    return DDPG(cfg.ddpg, cfg.network, OBS_GROUPS, OBS_SIZE, ACTION_SIZE)
