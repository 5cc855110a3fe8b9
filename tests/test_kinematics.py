"""The joint tree's pipeline (mjx_posture.sim.kinematics: kinematics, Jacobians, tendons;
mjx_posture.sim.rigid_body: inertia and bias forces) against MJX's own functions and
MuJoCo C, field by field."""

from __future__ import annotations

import copy

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from mujoco.mjx._src import smooth as mjx_smooth

from mjx_posture.sim import contact as hc
from mjx_posture.sim import contraction as ct
from mjx_posture.sim import kinematics as kin
from mjx_posture.sim import model as M
from mjx_posture.sim import rigid_body as rb
from mjx_posture.sim.scenario import floor_quat

KIN_FIELDS = ("xanchor", "xaxis", "xpos", "xquat", "xmat", "xipos", "ximat", "geom_xpos",
              "geom_xmat", "site_xpos", "site_xmat")
TENDON_FIELDS = ("ten_J", "ten_wrapadr", "ten_wrapnum", "wrap_xpos", "wrap_obj")
DYN_FIELDS = ("subtree_com", "cdof", "cvel", "cdof_dot")  # and below: cinert, crb, M, qfrc_bias


def mjx_pipeline(mx, d):
    d = mjx_smooth.com_pos(mx, mjx_smooth.kinematics(mx, d))
    d = mjx_smooth.crb(mx, mjx_smooth.tendon(mx, d))
    return mjx_smooth.rne(mx, mjx_smooth.com_vel(mx, d))


def tree_pipeline(mx, d, tree):
    d = rb.com_pos(mx, kin.kinematics(mx, d, tree), tree)
    d = rb.crb(mx, kin.tendon(mx, d, tree), tree)
    return rb.rne(mx, rb.com_vel(mx, d, tree), tree)


@pytest.fixture(scope="module")
def model():
    m = M.load_mj_model()
    return m, mjx.put_model(m, impl="jax"), kin.tree_of(m)


def poses(m, n=4, seed=0):
    """Random poses far from the default (every joint +-1 rad or +-0.3 m) and speeds."""
    rng = np.random.default_rng(seed)
    qpos = m.qpos0 + rng.uniform(-1.0, 1.0, (n, m.nq)) * np.where(
        m.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE, 0.3, 1.0)
    return qpos.astype(np.float32), rng.uniform(-2.0, 2.0, (n, m.nv)).astype(np.float32)


@pytest.mark.parametrize("form", ["einsum", "unrolled"])
def test_tree_pipeline_matches_mjx_and_mujoco(model, form):
    """Both forms of the tree's contractions (``contraction.contractions``: XLA's dot on
    a CPU, the elementwise form elsewhere), each forced here on the CPU."""
    with ct.contractions(form):
        _check_tree_pipeline(model)


def _check_tree_pipeline(model):
    m, mx, tree = model
    qpos, qvel = poses(m)
    # A tilted floor moves through geom_quat, as the env's MuJoCo-contact mode does it.
    tilt = floor_quat(jnp.asarray(0.1), jnp.asarray(-0.2))
    mx = mx.replace(geom_quat=mx.geom_quat.at[0].set(tilt))
    base = mjx.make_data(mx)

    @jax.jit
    @jax.vmap
    def both(q, v):
        d = base.replace(qpos=q, qvel=v)
        ref, ours = mjx_pipeline(mx, d), tree_pipeline(mx, d, tree)
        pts = ours.geom_xpos[np.array([3, 8, 14])]
        bodies = np.array([3, 6, 11])
        jac_ref = jnp.stack([mjx.jac(mx, ours, pts[i], int(bodies[i]))[0] for i in range(3)])
        jac = kin.jacobians(ours, pts, tree.body_dofs[bodies], ours.subtree_com[tree.root[bodies]])
        return ref, ours, jac_ref, jac

    with jax.default_matmul_precision("highest"):
        ref, ours, jac_ref, jac = both(jnp.asarray(qpos), jnp.asarray(qvel))
    for name in KIN_FIELDS + ("ten_length",) + DYN_FIELDS:
        np.testing.assert_allclose(np.asarray(getattr(ours, name)), np.asarray(getattr(ref, name)),
                                   atol=2e-6, err_msg=name)
    for name in TENDON_FIELDS:
        np.testing.assert_allclose(np.asarray(getattr(ours._impl, name)),
                                   np.asarray(getattr(ref._impl, name)), atol=2e-6, err_msg=name)
    for name in ("cinert", "crb", "M"):  # kg m^2 to 75 kg: float32 rounding of ~1e-5 relative
        np.testing.assert_allclose(np.asarray(getattr(ours._impl, name)),
                                   np.asarray(getattr(ref._impl, name)), rtol=1e-5, atol=1e-5,
                                   err_msg=name)
    np.testing.assert_allclose(np.asarray(ours.qfrc_bias), np.asarray(ref.qfrc_bias),
                               rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(np.asarray(jac), np.asarray(jac_ref), atol=2e-6)
    # And MuJoCo C in double precision, on the first pose.
    m = copy.deepcopy(m)
    m.geom_quat[0] = np.asarray(mx.geom_quat[0])
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos[0], qvel[0]
    mujoco.mj_forward(m, d)
    for name in ("xpos", "xquat", "geom_xpos", "site_xpos", "ten_length"):
        np.testing.assert_allclose(np.asarray(getattr(ours, name))[0], getattr(d, name),
                                   atol=5e-6, err_msg=name)
    moment = np.asarray(ours._impl.ten_J)[0]
    ten_J = np.zeros((m.ntendon, m.nv))
    if d.ten_J.size == ten_J.size:  # dense in older MuJoCo, else sparse (its layout in m or d)
        ten_J[:] = d.ten_J.reshape(ten_J.shape)
    else:
        lay = m if hasattr(m, "ten_J_rownnz") else d
        mujoco.mju_sparse2dense(ten_J, d.ten_J, lay.ten_J_rownnz, lay.ten_J_rowadr,
                                lay.ten_J_colind)
    np.testing.assert_allclose(moment, ten_J, atol=5e-6)
    mass = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, mass)  # MuJoCo >= 3.5: (m, d, dst)
    except TypeError:
        mujoco.mj_fullM(m, mass, d.qM)
    np.testing.assert_allclose(np.asarray(ours._impl.M)[0], mass, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(ours.qfrc_bias)[0], d.qfrc_bias, rtol=1e-5, atol=1e-4)


def test_unrolled_contractions_equal_einsum():
    """Every contraction spec the tree, the contacts and the implicit step use, with
    constant (numpy) tables and quaternion tensors, batched and under vmap."""
    rng = np.random.default_rng(0)

    def r(*shape):
        return jnp.asarray(rng.normal(size=shape), jnp.float32)

    table = (rng.random((14, 14)) > 0.6).astype(np.float32)
    cases = [("ijk,...j,...k->...i", kin._H, r(5, 4), r(4)),
             ("rcab,...a,...b->...rc", kin._Q, r(7, 4), r(7, 4)),
             ("rcab,...a,...b,...c->...r", kin._Q, r(4), r(4), r(3)),
             ("...ij,...j->...i", r(5, 3, 3), r(3)),
             ("bc,c->b", table, r(14)), ("bc,ck->bk", table, r(14, 10)),
             ("bij,bj,bkj->bik", r(14, 3, 3), r(14, 3), r(14, 3, 3)),
             ("ik,jk->ij", r(14, 6), r(14, 6)), ("pk,vk->pv", r(68, 3), r(14, 3)),
             ("tp,p->t", np.eye(5, 8, dtype=np.float32), r(8)),
             ("tp,pv->tv", np.zeros((5, 8), np.float32), r(8, 3)),
             ("ikv,ik->v", r(6, 3, 14), r(6, 3)), ("i,ikv,ikw->vw", r(6), r(6, 3, 14), r(6, 3, 14)),
             ("i,iv,iw->vw", r(6), r(6, 14), r(6, 14)), ("tv,t,tw->vw", r(22, 14), r(22), r(22, 14))]
    for spec, *ops in cases:
        want = ct.einsum_highest(spec, *(jnp.asarray(o) for o in ops))
        got = ct.unrolled_contract(spec, *ops)
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-5, atol=1e-5,
                                   err_msg=spec)
        axes = tuple(None if isinstance(o, np.ndarray) else 0 for o in ops)
        batched = jax.vmap(lambda *xs: ct.unrolled_contract(spec, *xs), in_axes=axes)(
            *(o if isinstance(o, np.ndarray) else jnp.stack([o, 2 * o]) for o in ops))
        assert batched.shape == (2,) + want.shape, spec
        np.testing.assert_allclose(np.asarray(batched[0]), np.asarray(want), rtol=1e-5,
                                   atol=1e-5, err_msg=spec)


def test_contraction_form_is_checked_and_restored():
    with pytest.raises(ValueError, match="einsum"):
        with ct.contractions("dots"):
            pass
    with ct.contractions("unrolled"):
        assert ct.traced_form() == "unrolled"
    assert ct.traced_form() == "einsum"  # auto, on this CPU


def test_contact_jacobians_are_the_tree_ones(model):
    m, _, tree = model
    sp = hc.spheres(m)
    np.testing.assert_array_equal(sp.dofs, tree.body_dofs[sp.body])
    # A heel is moved by the pelvis and its own leg's hip, knee and ankle, never the other's.
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in np.nonzero(sp.dofs[0])[0]]
    assert names == ["pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list",
                     "pelvis_rotation", "hip_flexion_r", "hip_adduction_r", "knee_angle_r",
                     "ankle_angle_r"]


@pytest.mark.parametrize("xml, message", [
    ("<body><freejoint/><geom size='.1'/></body>", "only hinge and slide joints"),
    ("<body><joint type='ball'/><geom size='.1'/></body>", "only hinge and slide joints"),
])
def test_unsupported_models_are_refused_by_name(xml, message):
    m = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{xml}</worldbody></mujoco>")
    with pytest.raises(ValueError, match=message):
        kin.tree_of(m)


def test_unsupported_tendons_are_refused_by_name():
    xml = """<mujoco><worldbody><body><joint name='a' type='hinge'/><geom size='.1'/>
      </body></worldbody><tendon><fixed name='t'><joint joint='a' coef='1'/></fixed></tendon>
      </mujoco>"""
    with pytest.raises(ValueError, match="only spatial tendons"):
        kin.tree_of(mujoco.MjModel.from_xml_string(xml))
