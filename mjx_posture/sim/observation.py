"""What the agent observes: the 169-value observation's layout, and building it.

Observation (169 values, :data:`OBS_GROUPS`), OpenSim frame (X forward, Y up, Z right):

* ``body_pos`` 42: origin of the 14 bodies of the OpenSim 3 BodySet (ground, then
  pelvis, femur_r ... toes_l, torso, head) in ground;
* ``body_rot`` 42: their body-fixed XYZ Euler angles in ground;
* ``joint_pos`` / ``joint_vel`` / ``joint_acc`` 21 each: 7 joints x 3 coordinates
  (ground_pelvis: tilt, list, rotation; hips: flexion, adduction, 0; knees and ankles:
  angle, 0, 0); accelerations are those of the last physics step (0 after a reset);
* ``activation`` 22: muscle activations, OpenSim muscle order.

:func:`observe` is the noise-free vector; :mod:`mjx_posture.sim.env` adds the perception noise.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

OBS_GROUP_SIZES = (("body_pos", 42), ("body_rot", 42), ("joint_pos", 21), ("joint_vel", 21),
                   ("joint_acc", 21), ("activation", 22))


def _slices(sizes):
    out, start = {}, 0
    for name, n in sizes:
        out[name] = slice(start, start + n)
        start += n
    return out


OBS_GROUPS: dict[str, slice] = _slices(OBS_GROUP_SIZES)
OBS_SIZE = 169
# MuJoCo (x fwd, y left, z up) -> OpenSim (x fwd, y up, z right): v_os = T.T @ v_mj.
_T = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def euler_xyz(R):
    """Body-fixed XYZ Euler angles of rotation matrices (..., 3, 3): R = Rx Ry Rz."""
    b = jnp.arcsin(jnp.clip(R[..., 0, 2], -1.0, 1.0))
    a = jnp.arctan2(-R[..., 1, 2], R[..., 2, 2])
    c = jnp.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return jnp.stack([a, b, c], axis=-1)


def _body_obs(info, xpos, xmat):
    ids = info.obs_body_ids
    T = jnp.asarray(_T, jnp.float32)
    pos = jnp.asarray(xpos)[ids] @ T  # (13, 3) rows: T.T @ v
    rot = jnp.einsum("ji,bjk,kl->bil", T, jnp.asarray(xmat)[ids].reshape(-1, 3, 3), T)
    ground = jnp.zeros((1, 3), jnp.float32)
    return (jnp.concatenate([ground, pos]).reshape(-1),
            jnp.concatenate([ground, euler_xyz(rot)]).reshape(-1))


def _joint_obs(info, v):
    dofs = info.obs_joint_dofs
    padded = jnp.concatenate([jnp.asarray(v, jnp.float32), jnp.zeros((1,), jnp.float32)])
    return padded[jnp.where(dofs < 0, v.shape[0], dofs)].reshape(-1)


def observe(info, d, qacc, activation):
    """Noise-free 169-vector from kinematics-consistent MJX data ``d``; ``info`` is the
    model's :class:`~mjx_posture.sim.model.ModelInfo` (which bodies and dofs are observed)."""
    pos, rot = _body_obs(info, d.xpos, d.xmat)
    return jnp.concatenate([pos, rot, _joint_obs(info, d.qpos), _joint_obs(info, d.qvel),
                            _joint_obs(info, qacc), activation]).astype(jnp.float32)
