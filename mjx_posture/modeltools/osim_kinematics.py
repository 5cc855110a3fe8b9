"""Exact OpenSim kinematics of ``gait14dof22musc`` in NumPy (float64), as a reference.

This re-implements, from the model facts in :mod:`mjx_posture.sim.model_facts`, what OpenSim
computes for body poses and muscle paths: CustomJoint rotations (body-fixed sequence) and
translations (in the parent frame), the knee's SimmSpline tibia translation, conditional
path points (present only while their coordinate is inside a range) and moving path
points (SimmSpline of the knee angle). It is what the MJCF generator fits its
approximations to (:mod:`.fit`), and what the tests compare the MuJoCo model against; the
validation (:mod:`.validate`) in turn checks the MJCF against OpenSim itself.

Frames and units are OpenSim's: X forward, Y up, Z right; metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from mjx_posture.sim import model_facts as F
# The names are model facts (the runtime reads them there); they stay reachable here too.
from mjx_posture.sim.model_facts import BODY_NAMES, COORDINATES, MUSCLE_NAMES, SIDES

DEFAULT_POSE = {c: 0.0 for c in COORDINATES} | {"pelvis_ty": F.DEFAULT_PELVIS_HEIGHT}


class SimmSpline:
    """OpenSim's ``SimmSpline``: the Forsythe-Malcolm-Moler cubic spline.

    End conditions match third derivatives to divided differences (not natural, not
    not-a-knot); outside the knots the spline continues linearly with its end slope.
    """

    def __init__(self, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        n = len(x)
        if n < 2:
            raise ValueError("SimmSpline needs at least 2 knots")
        b = np.zeros(n)
        c = np.zeros(n)
        d = np.zeros(n)
        if n == 2:
            b[:] = (y[1] - y[0]) / (x[1] - x[0])
        else:
            nm1 = n - 1
            d[0] = x[1] - x[0]
            c[1] = (y[1] - y[0]) / d[0]
            for i in range(1, nm1):
                d[i] = x[i + 1] - x[i]
                b[i] = 2.0 * (d[i - 1] + d[i])
                c[i + 1] = (y[i + 1] - y[i]) / d[i]
                c[i] = c[i + 1] - c[i]
            b[0] = -d[0]
            b[nm1] = -d[n - 2]
            c[0] = c[nm1] = 0.0
            if n > 3:
                c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
                c[nm1] = c[n - 2] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
                c[0] = c[0] * d[0] ** 2 / (x[3] - x[0])
                c[nm1] = -c[nm1] * d[n - 2] ** 2 / (x[nm1] - x[n - 4])
            for i in range(1, n):
                t = d[i - 1] / b[i - 1]
                b[i] -= t * d[i - 1]
                c[i] -= t * c[i - 1]
            c[nm1] /= b[nm1]
            for i in range(n - 2, -1, -1):
                c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
            b[nm1] = (y[nm1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[nm1])
            for i in range(nm1):
                b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
                d[i] = (c[i + 1] - c[i]) / d[i]
                c[i] = 3.0 * c[i]
            c[nm1] = 3.0 * c[nm1]
            d[nm1] = d[n - 2]
        self.x, self.y, self.b, self.c, self.d = x, y, b, c, d

    def __call__(self, q):
        return self._eval(np.asarray(q, float), 0)

    def deriv(self, q):
        return self._eval(np.asarray(q, float), 1)

    def _eval(self, q, order):
        x, y, b, c, d = self.x, self.y, self.b, self.c, self.d
        lo = q < x[0]
        hi = q > x[-1]
        i = np.clip(np.searchsorted(x, q, side="right") - 1, 0, len(x) - 2)
        dx = q - x[i]
        if order == 0:
            val = y[i] + dx * (b[i] + dx * (c[i] + dx * d[i]))
            val = np.where(lo, y[0] + (q - x[0]) * b[0], val)
            return np.where(hi, y[-1] + (q - x[-1]) * b[-1], val)
        val = b[i] + dx * (2.0 * c[i] + 3.0 * dx * d[i])
        return np.where(lo, b[0], np.where(hi, b[-1], val))


KNEE_X = SimmSpline(*F.KNEE_TX)
KNEE_Y = SimmSpline(*F.KNEE_TY)


def rot(axis, angle):
    """Rotation matrix about a unit axis (Rodrigues)."""
    axis = np.asarray(axis, float)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def mirror(v, side):
    v = np.array(v, float)
    if side == "l":
        v[2] = -v[2]
    return v


def _side_body(body, side):
    return body if body in ("pelvis", "torso", "head") else f"{body}_{side}"


@dataclass
class Pose:
    """Body frames in ground: ``R[name]`` (3x3, body to ground) and ``p[name]`` (origin)."""

    R: dict
    p: dict

    def point(self, body, loc):
        return self.p[body] + self.R[body] @ np.asarray(loc, float)


def forward_kinematics(q: Mapping[str, float]) -> Pose:
    """Body poses in ground for OpenSim coordinate values ``q`` (missing ones are 0)."""
    g = lambda name: float(q.get(name, 0.0))  # noqa: E731
    R, p = {}, {}
    R["pelvis"] = (rot([0, 0, 1], g("pelvis_tilt")) @ rot([1, 0, 0], g("pelvis_list"))
                   @ rot([0, 1, 0], g("pelvis_rotation")))
    p["pelvis"] = np.array([g("pelvis_tx"), g("pelvis_ty"), g("pelvis_tz")])
    for s in SIDES:
        sign = 1.0 if s == "r" else -1.0
        hip = np.asarray(F.JOINTS["femur_r"][2]) * [1, 1, sign]
        R[f"femur_{s}"] = (R["pelvis"] @ rot([0, 0, 1], g(f"hip_flexion_{s}"))
                           @ rot([sign, 0, 0], g(f"hip_adduction_{s}")))
        p[f"femur_{s}"] = p["pelvis"] + R["pelvis"] @ hip
        qk = g(f"knee_angle_{s}")
        R[f"tibia_{s}"] = R[f"femur_{s}"] @ rot([0, 0, 1], qk)
        p[f"tibia_{s}"] = p[f"femur_{s}"] + R[f"femur_{s}"] @ np.array([KNEE_X(qk), KNEE_Y(qk), 0.0])
        R[f"talus_{s}"] = R[f"tibia_{s}"] @ rot([0, 0, 1], g(f"ankle_angle_{s}"))
        p[f"talus_{s}"] = p[f"tibia_{s}"] + R[f"tibia_{s}"] @ mirror(F.JOINTS["talus_r"][2], s)
        for child, parent in (("calcn", "talus"), ("toes", "calcn")):
            R[f"{child}_{s}"] = R[f"{parent}_{s}"]
            p[f"{child}_{s}"] = (p[f"{parent}_{s}"]
                                 + R[f"{parent}_{s}"] @ mirror(F.JOINTS[f"{child}_r"][2], s))
    R["torso"] = R["pelvis"] @ rot([0, 0, 1], F.LUMBAR_EXTENSION)
    p["torso"] = p["pelvis"] + R["pelvis"] @ np.asarray(F.JOINTS["torso"][2])
    R["head"] = R["torso"]
    p["head"] = p["torso"] + R["torso"] @ np.asarray(F.JOINTS["head"][2])
    return Pose(R, p)


def path_points(muscle: str, q: Mapping[str, float], pose: Pose | None = None,
                active_q: Mapping[str, float] | None = None):
    """Active path points of ``muscle`` (e.g. ``"gastroc_r"``) in ground, in path order.

    ``active_q`` (default ``q``) decides which conditional points are active: passing the
    unperturbed pose while differentiating gives one-sided moment arms at a switch.
    """
    pose = pose or forward_kinematics(q)
    active_q = q if active_q is None else active_q
    base, s = muscle[:-2], muscle[-1]
    pts = []
    for pt in F.PATHS[base]:
        kind, body, loc = pt[0], _side_body(pt[1], s), mirror(pt[2], s)
        if kind == "C":
            lo, hi = pt[4]
            if not lo <= float(active_q.get(f"{pt[3]}_{s}", 0.0)) <= hi:
                continue
        elif kind == "M":
            qc = float(q.get(f"{pt[3]}_{s}", 0.0))
            loc = np.array([SimmSpline(*pt[4])(qc), SimmSpline(*pt[5])(qc), loc[2]])
        pts.append(pose.point(body, loc))
    return np.array(pts)


def mtu_length(muscle: str, q: Mapping[str, float], pose: Pose | None = None,
               active_q: Mapping[str, float] | None = None) -> float:
    pts = path_points(muscle, q, pose, active_q)
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def mtu_lengths(q: Mapping[str, float], active_q: Mapping[str, float] | None = None) -> np.ndarray:
    """All 22 MTU lengths (OpenSim muscle order) at pose ``q``."""
    pose = forward_kinematics(q)
    return np.array([mtu_length(m, q, pose, active_q) for m in MUSCLE_NAMES])


def moment_arms(q: Mapping[str, float], coords=COORDINATES[6:], h: float = 1e-6) -> np.ndarray:
    """Moment arms r = -dL/dq (22 x len(coords)), by central differences.

    Conditional points keep the activity they have at ``q``, so at a switching angle
    this is the derivative of the path that is active there (one-sided), not a spike.
    """
    out = np.zeros((len(MUSCLE_NAMES), len(coords)))
    for j, c in enumerate(coords):
        qp = dict(q)
        qm = dict(q)
        qp[c] = q.get(c, 0.0) + h
        qm[c] = q.get(c, 0.0) - h
        out[:, j] = -(mtu_lengths(qp, q) - mtu_lengths(qm, q)) / (2 * h)
    return out


def com(q: Mapping[str, float]) -> np.ndarray:
    """Whole-body centre of mass in ground."""
    pose = forward_kinematics(q)
    tot, acc = 0.0, np.zeros(3)
    for name in BODY_NAMES:
        key = name if name in F.BODIES else name[:-2] + "_r"
        mass, c, _ = F.BODIES[key]
        side = name[-1] if name.endswith(("_r", "_l")) else "r"
        acc += mass * pose.point(name, mirror(c, side))
        tot += mass
    return acc / tot
