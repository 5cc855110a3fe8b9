"""Hand-structured feedback controllers: baselines for "can this model stand at all?".

:class:`LinearFeedback` maps posture errors to excitations,

    u = sigmoid(W f + b),   f = (joint angles - standing, 0.1 x joint velocities,
                                 pelvis position and Euler angles - standing),

read from the same observation the agents see (so perception noise reaches it too):
21 joint angles and 21 joint velocities (the 7 observed joints x 3), the pelvis's 3
positions and 3 Euler angles: 48 features, 22 x 48 + 22 = 1,078 parameters. Its
parameters are tuned by :mod:`mjx_posture.es`.

Controllers follow the agent interface that :class:`mjx_posture.evaluate.Evaluator`
uses, ``policy(params, norm, obs) -> excitations in [0, 1]`` (``norm`` is ignored), and
:meth:`LinearFeedback.rollout_fn` gives the ``policy_fn(params, obs, key)`` form of
:func:`mjx_posture.rollout`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_posture.env import ACTION_SIZE, OBS_GROUPS

PELVIS = 1  # index of the pelvis in the observed bodies (ground first)
VELOCITY_SCALE = 0.1


def feature_index() -> np.ndarray:
    """Observation indices of the 48 features, in the order of ``f`` above."""
    g = OBS_GROUPS
    return np.concatenate([
        np.arange(g["joint_pos"].start, g["joint_pos"].stop),
        np.arange(g["joint_vel"].start, g["joint_vel"].stop),
        np.arange(g["body_pos"].start + 3 * PELVIS, g["body_pos"].start + 3 * PELVIS + 3),
        np.arange(g["body_rot"].start + 3 * PELVIS, g["body_rot"].start + 3 * PELVIS + 3),
    ])


class LinearFeedback:
    """``u = sigmoid(W (x - x_ref) * scale + b)`` on the observation features."""

    def __init__(self, reference_obs):
        """``reference_obs`` (169,): the standing observation the errors are taken from
        (:meth:`standing_reference` gives the env's default start)."""
        self.index = feature_index()
        self.reference = jnp.asarray(np.asarray(reference_obs)[self.index], jnp.float32)
        n_pos = OBS_GROUPS["joint_pos"].stop - OBS_GROUPS["joint_pos"].start
        n_vel = OBS_GROUPS["joint_vel"].stop - OBS_GROUPS["joint_vel"].start
        scale = np.ones(len(self.index), np.float32)
        scale[n_pos:n_pos + n_vel] = VELOCITY_SCALE
        self.scale = jnp.asarray(scale)
        self.num_features = len(self.index)

    @staticmethod
    def standing_reference(env) -> np.ndarray:
        """The noise-free observation of the default standing start (no drop)."""
        from mjx_posture.env import Scenario

        return np.asarray(env.reset_with(jax.random.PRNGKey(0), Scenario.make()).obs)

    def init(self, activation: float = 0.05) -> dict:
        """Zero feedback around a constant excitation (default: OpenSim's 0.05)."""
        return dict(W=jnp.zeros((ACTION_SIZE, self.num_features), jnp.float32),
                    b=jnp.full((ACTION_SIZE,), float(np.log(activation / (1 - activation))),
                               jnp.float32))

    def features(self, obs):
        return (obs[..., self.index] - self.reference) * self.scale

    def policy(self, params, norm, obs, details: bool = False):
        u = jax.nn.sigmoid(self.features(obs) @ params["W"].T + params["b"])
        return (u, {}) if details else u

    def rollout_fn(self):
        return lambda params, obs, key: self.policy(params, None, obs)
