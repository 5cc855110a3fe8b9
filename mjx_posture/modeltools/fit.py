"""Fit what MuJoCo cannot express exactly: the knee and the special path points.

Errors are measured by :func:`fit_report` and reported in ``docs/model_validation.md``.

* **Knee.** OpenSim translates the tibia along SimmSplines of the knee angle. We use one
  hinge whose axis passes through a fixed point of the femur frame, fitted by weighted
  least squares to the spline motion over the knee's range (weight 1 for knee angles
  above -1.2 rad, 0.3 below); the tibia origin is exact at full extension.
* **Conditional path points** (hamstrings, iliopsoas, gastroc: active near standing;
  rect_fem, vasti: active only beyond ~80 deg of knee flexion) and **moving path points**
  (the rect_fem and vasti insertions, which slide with the knee angle). Each is replaced
  by a fixed site, or dropped, whichever best reproduces OpenSim's MTU length and moment
  arms over sampled poses; fixed-site locations are fitted by least squares. The
  resulting choice per point is written into the MJCF as a comment (:mod:`.mjcf`).

Everything here is in OpenSim's frame, against :mod:`.osim_kinematics`.
"""

from __future__ import annotations

import functools

import numpy as np

from mjx_posture.sim import model_facts as F
from mjx_posture.modeltools import osim_kinematics as K

LEG_COORDS = ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle")
# Pose ranges used to fit and to measure the path approximations: the physiological
# ranges that the CoordinateLimitForces allow (model_facts.LIMITS), in radians.
FIT_RANGES = {c: np.deg2rad(F.LIMITS[c]) for c in LEG_COORDS}
# Standing neighbourhood, sampled as densely as the full range.
STANDING_RANGES = {"hip_flexion": (-0.3, 0.6), "hip_adduction": (-0.2, 0.2),
                   "knee_angle": (-0.8, 0.0), "ankle_angle": (-0.4, 0.3)}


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


class Poses(list):
    """A list of (kinematics, hinge kinematics) poses that stacks each body's rotations
    and positions once: the fit evaluates paths thousands of times on the same poses
    (the MJCF check in the tests spent ~90 % of its time re-stacking them)."""

    def __init__(self, items):
        super().__init__(items)
        self._stacked = {}

    def stacked(self, body):
        """(R (N, 3, 3), t (N, 3)) of ``body``."""
        if body not in self._stacked:
            self._stacked[body] = (np.stack([p[1].R[body] for p in self]),
                                   np.stack([p[1].p[body] for p in self]))
        return self._stacked[body]


class PathData:
    """Body poses at sampled poses (and at +-h per coordinate, for moment arms)."""

    H = 1e-5

    def __init__(self, poses):
        self.poses = poses
        self.base = Poses((K.forward_kinematics(q), hinge_kinematics(q)) for q in poses)
        self.shift = {}
        for c in LEG_COORDS:
            for sgn in (1, -1):
                qs = [q | {f"{c}_r": q[f"{c}_r"] + sgn * self.H} for q in poses]
                self.shift[c, sgn] = Poses((K.forward_kinematics(q), hinge_kinematics(q)) for q in qs)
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


def site_path_lengths(points, sets: Poses):
    """MTU length through fixed sites [(body, loc_os)] for a list of hinge poses."""
    acc = 0.0
    prev = None
    for body, loc in points:
        R, t = sets.stacked(body)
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
