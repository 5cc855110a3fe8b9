"""The joint tree's inertia and bias forces, as MJX's ``com_pos``, ``crb``, ``com_vel``
and ``rne`` compute them, with each recursion over the tree as a product with a static
ancestry table.

MJX runs these as body-tree scans (forward for velocities and accelerations, reverse
for subtree sums), 4,087 jaxpr equations for this model. On a tree of scalar joints
every recursion is a sum over a fixed set of bodies or dofs:

* subtree sums (centre of mass, composite inertia, forces): ``subtree @ x``;
* a body's velocity and bias acceleration: sums over the dofs that move it
  (``body_dofs``), and ``cdof_dot`` over the dofs that precede each dof on its chain
  (``dof_before``: within a body too, in MuJoCo's order);
* the mass matrix: ``cdof_i . crb cdof_j`` on the pairs of dofs of one chain.

Spatial vectors are MuJoCo's (angular, linear) at the subtree centre of mass, the
10-vector inertias MuJoCo's ``cinert`` layout; the formulas are MJX's, batched over
bodies or dofs. ``tests/test_kinematics.py`` compares every field with MJX's.
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support

from mjx_posture.sim.contraction import contract, cross
from mjx_posture.sim.kinematics import Tree

_TRI = np.array([[0, 3, 4], [3, 1, 5], [4, 5, 2]])  # cinert's symmetric 3 x 3, by index


def inert_mul(inert, v):
    """Spatial inertias (..., 10) times motions (..., 6): forces (..., 6)."""
    rot, pos, mass = inert[..., _TRI], inert[..., 6:9], inert[..., 9:]
    ang = contract("...ij,...j->...i", rot, v[..., :3]) + cross(pos, v[..., 3:])
    return jnp.concatenate([ang, mass * v[..., 3:] - cross(pos, v[..., :3])], -1)


def motion_cross(u, v):
    """Spatial motion cross products (..., 6)."""
    lin = cross(u[..., 3:], v[..., :3]) + cross(u[..., :3], v[..., 3:])
    return jnp.concatenate([cross(u[..., :3], v[..., :3]), lin], -1)


def motion_cross_force(v, f):
    """Spatial motion-force cross products (..., 6)."""
    ang = cross(v[..., :3], f[..., :3]) + cross(v[..., 3:], f[..., 3:])
    return jnp.concatenate([ang, cross(v[..., :3], f[..., 3:])], -1)


def com_pos(m: mjx.Model, d: mjx.Data, tree: Tree) -> mjx.Data:
    """Subtree centres of mass, inertias (``cinert``) and motion dofs (``cdof``) at them."""
    mass = m.body_mass
    msum = contract("bc,c->b", tree.subtree, mass)
    weighted = contract("bc,ck->bk", tree.subtree, mass[:, None] * d.xipos)
    subtree_com = jnp.where((msum < mujoco.mjMINVAL)[:, None], d.xipos,
                            weighted / jnp.maximum(msum, mujoco.mjMINVAL)[:, None])
    root_com = subtree_com[tree.root]
    off = d.xipos - root_com
    # ximat diag(I) ximat^T, then the parallel axis term mass (|off|^2 1 - off off^T).
    rot = contract("bij,bj,bkj->bik", d.ximat, m.body_inertia, d.ximat)
    rot = rot + mass[:, None, None] * (jnp.sum(off * off, -1)[:, None, None] * jnp.eye(3)
                                       - off[:, :, None] * off[:, None, :])
    tri = rot[:, [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    cinert = jnp.concatenate([tri, off * mass[:, None], mass[:, None]], -1)
    jnt = tree.dof_jnt
    axis, anchor = d.xaxis[jnt], d.xanchor[jnt]
    hinge = np.array([tree.hinge[j] for j in jnt])[:, None]
    lever = cross(axis, root_com[tree.dof_body] - anchor)
    cdof = jnp.concatenate([jnp.where(hinge, axis, 0.0), jnp.where(hinge, lever, axis)], -1)
    return d.tree_replace({"subtree_com": subtree_com, "_impl.cinert": cinert, "cdof": cdof})


def crb(m: mjx.Model, d: mjx.Data, tree: Tree) -> mjx.Data:
    """Composite inertias (``crb``) and the joint-space inertia matrix (``M``)."""
    crb_body = contract("bc,ck->bk", tree.subtree, d._impl.cinert).at[0].set(0.0)
    force = inert_mul(crb_body[tree.dof_body], d.cdof)  # (nv, 6)
    # The crb of the deeper dof of a pair, i.e. row i's, for every j on i's chain.
    chain = tree.dof_before | np.eye(len(tree.dof_body), dtype=bool)
    lower = jnp.where(chain, contract("ik,jk->ij", force, d.cdof), 0.0)
    qm = lower + jnp.tril(lower, -1).T + jnp.diag(m.dof_armature)
    if mjx_support.is_sparse(m):
        i = np.repeat(np.arange(m.nv), m.M_rownnz)
        qm = qm[i, m.M_colind]
    return d.tree_replace({"_impl.crb": crb_body, "_impl.M": qm})


def com_vel(m: mjx.Model, d: mjx.Data, tree: Tree) -> mjx.Data:
    """Body velocities (``cvel``) and the motion dofs' rates (``cdof_dot``)."""
    dof_vel = d.cdof * d.qvel[:, None]
    cvel = contract("bv,vk->bk", tree.body_dofs.astype(dof_vel.dtype), dof_vel)
    before = contract("iv,vk->ik", tree.dof_before.astype(dof_vel.dtype), dof_vel)
    return d.replace(cvel=cvel, cdof_dot=motion_cross(before, d.cdof))


def rne(m: mjx.Model, d: mjx.Data, tree: Tree) -> mjx.Data:
    """Bias forces (``qfrc_bias``: Coriolis, centrifugal and gravity), MJX's ``rne``
    without the acceleration term."""
    if m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY:
        base = jnp.zeros(6, d.qvel.dtype)
    else:
        base = jnp.concatenate([jnp.zeros(3, d.qvel.dtype), -m.opt.gravity])
    cacc = base + contract("bv,vk->bk", tree.body_dofs.astype(d.qvel.dtype),
                            d.cdof_dot * d.qvel[:, None])
    cinert = d._impl.cinert
    local = inert_mul(cinert, cacc) + motion_cross_force(d.cvel, inert_mul(cinert, d.cvel))
    cfrc = contract("bc,ck->bk", tree.subtree, local)
    return d.replace(qfrc_bias=jnp.sum(d.cdof * cfrc[tree.dof_body], -1))
