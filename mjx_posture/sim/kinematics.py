"""Kinematics, point Jacobians and site-path tendons of the model's joint tree, unrolled.

MJX's generic ``kinematics`` and ``tendon`` serve every joint type and wrap object
through body-tree scans, gathers and per-element quaternion code: 6,796 and 5,071 jaxpr
equations for this model, and the kinematics appears twice in an env step (in the
substep loop and for the observation after it). ``mjx.jac`` runs a body-tree scan for
its mask on every call, six times per substep for the contact spheres. For a tree of
hinge and slide joints whose tendons are polylines through sites, which is all the
``gait14dof22musc`` MJCF has, the same quantities are a few hundred array operations:

* the body chain is unrolled over the model's fixed topology (a :class:`Tree`, read
  once from the ``MjModel``), in MJX's own order of operations (quaternions composed,
  the hinge rotating about its anchor, matrices from quaternions), so the results
  agree with MJX to float32 rounding;
* quaternion products and rotations are contractions with constant tensors at float32
  precision, traced in the form the backend runs best (:func:`mjx_posture.sim.contraction.contractions`): on a CPU
  one small ``dot`` each, where MJX's per-component code is dozens of scalar operations
  (about 3x faster than MJX's kinematics at 256 envs on a 2-core CPU); elsewhere as
  elementwise products and sums, which XLA fuses where a GPU would launch every small
  dot on its own (90 kernels per physics step on an H100 instead of 153, BENCHMARKS.md);
* ancestry masks (which dofs move a body) are static tables instead of scans.

Everything reads the model's numbers from the ``mjx.Model`` (so a floor tilted through
``geom_quat`` moves with it) and only the topology from the :class:`Tree`.
``tests/test_kinematics.py`` compares every field set here with MJX's own functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_posture.sim.contraction import traced_form, contract, cross

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
_MINVAL = mujoco.mjMINVAL


def _hamilton() -> np.ndarray:
    """H with (a b)_i = sum_jk H[i, j, k] a_j b_k for quaternions (w, x, y, z)."""
    h = np.zeros((4, 4, 4), np.float32)
    for i, j, k, s in [(0, 0, 0, 1), (0, 1, 1, -1), (0, 2, 2, -1), (0, 3, 3, -1),
                       (1, 0, 1, 1), (1, 1, 0, 1), (1, 2, 3, 1), (1, 3, 2, -1),
                       (2, 0, 2, 1), (2, 1, 3, -1), (2, 2, 0, 1), (2, 3, 1, 1),
                       (3, 0, 3, 1), (3, 1, 2, 1), (3, 2, 1, -1), (3, 3, 0, 1)]:
        h[i, j, k] = s
    return h


def _rotation() -> np.ndarray:
    """Q with R(q)[r, c] = sum_ab Q[r, c, a, b] q_a q_b: MJX's ``quat_to_mat`` (which,
    like this, does not normalise q)."""
    q = np.zeros((3, 3, 4, 4), np.float32)
    for (r, c), terms in {
            (0, 0): [(0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 3, -1)],
            (0, 1): [(1, 2, 2), (0, 3, -2)], (0, 2): [(1, 3, 2), (0, 2, 2)],
            (1, 0): [(1, 2, 2), (0, 3, 2)],
            (1, 1): [(0, 0, 1), (1, 1, -1), (2, 2, 1), (3, 3, -1)],
            (1, 2): [(2, 3, 2), (0, 1, -2)], (2, 0): [(1, 3, 2), (0, 2, -2)],
            (2, 1): [(2, 3, 2), (0, 1, 2)],
            (2, 2): [(0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, 1)]}.items():
        for a, b, s in terms:
            q[r, c, a, b] = s
    return q


_H = _hamilton()
_Q = _rotation()


def quat_mul(a, b):
    """Hamilton products of quaternions (..., 4)."""
    return contract("ijk,...j,...k->...i", _H, a, b)


def quat_to_mat(q):
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    return contract("rcab,...a,...b->...rc", _Q, q, q)


def quat_rotate(q, v):
    """``quat_to_mat(q) @ v`` without forming the matrix."""
    return contract("rcab,...a,...b,...c->...r", _Q, q, q, v)


def mat_vec(mat, v):
    """mat @ v over the last axes."""
    return contract("...ij,...j->...i", mat, v)


@dataclass(frozen=True)
class Tree:
    """Static topology of the model: bodies, their joints, and the tendons' site paths."""

    parent: tuple[int, ...]  # (nbody,) parent body (the world is its own)
    body_joints: tuple[tuple[int, ...], ...]  # joint ids of each body, in order
    hinge: tuple[bool, ...]  # (njnt,) hinge (else slide)
    jnt_qpos: np.ndarray  # (njnt,) qpos index of each (scalar) joint
    body_dofs: np.ndarray  # (nbody, nv) bool: dof moves the body (ancestry)
    root: np.ndarray  # (nbody,) root body of each body's subtree
    subtree: np.ndarray  # (nbody, nbody) 1.0 where the second body is in the first's subtree
    dof_body: np.ndarray  # (nv,) body each dof moves
    dof_jnt: np.ndarray  # (nv,) joint of each dof
    dof_before: np.ndarray  # (nv, nv) bool: the second dof precedes the first on its chain
    # Tendons: each a polyline through sites; a "pair" is one straight segment.
    pair_site: np.ndarray  # (npair, 2) site ids at its two ends
    # +1 where the dof moves only the far end, -1 only the near one, 0 both or neither.
    pair_sign: np.ndarray  # (npair, nv)
    pair_root: np.ndarray  # (npair,) root body of both ends
    pair_tendon: np.ndarray  # (ntendon, npair) one-hot: which tendon it belongs to
    wrap_site: np.ndarray  # (nwrap,) site of each wrap entry
    ten_wrapadr: np.ndarray  # (ntendon,)
    ten_wrapnum: np.ndarray  # (ntendon,)


def tree_of(m: mujoco.MjModel) -> Tree:
    """The :class:`Tree` of ``m``; raises ``ValueError`` naming what this module cannot
    compute (then use MJX's own pipeline)."""
    bad = sorted({mujoco.mjtJoint(int(t)).name for t in m.jnt_type if t not in (_HINGE, _SLIDE)})
    if bad:
        raise ValueError(f"kinematics: only hinge and slide joints are unrolled (model has {bad})")
    if m.nmocap:
        raise ValueError("kinematics: mocap bodies are not supported")
    if m.ntendon and np.any(m.tendon_type != int(mujoco.mjtTendon.mjTENDON_SPATIAL)):
        raise ValueError("kinematics: only spatial tendons are supported (model has fixed ones)")
    if m.nwrap and np.any(m.wrap_type != int(mujoco.mjtWrap.mjWRAP_SITE)):
        raise ValueError("kinematics: tendons may wrap only through sites (no geoms or pulleys)")
    parent = [int(p) for p in m.body_parentid]
    if any(p >= b for b, p in enumerate(parent) if b):
        raise ValueError("kinematics: bodies must come after their parents")
    body_joints = tuple(tuple(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))
                        for b in range(m.nbody))
    body_dofs = np.zeros((m.nbody, m.nv), bool)
    subtree = np.eye(m.nbody, dtype=np.float32)
    for b in range(m.nbody - 1, 0, -1):  # children come after parents: sum from the leaves
        subtree[parent[b]] += subtree[b]
    for b in range(1, m.nbody):
        body_dofs[b] = body_dofs[parent[b]]
        body_dofs[b, [m.jnt_dofadr[j] for j in body_joints[b]]] = True
    dof_before = np.zeros((m.nv, m.nv), bool)
    for i in range(m.nv):
        j = m.dof_parentid[i]
        while j >= 0:
            dof_before[i, j] = True
            j = m.dof_parentid[j]
    pairs, tendon_of = [], []
    for t in range(m.ntendon):
        adr, num = m.tendon_adr[t], m.tendon_num[t]
        for w in range(adr, adr + num - 1):
            pairs.append((m.wrap_objid[w], m.wrap_objid[w + 1]))
            tendon_of.append(t)
    pair_site = np.array(pairs, int).reshape(-1, 2)
    pair_body = m.site_bodyid[pair_site]
    pair_root = m.body_rootid[pair_body]
    if np.any(pair_root[:, 0] != pair_root[:, 1]):
        raise ValueError("kinematics: a tendon segment joins two separate body trees")
    pair_sign = (body_dofs[pair_body[:, 1]].astype(np.float32)
                 - body_dofs[pair_body[:, 0]].astype(np.float32))
    pair_tendon = np.zeros((m.ntendon, len(pairs)), np.float32)
    pair_tendon[tendon_of, np.arange(len(pairs))] = 1.0
    return Tree(
        parent=tuple(parent), body_joints=body_joints,
        hinge=tuple(bool(t == _HINGE) for t in m.jnt_type), jnt_qpos=m.jnt_qposadr.copy(),
        body_dofs=body_dofs,
        root=m.body_rootid.copy(), subtree=subtree, dof_body=m.dof_bodyid.copy(),
        dof_jnt=m.dof_jntid.copy(), dof_before=dof_before, pair_site=pair_site, pair_sign=pair_sign,
        pair_root=pair_root[:, 0].copy(), pair_tendon=pair_tendon, wrap_site=m.wrap_objid.copy(),
        ten_wrapadr=m.tendon_adr.copy(), ten_wrapnum=m.tendon_num.copy())


def kinematics(m: mjx.Model, d: mjx.Data, tree: Tree | None) -> mjx.Data:
    """``mjx.kinematics`` for a :class:`Tree`: body, joint, geom and site frames.
    ``tree=None`` is ``mjx.kinematics`` itself (the env's ``rigid_body: mjx``)."""
    if tree is None:
        return mjx.kinematics(m, d)
    dq = (d.qpos - m.qpos0)[tree.jnt_qpos]  # each joint's angle or displacement
    half = 0.5 * dq
    local = jnp.concatenate([jnp.cos(half)[:, None], m.jnt_axis * jnp.sin(half)[:, None]], -1)
    # As dots, each rotation's matrix is formed once and reused (the CPU's fastest form);
    # elementwise, the chain carries only quaternions and positions, and the matrices are
    # formed once at the end (fewer values kept between a GPU's kernels).
    as_dots = traced_form() == "einsum"
    xpos = [jnp.zeros(3, d.qpos.dtype)]
    xquat = [jnp.array([1.0, 0.0, 0.0, 0.0], d.qpos.dtype)]
    xmat = [jnp.eye(3, dtype=d.qpos.dtype)]
    xrot = [lambda v: v]  # each body's v -> R v, the world's the identity
    anchor, axis = [None] * len(tree.hinge), [None] * len(tree.hinge)

    def rotation(quat):  # (its matrix or None, v -> R(quat) v)
        if as_dots:
            mat = quat_to_mat(quat)
            return mat, lambda v: mat_vec(mat, v)
        return None, lambda v: quat_rotate(quat, v)

    for b in range(1, len(tree.parent)):
        p = tree.parent[b]
        pos = xpos[p] + xrot[p](m.body_pos[b])
        quat = quat_mul(xquat[p], m.body_quat[b])
        mat, rotate = rotation(quat)
        for j in tree.body_joints[b]:
            anchor[j] = rotate(m.jnt_pos[j]) + pos
            axis[j] = rotate(m.jnt_axis[j])
            if tree.hinge[j]:  # rotation about the anchor
                quat = quat_mul(quat, local[j])
                mat, rotate = rotation(quat)
                pos = anchor[j] - rotate(m.jnt_pos[j])
            else:
                pos = pos + axis[j] * dq[j]
        xpos.append(pos)
        xquat.append(quat)
        xmat.append(mat)
        xrot.append(rotate)
    # Elementwise, each body's matrix comes from its own quaternion before they are stacked:
    # from the stacked (nbody, 4) array a GPU paid a kernel for each component sliced out
    # (4 of a physics step's ~86 at 4096 envs; the same values). The frames below keep the
    # stacked form: per item, their 101 matrices cost 18 s more trace for one kernel less.
    xmat = jnp.stack(xmat) if as_dots else jnp.stack([quat_to_mat(q) for q in xquat])
    xpos, xquat = jnp.stack(xpos), jnp.stack(xquat)

    def frames(body, local_pos, local_quat):  # MJX's local_to_global, batched
        q = xquat[body]
        return xpos[body] + mat_vec(xmat[body], local_pos), quat_to_mat(quat_mul(q, local_quat))

    xipos, ximat = frames(np.arange(len(tree.parent)), m.body_ipos, m.body_iquat)
    d = d.replace(xanchor=jnp.stack(anchor), xaxis=jnp.stack(axis), xpos=xpos, xquat=xquat,
                  xmat=xmat, xipos=xipos, ximat=ximat)
    if m.ngeom:
        geom_xpos, geom_xmat = frames(m.geom_bodyid, m.geom_pos, m.geom_quat)
        d = d.replace(geom_xpos=geom_xpos, geom_xmat=geom_xmat)
    if m.nsite:
        site_xpos, site_xmat = frames(m.site_bodyid, m.site_pos, m.site_quat)
        d = d.replace(site_xpos=site_xpos, site_xmat=site_xmat)
    return d


def jacobians(d: mjx.Data, points, dofs: np.ndarray, root_com) -> jax.Array:
    """(n, nv, 3) translational Jacobians of world ``points`` (n, 3) fixed to bodies
    moved by the dofs ``dofs`` (n, nv) bool, as ``mjx.jac`` forms them from ``cdof``;
    ``root_com`` (n, 3) is the subtree CoM of each body's root (after ``com_pos``)."""
    offset = points - root_com  # (n, 3)
    ang, lin = d.cdof[:, :3], d.cdof[:, 3:]  # (nv, 3) each
    turn = cross(ang[None, :, :], offset[:, None, :])
    return jnp.where(dofs[:, :, None], lin[None] + turn, 0.0)


def tendon_constants(tree: Tree) -> dict:
    """The wrap fields ``mjx.smooth.tendon`` sets that never change for site paths (the
    wrap addresses and object types), for ``Data.tree_replace``."""
    nwrap = tree.wrap_site.shape[0]
    wrap_obj = np.concatenate([-np.ones(nwrap, int), np.zeros(nwrap, int)]).reshape(nwrap, 2)
    return {"_impl.ten_wrapadr": jnp.asarray(tree.ten_wrapadr, int),
            "_impl.ten_wrapnum": jnp.asarray(tree.ten_wrapnum, int),
            "_impl.wrap_obj": jnp.asarray(wrap_obj)}


def tendon(m: mjx.Model, d: mjx.Data, tree: Tree, constants: bool = True) -> mjx.Data:
    """``mjx.smooth.tendon`` for site-path tendons: lengths, Jacobians (``ten_J``) and
    the wrap points; needs the site frames and ``com_pos``. ``constants=False`` leaves
    the fields of :func:`tendon_constants` as ``d`` has them (the env sets them once at
    reset: written every physics step, a GPU spends a kernel on each).

    A segment from p0 to p1 with unit direction u lengthens at (J(p1) - J(p0)) qdot . u.
    A dof that moves both ends moves them rigidly, (w x (p1 - p0)) . u = 0, so only the
    dofs moving one end count, and for those (w x (p - c)) . u = w . ((p - c) x u) is
    the same for p = p0 and p = p1 (p1 - p0 is along u): one vector per segment and a
    static sign give every dof's moment arm, without the sites' Jacobians.
    """
    s0, s1 = tree.pair_site[:, 0], tree.pair_site[:, 1]
    p0 = d.site_xpos[s0]
    dif = d.site_xpos[s1] - p0
    zero = jnp.all(jnp.abs(dif) <= 1e-8, axis=-1)  # MJX's safe norm: 0 with a finite slope
    length = jnp.where(zero, 0.0, jnp.sqrt(jnp.sum(jnp.where(zero[:, None], 1.0, dif) ** 2, -1)))
    unit = jnp.where((length < _MINVAL)[:, None], jnp.array([1.0, 0.0, 0.0], dif.dtype),
                     dif / (length + _MINVAL * (length == 0))[:, None])
    lever = cross(p0 - d.subtree_com[tree.pair_root], unit)
    ang, lin = d.cdof[:, :3], d.cdof[:, 3:]
    moment = tree.pair_sign * (contract("pk,vk->pv", unit, lin)
                               + contract("pk,vk->pv", lever, ang))  # (npair, nv)
    ten_length = contract("tp,p->t", tree.pair_tendon, length)
    ten_J = contract("tp,pv->tv", tree.pair_tendon, moment)
    nwrap = tree.wrap_site.shape[0]
    wrap_xpos = jnp.concatenate([d.site_xpos[tree.wrap_site], jnp.zeros((nwrap, 3), dif.dtype)])
    fields = {"ten_length": ten_length, "_impl.ten_J": ten_J,
              "_impl.wrap_xpos": wrap_xpos.reshape(nwrap, 6)}
    return d.tree_replace({**fields, **(tendon_constants(tree) if constants else {})})
