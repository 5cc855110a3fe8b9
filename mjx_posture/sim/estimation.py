"""Kinematic pose estimation: the body's pose fitted to a noisy observation.

Of the 169 observed values, 89 depend on the pose alone (the 14 ``qpos``): the 13 body
origins (39), their Euler angles (39) and the 11 joint angles. Perception noise is added
to each independently, so they are 89 noisy measurements of 14 unknowns.
:class:`KinematicEstimator` fits the pose to them by least squares (a linear fit about
the standing pose, then Gauss-Newton steps on the model's own forward kinematics) and
puts back the 89 values of that pose, leaving the velocities, accelerations, activations
and the constant slots (ground, padding) as observed.

A noise-free observation comes back unchanged, to float32 rounding: it is the kinematics
of a pose, which the fit finds. Under noise the balance errors shrink about four-fold
(the pelvis's position over the feet, as the linear controller reads it: 24.5 sigma ->
5.7 sigma per 5 cm) and the joint angles 1.4-3.8 fold. Nothing is remembered between
steps: it is a function of one observation, as a memoryless policy is.
"""

from __future__ import annotations

import functools
import typing

import jax
import jax.numpy as jnp
import numpy as np

from mjx_posture.config import Estimator
from mjx_posture.sim import contraction as ct
from mjx_posture.sim import kinematics as kin
from mjx_posture.sim import observation as obsmod
from mjx_posture.sim.observation import OBS_GROUPS

HIGHEST = jax.lax.Precision.HIGHEST
# The groups that are functions of the pose (body_pos, body_rot, joint_pos) lead the
# observation: its first POSE_SIZE values.
POSE_SIZE = OBS_GROUPS["joint_pos"].stop
ESTIMATORS = typing.get_args(Estimator)  # the config's choices, named once
# The fit's kinematics trace as XLA dots on every backend, whatever form the physics step
# takes (sim/contraction.py: unrolled on a GPU, to cut the step's kernels). The fit runs
# the kinematics four times and their 14-tangent Jacobian once per observation, twice per
# control step (the step's and the auto-reset's). Unrolled, they made a five-seed training
# chunk for an H100 start 2.8x as slowly (build, trace and compile: 554 s against 198 s on
# the 2-core CPU) for 1.7 % fewer kernels per chunk (benchmarks/chunk_compile_gpu.py,
# BENCHMARKS.md), too slow for a lent card's 10-minute command. On a CPU the form was
# dots already.
CONTRACTIONS = "einsum"


class KinematicEstimator:
    """``estimator(obs) -> obs`` with the pose values replaced by those of the
    least-squares pose; ``estimator.pose(obs)`` is that pose (``qpos``, 14)."""

    def __init__(self, env, iterations: int = 2):
        if int(iterations) < 1:
            raise ValueError(f"iterations: must be >= 1 (got {iterations})")
        self.iterations = int(iterations)
        self._m, self._tree, self._info = env.mjx_model, env.info.tree, env.info
        self._data = env._template["data"]
        q0 = np.asarray(self._data.qpos, np.float32)
        self.q_ref = jnp.asarray(q0)
        # Jitted: run eagerly, the unrolled kinematics take tens of seconds op by op.
        self.z_ref = jax.jit(self.pose_values)(self.q_ref)
        J = np.asarray(jax.jit(jax.jacfwd(self.pose_values))(self.q_ref), np.float64)
        # Rows that move with the pose; the rest (ground, the zero pads) carry only noise.
        rows = np.abs(J).sum(1) > 1e-9
        Jr = J[rows]
        self.rows = rows
        self._idx = jnp.asarray(np.flatnonzero(rows))
        self._pinv = jnp.asarray(np.linalg.solve(Jr.T @ Jr, Jr.T), jnp.float32)

    def pose_values(self, qpos):
        """The first :data:`POSE_SIZE` observation values of pose ``qpos`` (noise-free)."""
        with ct.contractions(CONTRACTIONS):
            d = kin.kinematics(self._m, self._data.replace(qpos=qpos), self._tree)
        pos, rot = obsmod._body_obs(self._info, d.xpos, d.xmat)
        return jnp.concatenate([pos, rot, obsmod._joint_obs(self._info, d.qpos)])

    def pose(self, obs):
        z = obs[:POSE_SIZE][self._idx]
        # A linear fit about the standing pose, then Gauss-Newton steps on the full
        # kinematics: the pose of a drop or a stumble is far enough from standing for the
        # linear fit alone to be off by more than the noise it removes.
        q = self.q_ref + jnp.dot(self._pinv, z - self.z_ref[self._idx], precision=HIGHEST)
        # One Jacobian, at that first fit, serves every Gauss-Newton step: it costs 14
        # tangents of the kinematics, a step without it one evaluation.
        J = jax.jacfwd(self.pose_values)(q)[self._idx]
        gain = jnp.linalg.solve(jnp.dot(J.T, J, precision=HIGHEST), J.T)

        def refine(q, _):
            r = z - self.pose_values(q)[self._idx]
            return q + jnp.dot(gain, r, precision=HIGHEST), None

        q, _ = jax.lax.scan(refine, q, None, length=self.iterations)
        return q

    def __call__(self, obs):
        fitted = self.pose_values(self.pose(obs))
        head = jnp.where(jnp.asarray(self.rows), fitted, obs[:POSE_SIZE])
        return jnp.concatenate([head, obs[POSE_SIZE:]])


def default(iterations: int = 2) -> KinematicEstimator:
    """The estimator of the default env's model, built once per process (the kinematics
    are the same in every env config: options change muscles, contact and tasks, not
    the skeleton)."""
    return _default(int(iterations))


@functools.lru_cache(maxsize=4)
def _default(iterations: int) -> KinematicEstimator:
    from mjx_posture.sim.env import make_env

    return KinematicEstimator(make_env(), iterations)


def make(kind: str, env=None, iterations: int = 2):
    """``None`` for ``'none'``, else the estimator named (one of :data:`ESTIMATORS`) of
    ``env``'s model (default: :func:`default`'s)."""
    if kind not in ESTIMATORS:
        raise ValueError(f"estimator: {kind!r} is not one of {', '.join(ESTIMATORS)}")
    if kind == "none":
        return None
    return default(iterations) if env is None else KinematicEstimator(env, iterations)

