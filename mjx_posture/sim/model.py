"""The MuJoCo model: load the MJCF, make the MJX model, and resolve names to indices once.

Nothing here runs per step; :class:`ModelInfo` holds static NumPy tables that the
jitted env closes over.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco import mjx

from mjx_posture.sim import kinematics as kin
from mjx_posture.sim.model_facts import BODY_NAMES, COORDINATES, MUSCLE_NAMES

ASSET = Path(__file__).parent.parent / "assets" / "gait14dof22musc.xml"

# OpenSim BodySet order plus ground first: the 14 "bodies" of the paper's observation.
OBS_BODIES = ("ground",) + BODY_NAMES
# The 7 joints of the observation, each with up to three coordinates (zero-padded):
# ground_pelvis uses its three rotations (its translations are the pelvis position in
# body_pos); the hips have flexion and adduction (rotation is locked at 0).
OBS_JOINTS = (
    ("ground_pelvis", ("pelvis_tilt", "pelvis_list", "pelvis_rotation")),
    ("hip_r", ("hip_flexion_r", "hip_adduction_r", None)),
    ("knee_r", ("knee_angle_r", None, None)),
    ("ankle_r", ("ankle_angle_r", None, None)),
    ("hip_l", ("hip_flexion_l", "hip_adduction_l", None)),
    ("knee_l", ("knee_angle_l", None, None)),
    ("ankle_l", ("ankle_angle_l", None, None)),
)
LIMITED_COORDS = tuple(f"{c}_{s}" for s in ("r", "l")
                       for c in ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle"))
FOOT_GEOMS = {"r": ("r_heel", "r_toe1", "r_toe2"), "l": ("l_heel", "l_toe1", "l_toe2")}


@dataclass(frozen=True)
class ModelInfo:
    """Index tables (NumPy) resolved from names; shared by every env instance."""

    coord_qpos: np.ndarray  # (14,) qpos index of each OpenSim coordinate, COORDINATES order
    coord_dof: np.ndarray  # (14,) dof index of each coordinate
    obs_body_ids: np.ndarray  # (13,) MuJoCo body ids in OpenSim BodySet order
    obs_joint_dofs: np.ndarray  # (7, 3) dof index per observation slot, -1 = zero pad
    limit_dofs: np.ndarray  # (8,) dofs with a CoordinateLimitForce
    limit_lo: np.ndarray  # (8,) rad
    limit_hi: np.ndarray  # (8,) rad
    floor_geom: int
    foot_of_contact: np.ndarray  # (ncon,) 0 = right foot, 1 = left foot
    pelvis_body: int
    pelvis_ty_qpos: int
    total_mass: float
    qpos0: np.ndarray
    foot_geoms: np.ndarray  # (6,) contact-sphere geom ids, right then left
    linear_dofs: np.ndarray  # (3,) the pelvis translations
    angular_dofs: np.ndarray  # (11,) every rotational coordinate
    tree: kin.Tree  # the joint tree's topology, for the unrolled kinematics


def load_mj_model(substeps: int = 10, control_dt: float = 0.01, iterations: int = 4,
                  ls_iterations: int = 6, mujoco_contacts: bool = False) -> mujoco.MjModel:
    """The MjModel with solver settings applied (timestep = control_dt / substeps).

    Without ``mujoco_contacts`` the MJCF contact pairs are disabled: the feet then touch
    the floor only through :mod:`mjx_posture.sim.contact` (Hunt-Crossley).
    """
    m = mujoco.MjModel.from_xml_path(str(ASSET))
    m.opt.timestep = control_dt / substeps
    m.opt.iterations = iterations
    m.opt.ls_iterations = ls_iterations
    if not mujoco_contacts:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return m


def _name2id(m, kind, name) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise KeyError(f"{name!r} is not in the MJCF")
    return i


def make_info(m: mujoco.MjModel) -> ModelInfo:
    from mjx_posture.sim import model_facts as F

    jid = {c: _name2id(m, mujoco.mjtObj.mjOBJ_JOINT, c) for c in COORDINATES}
    coord_qpos = np.array([m.jnt_qposadr[jid[c]] for c in COORDINATES])
    coord_dof = np.array([m.jnt_dofadr[jid[c]] for c in COORDINATES])
    if m.nq != m.nv or not np.array_equal(coord_qpos, coord_dof):
        raise ValueError("the MJCF must use scalar joints only (qpos index = dof index)")
    dof_of = dict(zip(COORDINATES, coord_dof))
    obs_joint_dofs = np.array([[dof_of[c] if c else -1 for c in coords]
                               for _, coords in OBS_JOINTS])
    lims = [F.LIMITS[c[:-2]] for c in LIMITED_COORDS]
    tendon_ids = [_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, n) for n in MUSCLE_NAMES]
    if tendon_ids != list(range(len(MUSCLE_NAMES))):
        raise ValueError("MJCF tendons must be in OpenSim muscle order")
    # Contact order is static (the MJCF pairs): which foot each contact belongs to.
    geom_foot = {}
    for foot, names in FOOT_GEOMS.items():
        for n in names:
            geom_foot[_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)] = 0 if foot == "r" else 1
    foot_of_pair = np.array([geom_foot[int(g)] for g in m.pair_geom2])
    return ModelInfo(
        coord_qpos=coord_qpos,
        coord_dof=coord_dof,
        obs_body_ids=np.array([_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in BODY_NAMES]),
        obs_joint_dofs=obs_joint_dofs,
        limit_dofs=np.array([dof_of[c] for c in LIMITED_COORDS]),
        limit_lo=np.deg2rad([lo for lo, _ in lims]),
        limit_hi=np.deg2rad([hi for _, hi in lims]),
        floor_geom=_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        foot_of_contact=foot_of_pair,
        pelvis_body=_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis"),
        pelvis_ty_qpos=int(coord_qpos[COORDINATES.index("pelvis_ty")]),
        total_mass=float(m.body_mass.sum()),
        qpos0=m.qpos0.copy(),
        foot_geoms=np.array([_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
                             for n in FOOT_GEOMS["r"] + FOOT_GEOMS["l"]]),
        linear_dofs=m.jnt_dofadr[m.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE],
        angular_dofs=m.jnt_dofadr[m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE],
        tree=kin.tree_of(m),
    )


@functools.lru_cache(maxsize=8)
def load(substeps: int = 10, control_dt: float = 0.01, iterations: int = 4,
         ls_iterations: int = 6, mujoco_contacts: bool = False):
    """(MjModel, mjx.Model, ModelInfo) for these settings; cached."""
    m = load_mj_model(substeps, control_dt, iterations, ls_iterations, mujoco_contacts)
    return m, mjx.put_model(m, impl="jax"), make_info(m)
