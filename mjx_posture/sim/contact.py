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
normal, per environment, with no change to the MuJoCo model. The force law is stiff (the
friction regularisation most of all: ~1e4 N s/m under a loaded heel against a foot of
1.6 kg), so :mod:`mjx_posture.sim.physics` takes its stiffness and damping into a linearly
implicit step (:func:`step_matrix`); :mod:`mjx_posture.sim.env` defaults to 1 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_posture.sim import kinematics as kin
from mjx_posture.sim.contraction import contract
from mjx_posture.sim import model_facts as F
from mjx_posture.sim.model import FOOT_GEOMS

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
    dofs: np.ndarray  # (6, nv) bool: the dofs that move each sphere's body
    root: np.ndarray  # (6,) root body of each sphere's body


def spheres(m: mujoco.MjModel, tree: kin.Tree | None = None) -> Spheres:
    """The six foot spheres of ``m``; ``tree`` is its :func:`~mjx_posture.sim.kinematics.tree_of`
    where the caller already holds it."""
    names = FOOT_GEOMS["r"] + FOOT_GEOMS["l"]
    gid = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names])
    if np.any(gid < 0):
        raise KeyError(f"contact sphere geoms {names} missing from the MJCF")
    body = m.geom_bodyid[gid].copy()
    tree = kin.tree_of(m) if tree is None else tree
    return Spheres(gid, body, m.geom_size[gid, 0].copy(), np.array([0, 0, 0, 1, 1, 1]),
                   tree.body_dofs[body], m.body_rootid[body].copy())


def plane_normal(forward, lateral):
    """Unit normal of a floor pitched by ``forward`` (toes up) and rolled by ``lateral``
    (left side up), both radians, in MuJoCo's frame (z up, y left): R_x(lateral)
    R_y(-forward) applied to +z, the rotation :func:`mjx_posture.sim.env.floor_quat` gives."""
    return jnp.stack([-jnp.sin(forward), -jnp.cos(forward) * jnp.sin(lateral),
                      jnp.cos(forward) * jnp.cos(lateral)])


@struct.dataclass
class SphereContact:
    """Hunt-Crossley forces on the six spheres and what the implicit step needs of them."""

    qfrc: jax.Array  # (nv,) generalised force
    force: jax.Array  # (6, 3) force on each sphere, world frame (N)
    depth: jax.Array  # (6,) penetration (m; negative when apart)
    jac: jax.Array  # (6, 3, nv) translational Jacobians of the contact points
    normal: jax.Array  # (3,) floor normal
    k_normal: jax.Array  # (6,) normal stiffness df_n/dx (N/m)
    c_normal: jax.Array  # (6,) normal damping -df_n/d(v.n) (N s/m)
    c_tangent: jax.Array  # (6,) friction damping, secant |f_t| / max(slip, v_transition)


def sphere_forces_and_slopes(m: mjx.Model, d: mjx.Data, sp: Spheres, normal,
                             point=None, generic_jacobians: bool = False) -> SphereContact:
    """Hunt-Crossley contact on every sphere, with the slopes of the force law.

    Args:
      m, d: MJX model and data after ``fwd_position`` (uses geom_xpos, cdof, subtree_com).
      sp: the sphere table.
      normal: (3,) unit floor normal; ``point``: (3,) a point of the floor (origin).
      generic_jacobians: the contact points' Jacobians by ``mjx.jac`` (a body-tree scan
        each) instead of from the static dof table (the same values).
    """
    point = jnp.zeros(3) if point is None else point
    normal = jnp.asarray(normal)
    centres = d.geom_xpos[sp.geom]  # (6, 3)
    radius = jnp.asarray(sp.radius, centres.dtype)
    depth = radius - contract("ik,k->i", centres - point, normal)
    contact_pt = centres - normal[None, :] * (radius - 0.5 * depth)[:, None]
    if generic_jacobians:
        jacp = jnp.stack([mjx.jac(m, d, contact_pt[i], int(sp.body[i]))[0] for i in range(6)])
    else:
        jacp = kin.jacobians(d, contact_pt, sp.dofs, d.subtree_com[sp.root])  # mjx.jac's, (6, nv, 3)
    jac = jnp.swapaxes(jacp, 1, 2)  # (6, 3, nv)
    vel = contract("ikv,v->ik", jac, d.qvel)  # (6, 3) contact point velocities
    touching = depth > 0.0
    x = jnp.where(touching, depth, 0.0)
    # sqrt's slope is infinite at 0, and 0 * inf is NaN in a reverse-mode gradient; the
    # inner where keeps it out (f_H ~ x^1.5 has slope 0 there), the values are unchanged.
    sqrt_x = jnp.where(touching, jnp.sqrt(jnp.where(touching, depth, 1.0)), 0.0)
    f_hertz = HERTZ * jnp.sqrt(radius) * x * sqrt_x
    vel_n = contract("ik,k->i", vel, normal)
    approach = -vel_n  # penetration rate
    damp = 1.0 + 1.5 * HC["dissipation"] * approach
    pushing = f_hertz * damp > 0.0
    f_n = jnp.where(pushing, f_hertz * damp, 0.0)
    v_t = vel - vel_n[:, None] * normal[None, :]
    slip = jnp.sqrt(jnp.sum(v_t ** 2, axis=1) + 1e-18)
    v_tr = HC["transition_velocity"]
    # Regularised Coulomb: |f_t| = mu f_n min(slip / v_tr, 1), so |f_t| / slip is:
    c_tangent = f_n * HC["friction"] / jnp.maximum(slip, v_tr)
    force = f_n[:, None] * normal[None, :] - c_tangent[:, None] * v_t
    qfrc = contract("ikv,ik->v", jac, force)
    # d f_H / dx = 1.5 f_H / x = 1.5 HERTZ sqrt(R x): finite at first touch.
    k_normal = jnp.where(pushing, 1.5 * HERTZ * jnp.sqrt(radius) * sqrt_x * damp, 0.0)
    c_normal = jnp.where(pushing, 1.5 * HC["dissipation"] * f_hertz, 0.0)
    return SphereContact(qfrc, force, depth, jac, normal, k_normal, c_normal, c_tangent)


def step_matrix(c: SphereContact, dt) -> jax.Array:
    """The contacts' part of the implicit step matrix, sum_i J_i^T (dt C_i + dt^2 K_i) J_i.

    Per sphere, C_i = c_n n n^T + c_t (I - n n^T) and K_i = k_n n n^T in world frame: the
    normal law's stiffness and dissipation and the friction's (secant) damping, the three
    stiff parts of the law. The secant friction slope equals the true one below the
    transition velocity and damps less than it would in the sliding regime, so the step
    never sticks a sliding foot; the friction's dependence on the normal force is left
    explicit (it would make the matrix unsymmetric).
    """
    jn = contract("ikv,k->iv", c.jac, c.normal)  # (6, nv) normal rows
    a_n = dt * c.c_normal + dt * dt * c.k_normal - dt * c.c_tangent
    return (contract("i,ikv,ikw->vw", dt * c.c_tangent, c.jac, c.jac)
            + contract("i,iv,iw->vw", a_n, jn, jn))


def sphere_forces(m: mjx.Model, d: mjx.Data, sp: Spheres, normal, point=None):
    """(qfrc (nv,), forces (6, 3) on each sphere in world frame, depth (6,))."""
    c = sphere_forces_and_slopes(m, d, sp, normal, point)
    return c.qfrc, c.force, c.depth
