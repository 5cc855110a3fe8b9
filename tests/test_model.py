"""The MJCF against the published OpenSim model facts (no JAX compile here)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjx_posture.sim import model as M
from mjx_posture.sim import model_facts as F
from mjx_posture.modeltools import build_model, fit
from mjx_posture.modeltools import osim_kinematics as K

# Reference check numbers at the default pose (all q = 0, pelvis_ty 0.94, lumbar -5 deg),
# computed from the published model (shared reference README, section 3.4): MTU length
# (m) and moment arms r = -dL/dq (m) for hip flexion, hip adduction, knee, ankle.
DEFAULT_POSE_TABLE = {
    "abd": (0.1312, -0.0224, -0.0441, 0.0, 0.0),
    "add": (0.1154, -0.0006, 0.0759, 0.0, 0.0),
    "hamstrings": (0.4146, -0.0492, 0.0114, -0.0315, 0.0),
    "bifemsh": (0.2463, 0.0, 0.0, -0.0204, 0.0),
    "glut_max": (0.2095, -0.0557, -0.0112, 0.0, 0.0),
    "iliopsoas": (0.2609, 0.0385, 0.0028, 0.0, 0.0),
    "rect_fem": (0.4103, 0.0425, -0.0123, 0.0497, 0.0),
    "vasti": (0.1820, 0.0, 0.0, 0.0487, 0.0),
    "gastroc": (0.4507, 0.0, 0.0, -0.0214, -0.0480),
    "soleus": (0.2914, 0.0, 0.0, 0.0, -0.0464),
    "tib_ant": (0.3038, 0.0, 0.0, 0.0, 0.0460),
}
LEG = ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle")
PUBLISHED_MASSES = {"pelvis": 11.777, "femur": 9.3014, "tibia": 3.7075, "talus": 0.1,
                    "calcn": 1.25, "toes": 0.2166, "torso": 34.2366, "head": 0.0}


@pytest.fixture(scope="module")
def mj():
    m = M.load_mj_model()
    return m, mujoco.MjData(m)


def set_pose(m, d, q):
    for i in range(m.njnt):
        d.qpos[m.jnt_qposadr[i]] = q.get(m.joint(i).name, 0.0)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_tendon(m, d)


def mj_lengths(m, d, q):
    set_pose(m, d, q)
    return d.ten_length.copy()


def mj_moment_arms(m, d, q, coords, h=1e-6):
    cols = []
    for c in coords:
        lp = mj_lengths(m, d, q | {c: q[c] + h})
        lm = mj_lengths(m, d, q | {c: q[c] - h})
        cols.append(-(lp - lm) / (2 * h))
    return np.stack(cols, 1)


def test_dofs_names_and_counts(mj):
    m, _ = mj
    assert m.nq == m.nv == 14
    assert m.ntendon == 22 and m.nu == 22
    assert {m.joint(i).name for i in range(m.njnt)} == set(K.COORDINATES)
    assert [m.tendon(i).name for i in range(m.ntendon)] == list(K.MUSCLE_NAMES)
    assert [m.actuator(i).name for i in range(m.nu)] == list(K.MUSCLE_NAMES)
    for b in K.BODY_NAMES:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) >= 0


def test_masses(mj):
    m, _ = mj
    assert m.body_mass.sum() == pytest.approx(75.1646, rel=5e-3)
    for i in range(1, m.nbody):
        name = m.body(i).name
        base = name[:-2] if name.endswith(("_r", "_l")) else name
        assert m.body_mass[i] == pytest.approx(PUBLISHED_MASSES[base], rel=5e-3, abs=1e-9), name


def test_com_matches_reference(mj):
    m, d = mj
    set_pose(m, d, dict(K.DEFAULT_POSE))
    com = d.subtree_com[0]
    # Reference: whole-body COM at x = -0.083 m, y(up) = 0.963 m, on the midline.
    np.testing.assert_allclose(com, [-0.0833, 0.0, 0.9633], atol=5e-4)


def test_reference_kinematics_reproduce_published_table():
    """The exact OpenSim re-implementation gives the reference table at the default pose."""
    q = dict(K.DEFAULT_POSE)
    L = K.mtu_lengths(q)
    r = K.moment_arms(q, [f"{c}_r" for c in LEG])
    for i, name in enumerate(K.MUSCLE_NAMES[:11]):
        row = DEFAULT_POSE_TABLE[name[:-2]]
        assert L[i] == pytest.approx(row[0], abs=1e-4), name
        np.testing.assert_allclose(r[i], row[1:], atol=1e-4, err_msg=name)
    assert K.KNEE_X(0.0) == pytest.approx(-0.0045, abs=1e-4)
    assert K.KNEE_Y(0.0) == pytest.approx(-0.3958, abs=1e-4)


def test_simm_spline_interpolates_and_extrapolates_linearly():
    sp = K.SimmSpline(*F.KNEE_TY)
    np.testing.assert_allclose(sp(np.array(F.KNEE_TY[0])), F.KNEE_TY[1], atol=1e-12)
    x0, x1 = F.KNEE_TY[0][-1], F.KNEE_TY[0][-1] + 0.5
    assert sp(x1) == pytest.approx(sp(x0) + 0.5 * sp.deriv(x0), abs=1e-12)
    two = K.SimmSpline([0.0, 1.0], [2.0, 4.0])
    assert two(0.25) == pytest.approx(2.5)


@pytest.mark.parametrize("side", ["r", "l"])
def test_default_pose_mtu_and_moment_arms(mj, side):
    """Within 5 mm of the reference table at the default pose, both legs, all signs."""
    m, d = mj
    q = dict(K.DEFAULT_POSE)
    L = mj_lengths(m, d, q)
    r = mj_moment_arms(m, d, q, [f"{c}_{side}" for c in LEG])
    off = 0 if side == "r" else 11
    for i in range(11):
        name = K.MUSCLE_NAMES[off + i][:-2]
        row = DEFAULT_POSE_TABLE[name]
        assert L[off + i] == pytest.approx(row[0], abs=2e-3), name
        np.testing.assert_allclose(r[off + i], row[1:], atol=5e-3, err_msg=name)
        nonzero = np.abs(row[1:]) > 5e-3
        assert np.all(np.sign(r[off + i][nonzero]) == np.sign(np.array(row[1:])[nonzero])), name


def test_moment_arms_over_random_poses(mj):
    """Mean moment-arm error over random poses < 5 mm (MyoConverter reached 9.8 mm)."""
    m, d = mj
    rng = np.random.default_rng(7)
    errs = []
    for _ in range(40):
        q = dict(K.DEFAULT_POSE)
        for c in LEG:
            lo, hi = np.deg2rad(F.LIMITS[c])
            for s in ("r", "l"):
                q[f"{c}_{s}"] = rng.uniform(lo, hi)
        coords = [f"{c}_{s}" for s in ("r", "l") for c in LEG]
        ours = mj_moment_arms(m, d, q, coords)
        ref = K.moment_arms(q, coords)
        for i, mus in enumerate(K.MUSCLE_NAMES):
            spans = fit.spanned(mus[:-2])
            for j, c in enumerate(coords):
                if c[:-2] in spans and c.endswith(mus[-1]):
                    errs.append(abs(ours[i, j] - ref[i, j]))
    assert np.mean(errs) < 5e-3


def test_mjcf_kinematics_equal_generator_model(mj):
    """The MJCF computes what the generator's hinge-knee model says (writer is right),
    and is exact wherever the knee is straight."""
    m, d = mj
    T = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    rng = np.random.default_rng(3)
    for trial in range(10):
        q = {c: v + rng.uniform(-0.4, 0.4) for c, v in K.DEFAULT_POSE.items()}
        if trial < 3:
            q["knee_angle_r"] = q["knee_angle_l"] = 0.0
        set_pose(m, d, q)
        approx = fit.hinge_kinematics(q)
        exact = K.forward_kinematics(q)
        for b in K.BODY_NAMES:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b)
            np.testing.assert_allclose(d.xpos[bid], T @ approx.p[b], atol=2e-6)
            np.testing.assert_allclose(d.xmat[bid].reshape(3, 3), T @ approx.R[b] @ T.T, atol=2e-6)
            if trial < 3:
                np.testing.assert_allclose(d.xpos[bid], T @ exact.p[b], atol=2e-6)


@pytest.mark.parametrize("side", ["r", "l"])
def test_sign_conventions(mj, side):
    """osim-rl's signs: hip flexion +, hip adduction +, knee + = extension, ankle + = dorsiflexion."""
    m, d = mj
    lateral = -1.0 if side == "r" else 1.0  # MuJoCo +y is left

    def pos(body, **q):
        set_pose(m, d, dict(K.DEFAULT_POSE) | {f"{k}_{side}": v for k, v in q.items()})
        return d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{body}_{side}")].copy()

    base_knee, base_toe = pos("tibia"), pos("toes")
    assert pos("tibia", hip_flexion=0.3)[0] > base_knee[0] + 0.05  # knee swings forward
    # Adduction brings the knee toward the midline (y toward 0 from the hip side).
    assert (pos("tibia", hip_adduction=0.2)[1] - base_knee[1]) * lateral < -0.03
    assert pos("talus", knee_angle=-0.5)[0] < pos("talus")[0] - 0.1  # flexion: foot goes back
    assert pos("toes", ankle_angle=0.3)[2] > base_toe[2] + 0.02  # dorsiflexion: toes up


def test_committed_mjcf_is_up_to_date():
    # Regenerates the MJCF, fits included (~10 s on 2 cores). Numbers may differ within
    # CHECK_TOL (the fit's last digits move with SciPy); anything more is caught.
    assert build_model.main(["--check"]) == 0
    text = build_model.ASSET.read_text()
    assert build_model.differences(text, text.replace(' pos="', ' pos="1', 1)) is not None
    assert build_model.differences(text, text.replace('<site ', '<site  ', 1)) is not None
    assert build_model.differences(text, text.replace('0.004"', '0.00401"', 1)) is None
