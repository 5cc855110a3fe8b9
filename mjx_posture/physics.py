"""One physics step of the musculoskeletal model on MJX, and a control step of several.

MJX's own ``forward`` is split at the point where actuator inputs are read, so that the
muscles see this step's tendon lengths and velocities (no one-step lag, which would
pump energy into the stiff tendons):

    fwd_position, fwd_velocity -> muscle tendon forces + passive joint limits
    -> fwd_actuation, fwd_acceleration, constraint solve -> Euler integration
    -> activation and fibre-length updates (implicit, see :mod:`mjx_posture.muscle`).
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx
from mujoco.mjx._src import smooth as mjx_smooth
from mujoco.mjx._src import support as mjx_support

from mjx_posture import contact as hc
from mjx_posture import model_facts as F
from mjx_posture import muscle as mus
from mjx_posture.model import ModelInfo

# CoordinateLimitForce constants in SI (OpenSim's are per degree).
LIMIT_K = F.LIMIT_STIFFNESS_PER_DEG * 180.0 / np.pi  # N m / rad
LIMIT_D = F.LIMIT_DAMPING_PER_DEG * 180.0 / np.pi  # N m s / rad
LIMIT_TRANSITION = np.deg2rad(F.LIMIT_TRANSITION_DEG)


@struct.dataclass
class MuscleState:
    activation: jax.Array  # (22,) state a (the force uses max(a, 0.01))
    fibre_length: jax.Array  # (22,) m; unused (kept equal to rigid length) for rigid tendons


def step_up(x):
    """SimTK's quintic step: 0 at x <= 0, 1 at x >= 1, C2 in between."""
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (6.0 * x - 15.0))


def limit_torques(q, qd, lo, hi):
    """OpenSim CoordinateLimitForce generalised forces (N m) for angles ``q`` (rad)."""
    s_hi = step_up((q - hi) / LIMIT_TRANSITION)
    s_lo = step_up((lo - q) / LIMIT_TRANSITION)
    return LIMIT_K * (s_hi * (hi - q) + s_lo * (lo - q)) - LIMIT_D * (s_hi + s_lo) * qd


def passive_forces(info: ModelInfo, d: mjx.Data, nv: int) -> jax.Array:
    """Generalised passive joint-limit forces (all joints are scalar: qpos index = dof)."""
    dofs = info.limit_dofs
    tau = limit_torques(d.qpos[dofs], d.qvel[dofs], info.limit_lo, info.limit_hi)
    return jnp.zeros(nv, d.qvel.dtype).at[dofs].set(tau)


def tendon_forces(tendon: str, d: mjx.Data, ms: MuscleState, p: mus.MuscleParams):
    """Muscle tension (N, >= 0 for an elastic tendon) from this step's kinematics."""
    if tendon == "elastic":
        return mus.elastic_tendon_force(d.ten_length, ms.fibre_length, p)
    return mus.rigid_tendon_force(d.ten_length, d._impl.ten_velocity, ms.activation, p)


def physics_step(m: mjx.Model, info: ModelInfo, p: mus.MuscleParams,
                 tendon: Literal["elastic", "rigid"], d: mjx.Data, ms: MuscleState,
                 excitation: jax.Array, spheres: hc.Spheres | None = None,
                 floor_normal: jax.Array | None = None):
    """Advance physics and muscles by one timestep ``m.opt.timestep``.

    With ``spheres`` the feet touch the floor through the Hunt-Crossley law
    (:mod:`mjx_posture.contact`, MuJoCo contacts must be disabled in ``m``); without,
    through MuJoCo's own soft contacts (the MJCF pairs).

    Returns the new (data, muscle state), the tendon forces that acted (N) and the
    (2, 3) ground reaction force on the right and left foot (N, world frame).
    """
    dt = m.opt.timestep
    if spheres is None:
        d = mjx.fwd_position(m, d)
        d = mjx.fwd_velocity(m, d)
    else:
        d = _smooth_dynamics(m, d)
    force = tendon_forces(tendon, d, ms, p)
    qfrc = passive_forces(info, d, m.nv)
    if spheres is None:
        d = d.replace(ctrl=-force, qfrc_applied=qfrc)
        d = mjx.fwd_actuation(m, d)
        d = mjx.fwd_acceleration(m, d)
        d = mjx.solve(m, d)
        grf = foot_grf(info, m, d)
    else:
        qfrc_c, f_sphere, _ = hc.sphere_forces(m, d, spheres, floor_normal)
        # Tendon tension pulls along -dL/dq: the actuator transmission, done directly.
        qfrc = qfrc + qfrc_c - d._impl.ten_J.T @ force
        qfrc_smooth = qfrc - d.qfrc_bias
        qacc = mjx_smooth.solve_m(m, d, qfrc_smooth)
        d = d.replace(ctrl=-force, qfrc_applied=qfrc, qfrc_smooth=qfrc_smooth,
                      qacc_smooth=qacc, qacc=qacc)
        grf = jnp.asarray(np.eye(2)[spheres.foot].T, f_sphere.dtype) @ f_sphere
    mtu_next = d.ten_length + dt * d._impl.ten_velocity
    d = mjx.euler(m, d)
    act = mus.activation_step(excitation, ms.activation, dt, p)
    if tendon == "elastic":
        fibre = mus.fibre_step(mtu_next, ms.fibre_length, act, dt, p)
    else:
        fibre = mus.fibre_from_mtu_rigid(mtu_next, p)
    return d, MuscleState(act, fibre), force, grf


def _smooth_dynamics(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """MJX's fwd_position + fwd_velocity, less what this model never uses.

    Valid when there are no MuJoCo contacts or other constraints, no joint or tendon
    springs, damping or armature, no cameras and no actuators of MuJoCo's own (the
    muscles' forces are applied through the tendon Jacobian by ``physics_step``):
    ``tests/test_physics.py`` checks it against the full pipeline. Skips collision,
    constraint assembly, passive forces, actuator transmission and the tendon-armature
    bias, whose tendon Jacobian time derivative is the most expensive item there.
    """
    d = mjx_smooth.kinematics(m, d)
    d = mjx_smooth.com_pos(m, d)
    d = mjx_smooth.tendon(m, d)
    d = mjx_smooth.crb(m, d)
    d = mjx_smooth.factor_m(m, d)
    d = d.tree_replace({"_impl.ten_velocity": d._impl.ten_J @ d.qvel})
    d = mjx_smooth.com_vel(m, d)
    return mjx_smooth.rne(m, d)


def contact_forces_world(m: mjx.Model, d: mjx.Data) -> jax.Array:
    """(ncon, 3) contact force on the foot, world frame (N), from the last solve.

    Each pair is (floor, sphere), so MuJoCo's contact force (on geom2, normal from geom1
    to geom2) is the force on the foot."""
    ncon = d._impl.contact.dist.shape[0]
    return jnp.stack([mjx_support.contact_force(m, d, i, to_world_frame=True)[:3]
                      for i in range(ncon)])


def foot_grf(info: ModelInfo, m: mjx.Model, d: mjx.Data) -> jax.Array:
    """(2, 3) ground reaction force on the right and left foot (N, world frame)."""
    f = contact_forces_world(m, d)
    onehot = jnp.asarray(np.eye(2)[info.foot_of_contact].T, f.dtype)  # (2, ncon)
    return onehot @ f
