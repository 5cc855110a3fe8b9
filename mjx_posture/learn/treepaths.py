"""Nested dicts of arrays (Flax parameters, checkpoint trees) as flat ``{path: leaf}`` maps.

One pair of helpers for every place that names parameters by path: the shipped agents'
``.npz`` keys (``actor/policy_3/dense_1/kernel``), the learner state's named checkpoint
layout, and the parameters :class:`~mjx_posture.learn.actor_controller.ActorController`
searches. Leaves pass through untouched (no cast, no copy), so the helpers work on numpy
arrays, on device arrays and under ``jit`` tracing alike.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

KeyPath = tuple  # a leaf's keys, outermost first: ("policy_3", "dense_1", "kernel")


def flatten(tree: Mapping, prefix: KeyPath = ()) -> dict[KeyPath, Any]:
    """``{path tuple: leaf}`` of nested dicts (every non-dict value is a leaf)."""
    out: dict[KeyPath, Any] = {}
    for k, v in tree.items():
        path = prefix + (k,)
        out.update(flatten(v, path) if isinstance(v, Mapping) else {path: v})
    return out


def nest(items: Mapping[KeyPath, Any] | Iterable[tuple[KeyPath, Any]]) -> dict:
    """The nested dicts that :func:`flatten` came from."""
    tree: dict = {}
    for path, v in (items.items() if isinstance(items, Mapping) else items):
        node = tree
        for k in path[:-1]:
            node = node.setdefault(k, {})
        node[path[-1]] = v
    return tree


def join(path: KeyPath, sep: str = "/") -> str:
    return sep.join(str(k) for k in path)


def split(name: str, sep: str = "/") -> KeyPath:
    return tuple(name.split(sep))
