"""Foot-ground contact: OpenSim's Hunt-Crossley law (Simbody ``HuntCrossleyForce``) in JAX.

Each of the six contact spheres (heel r 0.05, two toes r 0.025 per foot) against the
floor plane, exactly as the published model defines it:

* penetration ``x = R - distance(centre, plane)``; Hertz force
  ``f_H = 4/3 k x sqrt(R k x)`` with ``k = (5e5)^(2/3) / 2`` (two equal surfaces);
* Hunt-Crossley dissipation ``f = max(f_H (1 + 1.5 c dx/dt), 0)``, ``c`` = 1 s/m;
* regularised Coulomb friction ``f mu min(v_slip / 0.1 m/s, 1)`` (static = dynamic = 0.8),
  opposing the slip velocity of the contact point;
* applied at the contact point halfway through the overlap, through the point's
  Jacobian, as a generalised force.

The floor is an arbitrary plane (normal, point): an inclined ground is just another
normal, per environment, with no change to the MuJoCo model. The force law is explicit,
so the physics timestep must resolve it (the friction regularisation is the stiffest
part); :mod:`mjx_posture.env` defaults to 1 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_posture import model_facts as F
from mjx_posture.model import FOOT_GEOMS

HC = F.HUNT_CROSSLEY
K_EFF = HC["stiffness"] ** (2.0 / 3.0) / 2.0  # two surfaces of equal stiffness, in series
HERTZ = 4.0 / 3.0 * K_EFF * np.sqrt(K_EFF)  # f_H = HERTZ sqrt(R) x^1.5


@dataclass(frozen=True)
class Spheres:
    """Static description of the contact spheres (from the MJCF geoms)."""

    geom: np.ndarray  # (6,) geom ids: right heel, toe1, toe2, left heel, toe1, toe2
    body: np.ndarray  # (6,) body ids
    radius: np.ndarray  # (6,)
    foot: np.ndarray  # (6,) 0 = right, 1 = left


def spheres(m: mujoco.MjModel) -> Spheres:
    names = FOOT_GEOMS["r"] + FOOT_GEOMS["l"]
    gid = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names])
    if np.any(gid < 0):
        raise KeyError(f"contact sphere geoms {names} missing from the MJCF")
    return Spheres(gid, m.geom_bodyid[gid].copy(), m.geom_size[gid, 0].copy(),
                   np.array([0, 0, 0, 1, 1, 1]))


def plane_normal(forward, lateral):
    """Unit normal of a floor pitched by ``forward`` (toes up) and rolled by ``lateral``
    (left side up), both radians, in MuJoCo's frame (z up, y left): R_x(lateral)
    R_y(-forward) applied to +z, the rotation :func:`mjx_posture.env.floor_quat` gives."""
    return jnp.stack([-jnp.sin(forward), -jnp.cos(forward) * jnp.sin(lateral),
                      jnp.cos(forward) * jnp.cos(lateral)])


def sphere_forces(m: mjx.Model, d: mjx.Data, sp: Spheres, normal, point=None):
    """Hunt-Crossley contact on every sphere.

    Args:
      m, d: MJX model and data after ``fwd_position`` (uses geom_xpos, cdof, subtree_com).
      sp: the sphere table.
      normal: (3,) unit floor normal; ``point``: (3,) a point of the floor (origin).

    Returns:
      (qfrc (nv,), forces (6, 3) on each sphere in world frame, depth (6,)).
    """
    point = jnp.zeros(3) if point is None else point
    normal = jnp.asarray(normal)
    centres = d.geom_xpos[sp.geom]  # (6, 3)
    radius = jnp.asarray(sp.radius, centres.dtype)
    depth = radius - (centres - point) @ normal
    contact_pt = centres - normal[None, :] * (radius - 0.5 * depth)[:, None]
    jacp = jnp.stack([mjx.jac(m, d, contact_pt[i], int(sp.body[i]))[0] for i in range(6)])
    vel = jnp.einsum("ivk,v->ik", jacp, d.qvel)  # (6, 3) contact point velocities
    x = jnp.maximum(depth, 0.0)
    f_hertz = HERTZ * jnp.sqrt(radius) * x * jnp.sqrt(x)
    approach = -(vel @ normal)  # penetration rate
    f_n = jnp.maximum(f_hertz * (1.0 + 1.5 * HC["dissipation"] * approach), 0.0)
    v_t = vel - (vel @ normal)[:, None] * normal[None, :]
    slip = jnp.sqrt(jnp.sum(v_t ** 2, axis=1) + 1e-18)
    f_fric = f_n * HC["friction"] * jnp.minimum(slip / HC["transition_velocity"], 1.0)
    force = f_n[:, None] * normal[None, :] - (f_fric / slip)[:, None] * v_t
    qfrc = jnp.einsum("ivk,ik->v", jacp, force)
    return qfrc, force, depth
