"""Generate ``assets/gait14dof22musc.xml`` from the OpenSim model facts.

Run ``python -m mjx_posture.build_model`` to regenerate the MJCF, ``--check`` to verify
that the committed file is what this generator writes (the tests do this).

What is exact and what is approximated
--------------------------------------
Exact: bodies (masses, centres of mass, inertias), joint locations and axes, the 14
coordinates with OpenSim's names, units and signs, all published fixed path points,
contact sphere placement and the locked lumbar angle.

Approximated, because MuJoCo has no equivalent (errors are measured by
:func:`fit_report` and reported in ``docs/model_validation.md``):

* **Knee.** OpenSim translates the tibia along SimmSplines of the knee angle. We use one
  hinge whose axis passes through a fixed point of the femur frame, fitted by weighted
  least squares to the spline motion over the knee's range (weight 1 for knee angles
  above -1.2 rad, 0.3 below); the tibia origin is exact at full extension.
* **Conditional path points** (hamstrings, iliopsoas, gastroc: active near standing;
  rect_fem, vasti: active only beyond ~80 deg of knee flexion) and **moving path points**
  (the rect_fem and vasti insertions, which slide with the knee angle). Each is replaced
  by a fixed site, or dropped, whichever best reproduces OpenSim's MTU length and moment
  arms over sampled poses; fixed-site locations are fitted by least squares. The
  resulting choice per point is written into the MJCF as a comment.
"""

from __future__ import annotations

import argparse
import functools
import io
import sys
from pathlib import Path

import numpy as np

from mjx_posture import model_facts as F
from mjx_posture.modeltools import osim_kinematics as K

ASSET = Path(__file__).parent / "assets" / "gait14dof22musc.xml"

# Control and physics timing defaults (the env may override the substep count).
TIMESTEP = 0.001  # s, physics step: the control step 0.01 s is 10 substeps

# MuJoCo soft-contact parameters for the MJCF pairs (used with ``contact: mujoco``; the
# default contact is the exact Hunt-Crossley law in mjx_posture.contact). Fitted by
# ``python -m mjx_posture.validate --calibrate-mujoco-contact`` to OpenSim's pelvis
# trajectories (passive, low, co-contraction, 4 cm drop) at 1 ms physics steps.
CONTACT_SOLREF = (0.10505, 1.37332)
CONTACT_SOLIMP = (0.84478, 0.98861, 0.02846, 0.5, 2.0)

LEG_COORDS = ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle")
# Pose ranges used to fit and to measure the path approximations: the physiological
# ranges that the CoordinateLimitForces allow (model_facts.LIMITS), in radians.
FIT_RANGES = {c: np.deg2rad(F.LIMITS[c]) for c in LEG_COORDS}
# Standing neighbourhood, sampled as densely as the full range.
STANDING_RANGES = {"hip_flexion": (-0.3, 0.6), "hip_adduction": (-0.2, 0.2),
                   "knee_angle": (-0.8, 0.0), "ankle_angle": (-0.4, 0.3)}


def os_to_mj(v) -> np.ndarray:
    """OpenSim (x fwd, y up, z right) -> MuJoCo (x fwd, y left, z up)."""
    v = np.asarray(v, float)
    return np.array([v[0], -v[2], v[1]])


# --------------------------------------------------------------------------- knee fit
def fit_knee_center() -> np.ndarray:
    """Fixed knee-axis point (femur frame, OpenSim x, y) best matching the splines."""
    from scipy.optimize import least_squares

    q = np.linspace(-2.0944, 0.17453, 400)
    w = np.where(q > -1.2, 1.0, 0.3)
    tx, ty = K.KNEE_X(q), K.KNEE_Y(q)
    o = np.array([K.KNEE_X(0.0), K.KNEE_Y(0.0)])

    def res(p):
        x, y = hinge_tibia_origin(p, o, q)
        return np.concatenate([w * (x - tx), w * (y - ty)])

    return least_squares(res, o + [0.0, 0.01], xtol=1e-12, ftol=1e-12).x


def hinge_tibia_origin(center, origin0, q):
    """Tibia origin in the femur frame when it rotates by q about ``center``."""
    c, s = np.cos(q), np.sin(q)
    v = origin0 - center
    return center[0] + c * v[0] - s * v[1], center[1] + s * v[0] + c * v[1]


@functools.lru_cache(maxsize=1)
def knee_center() -> tuple:
    return tuple(fit_knee_center())


def hinge_kinematics(q) -> K.Pose:
    """What the MJCF computes: OpenSim kinematics with the fitted hinge knee."""
    pose = K.forward_kinematics(q)
    center = np.asarray(knee_center())
    o = np.array([K.KNEE_X(0.0), K.KNEE_Y(0.0)])
    for s in K.SIDES:
        qk = float(q.get(f"knee_angle_{s}", 0.0))
        x, y = hinge_tibia_origin(center, o, qk)
        fem = f"femur_{s}"
        tib = pose.p[fem] + pose.R[fem] @ np.array([x, y, 0.0])
        shift = tib - pose.p[f"tibia_{s}"]
        for b in ("tibia", "talus", "calcn", "toes"):
            pose.p[f"{b}_{s}"] = pose.p[f"{b}_{s}"] + shift
    return pose


# --------------------------------------------------------------- path approximation
# Weight of the default (standing) pose, which comes first in the fitting samples, in
# the least-squares residuals: standing is where the agent spends its time.
DEFAULT_POSE_WEIGHT = 50.0


def sample_poses(n: int, seed: int) -> list[dict]:
    """The default pose, then random right-leg poses: a quarter over the full limit
    ranges, the rest near standing."""
    rng = np.random.default_rng(seed)
    poses = [dict(K.DEFAULT_POSE)]
    for i in range(n):
        ranges = FIT_RANGES if i % 4 == 0 else STANDING_RANGES
        q = dict(K.DEFAULT_POSE)
        for c in LEG_COORDS:
            q[f"{c}_r"] = rng.uniform(*ranges[c])
        poses.append(q)
    return poses


def spanned(base: str) -> tuple:
    """Leg coordinates that a muscle's path crosses (from its bodies)."""
    bodies = {pt[1] for pt in F.PATHS[base]}
    chain = ["pelvis", "femur", "tibia", "calcn"]
    idx = sorted(chain.index(b) for b in bodies)
    joints = {0: ("hip_flexion", "hip_adduction"), 1: ("knee_angle",), 2: ("ankle_angle",)}
    out = []
    for j in range(idx[0], idx[-1]):
        out += joints[j]
    return tuple(out)


class PathData:
    """Body poses at sampled poses (and at +-h per coordinate, for moment arms)."""

    H = 1e-5

    def __init__(self, poses):
        self.poses = poses
        self.base = [(K.forward_kinematics(q), hinge_kinematics(q)) for q in poses]
        self.shift = {}
        for c in LEG_COORDS:
            for sgn in (1, -1):
                qs = [q | {f"{c}_r": q[f"{c}_r"] + sgn * self.H} for q in poses]
                self.shift[c, sgn] = [(K.forward_kinematics(q), hinge_kinematics(q)) for q in qs]
                self.shift[c, sgn, "q"] = qs

    def exact(self, muscle):
        """Exact MTU lengths (N,) and moment arms (N, n_spanned)."""
        base = muscle[:-2]
        L = np.array([K.mtu_length(muscle, q, p[0]) for q, p in zip(self.poses, self.base)])
        r = []
        for c in spanned(base):
            lp = [K.mtu_length(muscle, q, p[0], q0) for q, p, q0 in
                  zip(self.shift[c, 1, "q"], self.shift[c, 1], self.poses)]
            lm = [K.mtu_length(muscle, q, p[0], q0) for q, p, q0 in
                  zip(self.shift[c, -1, "q"], self.shift[c, -1], self.poses)]
            r.append(-(np.array(lp) - np.array(lm)) / (2 * self.H))
        return L, np.stack(r, axis=1)

    def stacked(self, sets, body):
        R = np.stack([p[1].R[body] for p in sets])
        t = np.stack([p[1].p[body] for p in sets])
        return R, t


def site_path_lengths(points, sets):
    """MTU length through fixed sites [(body, loc_os)] for a list of hinge poses."""
    acc = 0.0
    prev = None
    for body, loc in points:
        R = np.stack([p[1].R[body] for p in sets])
        t = np.stack([p[1].p[body] for p in sets])
        x = t + R @ np.asarray(loc)
        if prev is not None:
            acc = acc + np.linalg.norm(x - prev, axis=1)
        prev = x
    return acc


def approx_metrics(muscle, points, data: PathData):
    L = site_path_lengths(points, data.base)
    r = []
    for c in spanned(muscle[:-2]):
        lp = site_path_lengths(points, data.shift[c, 1])
        lm = site_path_lengths(points, data.shift[c, -1])
        r.append(-(lp - lm) / (2 * data.H))
    return L, np.stack(r, axis=1)


def candidate_paths(base):
    """Yield (label, points-builder, n_free) alternatives for a muscle's special points."""
    pts = F.PATHS[base]
    special = [i for i, p in enumerate(pts) if p[0] in "CM"]
    options = []
    for i in special:
        # A moving point is an insertion: it can move to a fitted site but never vanish.
        opts = ["fit", "keep"] + (["drop"] if pts[i][0] == "C" else [])
        options.append([(i, o) for o in opts])
    import itertools

    for combo in itertools.product(*options):
        yield dict(combo)


def build_points(base, side, choice, free):
    """Fixed-site path for one choice; ``free`` holds fitted locations (OpenSim frame)."""
    out, labels = [], []
    k = 0
    for i, pt in enumerate(F.PATHS[base]):
        body = K._side_body(pt[1], side)
        if pt[0] == "P":
            out.append((body, K.mirror(pt[2], side)))
            labels.append("published")
            continue
        how = choice[i]
        kind = "conditional" if pt[0] == "C" else "moving"
        if how == "drop":
            continue
        if how == "keep":
            out.append((body, K.mirror(pt[2], side)))
            where = "published location" if pt[0] == "C" else "full-extension location"
            labels.append(f"{kind} point fixed at its {where}")
        else:
            out.append((body, K.mirror(free[3 * k:3 * k + 3], side)))
            labels.append(f"{kind} point replaced by a fitted fixed site")
            k += 1
    return out, labels


def fit_muscle(base, data: PathData, exact):
    """Best substitute path for one muscle (right side); returns (choice, free, loss)."""
    from scipy.optimize import least_squares

    L0, r0 = exact
    w = np.ones(len(L0))
    w[0] = DEFAULT_POSE_WEIGHT
    best = None
    for choice in candidate_paths(base):
        n_free = sum(1 for v in choice.values() if v == "fit")
        init = np.concatenate([np.asarray(F.PATHS[base][i][2]) for i, v in
                               sorted(choice.items()) if v == "fit"]) if n_free else np.zeros(0)

        def res(x, choice=choice):
            pts, _ = build_points(base, "r", choice, x)
            L, r = approx_metrics(base + "_r", pts, data)
            return np.concatenate([w * (L - L0), (w[:, None] * (r - r0)).ravel()])

        if n_free:
            sol = least_squares(res, init, xtol=1e-10, ftol=1e-10, max_nfev=200)
            x = sol.x
        else:
            x = init
        loss = float(np.mean(res(x) ** 2))
        if best is None or loss < best[2]:
            best = (choice, x, loss)
    return best


@functools.lru_cache(maxsize=1)
def fitted_paths() -> dict:
    """{muscle base name: (choice, free locations)} for muscles with special points."""
    data = PathData(sample_poses(600, seed=0))
    out = {}
    for base, pts in F.PATHS.items():
        if any(p[0] in "CM" for p in pts):
            choice, x, _ = fit_muscle(base, data, data.exact(base + "_r"))
            out[base] = (choice, tuple(np.round(x, 6)))
    return out


def muscle_sites(muscle: str):
    """[(body, loc_os, label)] of the MJCF path of ``muscle`` (e.g. 'vasti_l')."""
    base, side = muscle[:-2], muscle[-1]
    if base in fitted_paths():
        choice, free = fitted_paths()[base]
        pts, labels = build_points(base, side, choice, np.asarray(free))
    else:
        pts, labels = build_points(base, side, {}, np.zeros(0))
    return [(b, loc, lab) for (b, loc), lab in zip(pts, labels)]


def fit_report(n: int = 2000, seed: int = 1) -> dict:
    """Errors of the MJCF paths against exact OpenSim kinematics on fresh poses."""
    data = PathData(sample_poses(n, seed))
    out = {}
    for base in F.PATHS:
        m = base + "_r"
        L0, r0 = data.exact(m)
        pts = [(b, loc) for b, loc, _ in muscle_sites(m)]
        L, r = approx_metrics(m, pts, data)
        out[m] = dict(coords=spanned(base), length_err=np.abs(L - L0), arm_err=np.abs(r - r0))
    return out


# ------------------------------------------------------------------------ MJCF writer
def _f(v, nd=6):
    return " ".join(f"{x:.{nd}g}" if abs(x) > 1e-12 else "0" for x in np.atleast_1d(v))


def _inertial(w, body, indent):
    key = body if body in F.BODIES else body[:-2] + "_r"
    mass, c, I = F.BODIES[key]
    side = body[-1] if body.endswith(("_r", "_l")) else "r"
    if mass == 0.0:
        return
    pos = os_to_mj(K.mirror(c, side))
    w(f'{indent}<inertial pos="{_f(pos)}" mass="{mass:g}" '
      f'diaginertia="{_f([I[0], I[2], I[1]])}"/>')


# Visual-only geoms (no mass, no collision), OpenSim frame endpoints.
VISUALS = {
    "pelvis": [("capsule", (-0.12, 0.0, -0.08), (-0.12, 0.0, 0.08), 0.06),
               ("capsule", (-0.05, -0.05, -0.09), (-0.05, -0.05, 0.09), 0.04)],
    "femur": [("capsule", (0.0, 0.0, 0.0), (0.0, -0.38, 0.0), 0.035)],
    "tibia": [("capsule", (0.0, -0.03, 0.0), (0.0, -0.42, 0.0), 0.03)],
    "calcn": [("box", (0.09, 0.0, 0.0), (0.10, 0.02, 0.045), None)],
    "toes": [("box", (0.03, -0.005, 0.0), (0.035, 0.012, 0.045), None)],
    "torso": [("ellipsoid", (-0.03, 0.26, 0.0), (0.11, 0.28, 0.17), None),
              ("sphere", (0.0, 0.62, 0.0), None, 0.1)],
}


def _visuals(w, body, side, indent):
    base = body if body in VISUALS else body[:-2]
    for kind, a, b, r in VISUALS.get(base, []):
        a = os_to_mj(K.mirror(a, side))
        common = 'contype="0" conaffinity="0" group="1" density="0" material="bone"'
        if kind == "capsule":
            b = os_to_mj(K.mirror(b, side))
            w(f'{indent}<geom type="capsule" fromto="{_f(np.concatenate([a, b]))}" '
              f'size="{r:g}" {common}/>')
        elif kind == "box":
            half = np.abs(os_to_mj(b))
            w(f'{indent}<geom type="box" pos="{_f(a)}" size="{_f(half)}" {common}/>')
        elif kind == "ellipsoid":
            half = np.abs(os_to_mj(b))
            w(f'{indent}<geom type="ellipsoid" pos="{_f(a)}" size="{_f(half)}" {common}/>')
        else:
            w(f'{indent}<geom type="sphere" pos="{_f(a)}" size="{r:g}" {common}/>')


def _sites_for(body: str) -> list:
    out = []
    for m in K.MUSCLE_NAMES:
        for k, (b, loc, label) in enumerate(muscle_sites(m)):
            if b == body:
                out.append((f"{m}-P{k + 1}", loc, label))
    return out


def _write_sites(w, body, indent):
    for name, loc, label in _sites_for(body):
        note = "" if label == "published" else f"  <!-- {label} -->"
        w(f'{indent}<site name="{name}" pos="{_f(os_to_mj(loc))}" size="0.004" '
          f'rgba="0.8 0.2 0.2 1" group="3"/>{note}')


def write_mjcf() -> str:
    buf = io.StringIO()
    w = lambda s="": buf.write(s + "\n")  # noqa: E731
    center = np.asarray(knee_center())
    knee0 = np.array([K.KNEE_X(0.0), K.KNEE_Y(0.0), 0.0])
    w("<!--")
    w("  gait14dof22musc: 14-DoF, 22-muscle human lower body, rebuilt for MuJoCo/MJX.")
    w("  GENERATED by `python -m mjx_posture.build_model` from mjx_posture/model_facts.py;")
    w("  do not edit by hand.")
    w("")
    w("  Source model: OpenSim gait14dof22musc (osim-rl, 2017-03-20), CC BY 3.0.")
    w("  Credits: Delp et al. 1990; Yamaguchi & Zajac 1989; Anderson & Pandy 1999/2001;")
    w("  D.G. Thelen, A. Seth, F.C. Anderson, S.L. Delp (gait2392/2354); reduced by Seth and")
    w("  Anderson (gait9dof18); adjusted by Carmichael Ong. http://creativecommons.org/licenses/by/3.0/")
    w("")
    w("  Frame: MuJoCo Z up, X forward, Y left; OpenSim (x, y, z) -> MuJoCo (x, -z, y).")
    w("  Joints carry OpenSim coordinate names, units and signs.")
    w(f"  Knee: one hinge about a fixed femur point (OpenSim frame x={center[0]:.6f},")
    w(f"  y={center[1]:.6f}) fitted to the SimmSpline tibia translation.")
    w("  Muscles: the 22 tendons carry no force of their own: each <general> actuator")
    w("  receives the Thelen-2003 tendon force computed by mjx_posture.muscle (as -force).")
    w("  CoordinateLimitForces are applied by mjx_posture.physics (qfrc_applied).")
    w("-->")
    w('<mujoco model="gait14dof22musc">')
    w('  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>')
    w(f'  <option timestep="{TIMESTEP}" gravity="0 0 {-F.GRAVITY}" integrator="Euler" '
      'cone="pyramidal" jacobian="dense">')
    w('    <flag eulerdamp="disable"/>')
    w("  </option>")
    w('  <size memory="1M"/>')
    w("  <visual>")
    w('    <global offwidth="1280" offheight="720"/>')
    w('    <quality shadowsize="2048"/>')
    w("  </visual>")
    w("  <default>")
    w('    <joint limited="false" armature="0" damping="0"/>')
    w('    <tendon width="0.006" rgba="0.2 0.2 0.8 1"/>')
    w('    <general ctrllimited="false" gainprm="1" biastype="none"/>')
    w("  </default>")
    w("  <asset>")
    w('    <texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.6 0.65" '
      'rgb2="0.45 0.5 0.55" width="512" height="512"/>')
    w('    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>')
    w('    <material name="bone" rgba="0.9 0.87 0.8 1"/>')
    w('    <material name="contact" rgba="0.3 0.7 0.3 0.6"/>')
    w("  </asset>")
    w("  <worldbody>")
    w('    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>')
    w('    <camera name="side" pos="0.2 -3.0 1.0" xyaxes="1 0 0 0 0.3 1" mode="fixed"/>')
    w('    <camera name="front" pos="3.0 0 1.0" xyaxes="0 1 0 -0.3 0 1" mode="fixed"/>')
    w('    <geom name="floor" type="plane" size="10 10 0.1" material="grid" '
      'contype="0" conaffinity="0"/>')
    w(f'    <body name="pelvis" pos="0 0 {F.DEFAULT_PELVIS_HEIGHT}">')
    i4 = "      "
    # Slides first, along ground axes: OpenSim translates in the parent (ground) frame.
    w(f'{i4}<joint name="pelvis_tx" type="slide" axis="1 0 0"/>')
    w(f'{i4}<joint name="pelvis_ty" type="slide" axis="0 0 1" ref="{F.DEFAULT_PELVIS_HEIGHT}"/>')
    w(f'{i4}<joint name="pelvis_tz" type="slide" axis="0 -1 0"/>')
    # Body-fixed Z (tilt), X (list), Y (rotation) in OpenSim axes.
    w(f'{i4}<joint name="pelvis_tilt" type="hinge" axis="0 -1 0"/>')
    w(f'{i4}<joint name="pelvis_list" type="hinge" axis="1 0 0"/>')
    w(f'{i4}<joint name="pelvis_rotation" type="hinge" axis="0 0 1"/>')
    _inertial(w, "pelvis", i4)
    _visuals(w, "pelvis", "r", i4)
    _write_sites(w, "pelvis", i4)
    for s in K.SIDES:
        sign = 1.0 if s == "r" else -1.0
        hip = os_to_mj(K.mirror(F.JOINTS["femur_r"][2], s))
        w(f'{i4}<body name="femur_{s}" pos="{_f(hip)}">')
        i6 = i4 + "  "
        w(f'{i6}<joint name="hip_flexion_{s}" type="hinge" axis="0 -1 0"/>')
        w(f'{i6}<joint name="hip_adduction_{s}" type="hinge" axis="{_f([sign, 0, 0])}"/>')
        _inertial(w, f"femur_{s}", i6)
        _visuals(w, f"femur_{s}", s, i6)
        _write_sites(w, f"femur_{s}", i6)
        w(f'{i6}<body name="tibia_{s}" pos="{_f(os_to_mj(knee0))}">')
        i8 = i6 + "  "
        axis_pos = os_to_mj(np.array([center[0], center[1], 0.0]) - knee0)
        w(f'{i8}<joint name="knee_angle_{s}" type="hinge" axis="0 -1 0" pos="{_f(axis_pos)}"/>')
        _inertial(w, f"tibia_{s}", i8)
        _visuals(w, f"tibia_{s}", s, i8)
        _write_sites(w, f"tibia_{s}", i8)
        w(f'{i8}<body name="talus_{s}" pos="{_f(os_to_mj(F.JOINTS["talus_r"][2]))}">')
        i10 = i8 + "  "
        w(f'{i10}<joint name="ankle_angle_{s}" type="hinge" axis="0 -1 0"/>')
        _inertial(w, f"talus_{s}", i10)
        sub = os_to_mj(K.mirror(F.JOINTS["calcn_r"][2], s))
        w(f'{i10}<body name="calcn_{s}" pos="{_f(sub)}">')
        i12 = i10 + "  "
        _inertial(w, f"calcn_{s}", i12)
        _visuals(w, f"calcn_{s}", s, i12)
        body, loc, r = F.CONTACT_SPHERES["heel"]
        w(f'{i12}<geom name="{s}_heel" type="sphere" pos="{_f(os_to_mj(loc))}" size="{r:g}" '
          'material="contact" contype="0" conaffinity="0"/>')
        _write_sites(w, f"calcn_{s}", i12)
        mtp = os_to_mj(K.mirror(F.JOINTS["toes_r"][2], s))
        w(f'{i12}<body name="toes_{s}" pos="{_f(mtp)}">')
        i14 = i12 + "  "
        _inertial(w, f"toes_{s}", i14)
        _visuals(w, f"toes_{s}", s, i14)
        for name in ("toe1", "toe2"):
            body, loc, r = F.CONTACT_SPHERES[name]
            w(f'{i14}<geom name="{s}_{name}" type="sphere" pos="{_f(os_to_mj(loc))}" '
              f'size="{r:g}" material="contact" contype="0" conaffinity="0"/>')
        w(f"{i12}</body>")
        w(f"{i10}</body>")
        w(f"{i8}</body>")
        w(f"{i6}</body>")
        w(f"{i4}</body>")
    back = os_to_mj(F.JOINTS["torso"][2])
    half = -F.LUMBAR_EXTENSION / 2.0  # rotation about MuJoCo -Y by the lumbar angle
    w(f'{i4}<body name="torso" pos="{_f(back)}" quat="{_f([np.cos(half), 0, np.sin(half), 0], 9)}">')
    _inertial(w, "torso", i4 + "  ")
    _visuals(w, "torso", "r", i4 + "  ")
    w(f'{i4}  <body name="head" pos="{_f(os_to_mj(F.JOINTS["head"][2]))}"/>')
    w(f"{i4}</body>")
    w("    </body>")
    w("  </worldbody>")
    w("  <contact>")
    for s in K.SIDES:
        for name in ("heel", "toe1", "toe2"):
            w(f'    <pair name="{s}_{name}_floor" geom1="floor" geom2="{s}_{name}" condim="3" '
              f'friction="{F.HUNT_CROSSLEY["friction"]:g} {F.HUNT_CROSSLEY["friction"]:g} 0.005 0.0001 0.0001" '
              f'solref="{_f(CONTACT_SOLREF)}" solimp="{_f(CONTACT_SOLIMP)}"/>')
    w("  </contact>")
    w("  <tendon>")
    for m in K.MUSCLE_NAMES:
        w(f'    <spatial name="{m}">')
        for k, _ in enumerate(muscle_sites(m)):
            w(f'      <site site="{m}-P{k + 1}"/>')
        w("    </spatial>")
    w("  </tendon>")
    w("  <actuator>")
    for m in K.MUSCLE_NAMES:
        w(f'    <general name="{m}" tendon="{m}"/>')
    w("  </actuator>")
    w("  <keyframe>")
    w('    <key name="default" qpos="0 0.94 0 0 0 0 0 0 0 0 0 0 0 0"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return buf.getvalue()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if the committed MJCF differs from what would be written")
    ap.add_argument("--report", action="store_true", help="print path-approximation errors")
    args = ap.parse_args(argv)
    text = write_mjcf()
    if args.report:
        for m, r in fit_report().items():
            print(f"{m:14s} L mean {1e3 * r['length_err'].mean():6.2f} max "
                  f"{1e3 * r['length_err'].max():6.2f} mm | arm mean "
                  f"{1e3 * r['arm_err'].mean():6.2f} max {1e3 * r['arm_err'].max():6.2f} mm "
                  f"{r['coords']}")
    if args.check:
        if not ASSET.exists() or ASSET.read_text() != text:
            print(f"{ASSET} is out of date: run python -m mjx_posture.build_model", file=sys.stderr)
            return 1
        return 0
    ASSET.parent.mkdir(parents=True, exist_ok=True)
    ASSET.write_text(text)
    print(f"wrote {ASSET}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
