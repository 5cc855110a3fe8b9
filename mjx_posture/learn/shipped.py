"""Agents shipped inside the package: ``mjx_posture/assets/pretrained/NAME.npz``.

Each file holds the actor's parameters (``actor/<module>/<layer>/<param>``, float32,
exactly as trained), the observation normaliser (``normalizer/mean|var|count``), the
run's config (YAML, which fixes the networks and the env it was trained in) and a JSON
record of where it came from. :func:`load` reads one; :mod:`mjx_posture.eval.pretrained`
writes them and is the ``python -m mjx_posture.pretrained`` command. (Here, in the learn
layer, so that a warm start, ``init_from: pretrained:NAME``, can read one.)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mjx_posture.learn import treepaths

DIR = Path(__file__).resolve().parent.parent / "assets" / "pretrained"
DEFAULT = "clone_es"  # the paper's modular actor, cloned from the ES-tuned controller


def available() -> list[str]:
    return sorted(p.stem for p in DIR.glob("*.npz"))


def path(name: str = DEFAULT) -> Path:
    p = DIR / f"{name}.npz"
    if not p.is_file():
        raise FileNotFoundError(f"no pretrained agent {name!r}; available: {', '.join(available()) or 'none'}")
    return p


def is_pretrained_file(p) -> bool:
    """Whether ``p`` is a shipped agent's file (what evaluate and render accept as a run)."""
    p = Path(p)
    return p.suffix == ".npz" and p.is_file() and p.parent == DIR


def _flatten(tree, prefix: str) -> dict:
    """``{"PREFIX/module/layer/param": float32 array}``: the file's keys."""
    return {treepaths.join((prefix,) + p): np.asarray(v, np.float32)
            for p, v in treepaths.flatten(tree).items()}


def _unflatten(flat: dict, prefix: str) -> dict:
    return treepaths.nest((treepaths.split(k)[1:], v) for k, v in flat.items()
                          if k.startswith(prefix + "/"))


def load(name_or_path=DEFAULT):
    """(agent, actor params [1, ...], normaliser [1, ...], TrainConfig, meta) of a shipped
    agent, by name or by its file."""
    import jax
    import yaml

    from mjx_posture import config as cfgmod
    from mjx_posture.learn.checkpoint import make_agent
    from mjx_posture.learn.ddpg import Normalizer

    p = Path(name_or_path) if str(name_or_path).endswith(".npz") else path(str(name_or_path))
    with np.load(p) as z:
        flat = {k: z[k] for k in z.files}
    cfg = cfgmod.from_dict(cfgmod.TrainConfig, yaml.safe_load(str(flat.pop("config_yaml"))))
    meta = json.loads(str(flat.pop("meta_json")))
    actor = _unflatten(flat, "actor")
    norm = _unflatten(flat, "normalizer")
    add = lambda x: np.asarray(x)[None]  # noqa: E731  (the one-seed axis of a run's checkpoint)
    actors = jax.tree_util.tree_map(add, actor)
    return (make_agent(cfg), actors, Normalizer(**{k: add(v) for k, v in norm.items()}), cfg,
            dict(meta, checkpoint=f"pretrained:{p.stem}"))
