"""The paper's modular actor as a controller that :mod:`mjx_posture.learn.es` can search.

DDPG moves the actor along its critic's action gradient, and on this task that gradient
carries no signal (RESULTS.md, ``mjx_posture.critic_check``). An evolution strategy needs
no critic: it scores perturbed actors by their episodes and moves toward the better ones.
:class:`ActorController` gives ES the actor's parameters in the controller interface
(``init()``, ``policy(params, norm, obs)``): the parameters ``train`` names are searched;
the others and the observation normaliser stay exactly those of the policy it starts
from. ``train`` takes parts (:data:`mjx_posture.config.ACTOR_PARTS`: ``observers``,
``policies``, ``coordinator``, ``ptanh``; ``[coordinator]`` is the paper's refinement
stage, done by ES instead of DDPG), modules (``policy_3``, ``observer_joint_pos``) or
layers (``coordinator/dense_1``, the coordinator's output layer: 2,056 parameters).

Why layers: OpenAI-ES estimates a gradient from ``popsize`` samples, and Adam turns
whatever it estimates into a step of about ``lr`` in every coordinate. With a population
far smaller than the dimension (32 members against the coordinator's 100,616) the
estimate is mostly noise, and the mean wanders away from the clone instead of climbing.
A search of a few thousand parameters is one a population of hundreds can steer.

    ctrl, cfg, meta = ActorController.load("pretrained:clone_es", train=["coordinator"])
    es = OpenES(env, ctrl, ...)              # searches ctrl.init(), the coordinator
    actor = ctrl.actor(es.params(state))     # the whole actor, for checkpoints
"""

from __future__ import annotations

from typing import Sequence

import jax
import numpy as np

from mjx_posture.config import ACTOR_PARTS
from mjx_posture.learn import treepaths
from mjx_posture.learn.networks import actor_part


def _named(path: tuple, entry: str) -> bool:
    if entry in ACTOR_PARTS:
        return actor_part(path[0]) == entry
    parts = treepaths.split(entry)
    return path[:len(parts)] == parts


class ActorController:
    """A modular actor with a fixed normaliser; ES searches what ``train`` names."""

    def __init__(self, agent, actor_params, norm, train: Sequence[str] = ACTOR_PARTS):
        train = tuple(train)
        paths = treepaths.flatten(actor_params)
        unmatched = [e for e in train if not any(_named(p, e) for p in paths)]
        if unmatched or not train:
            modules = sorted({p[0] for p in paths})
            raise ValueError(f"train: {unmatched or 'nothing'} names no actor parameters; allowed: "
                             f"{', '.join(ACTOR_PARTS)}, a module ({', '.join(modules)}) or a "
                             "module's layer (e.g. coordinator/dense_1)")
        self.agent, self.norm, self.train = agent, norm, train
        pick = {p: any(_named(p, e) for e in train) for p in paths}
        # The searched parameters as one flat dict ("coordinator/dense_1/kernel": array).
        self.searched = {treepaths.join(p): v for p, v in paths.items() if pick[p]}
        self.frozen = {p: v for p, v in paths.items() if not pick[p]}

    @classmethod
    def load(cls, source: str, train: Sequence[str] = ACTOR_PARTS, row: int = 0):
        """(controller, the source's TrainConfig, its meta) from a policy named as
        :func:`mjx_posture.learn.checkpoint.load_policy_source` takes it (``pretrained:NAME``
        or ``RUN_DIR:NAME``); ``row`` picks one of a run's seeds."""
        from mjx_posture.learn import checkpoint as ck

        agent, actors, norm, cfg, meta = ck.load_policy_source(source)
        rows = int(np.shape(jax.tree_util.tree_leaves(actors)[0])[0])
        if not 0 <= row < rows:
            raise ValueError(f"{source}: seed row {row} out of range; it holds rows 0..{rows - 1}")
        pick = lambda t: jax.tree_util.tree_map(lambda x: jax.numpy.asarray(np.asarray(x)[row]), t)  # noqa: E731
        return cls(agent, pick(actors), pick(norm), train), cfg, meta

    def init(self):
        """The searched parameters at the start policy's values."""
        return self.searched

    def actor(self, params):
        """The whole actor's parameters (a training run's nested tree), the searched ones
        set to ``params`` (which may carry a leading seed axis; the frozen ones are
        broadcast to it)."""
        key = next(iter(self.searched))
        lead = params[key].shape[:params[key].ndim - self.searched[key].ndim]
        frozen = {p: jax.numpy.broadcast_to(v, lead + v.shape) for p, v in self.frozen.items()}
        return treepaths.nest({**frozen, **{treepaths.split(k): v for k, v in params.items()}})

    def policy(self, params, norm, obs, details: bool = False):
        """Excitations in [0, 1]; ``norm`` is ignored: the start policy's normaliser is used."""
        return self.agent.policy(self.actor(params), self.norm, obs, details)

    def rollout_fn(self):
        return lambda params, obs, key: self.policy(params, None, obs)
