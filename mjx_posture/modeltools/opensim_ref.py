"""Reference simulations with the real OpenSim (PyPI ``opensim``), as osim-rl runs them.

Used only by the validation (:mod:`.validate`, the ``validate`` extra); ``opensim`` is
imported lazily so the package works without it. The model file is the published
``gait14dof22musc_20170320.osim``: pass ``--osim PATH`` or let :func:`fetch_osim` take it
from the osim-rl source distribution on PyPI (it is never committed here).
"""

from __future__ import annotations

import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from mjx_posture.sim.model_facts import COORDINATES, MUSCLE_NAMES

OSIM_MEMBER = "osim/models/gait14dof22musc_20170320.osim"
OSIM_RL_VERSION = "3.0.11"


def fetch_osim(cache_dir: str | Path) -> Path:
    """Download osim-rl's sdist with pip and extract the model file (cached)."""
    cache_dir = Path(cache_dir)
    target = cache_dir / "gait14dof22musc_20170320.osim"
    if target.is_file():
        return target
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", ":all:",
               f"osim-rl=={OSIM_RL_VERSION}", "-d", tmp]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError("could not download the osim-rl sdist to get the model file; "
                               "pass --osim PATH to gait14dof22musc_20170320.osim.\n"
                               + res.stderr[-2000:])
        sdist = next(Path(tmp).glob("osim-rl-*.tar.gz"))
        with tarfile.open(sdist) as tf:
            member = next(m for m in tf.getmembers() if m.name.endswith(OSIM_MEMBER))
            target.write_bytes(tf.extractfile(member).read())
    return target


def _osim():
    try:
        import opensim
    except ImportError as e:  # pragma: no cover - depends on the optional extra
        raise ImportError("the validation needs OpenSim: pip install 'mjx_posture[validate]'") from e
    opensim.Logger.setLevelString("error")
    return opensim


class OsimModel:
    """The OpenSim model: kinematics queries, and forward simulations stepped like
    osim-rl (0.01 s steps, excitations held constant, integrator accuracy 5e-5)."""

    def __init__(self, path: str | Path, accuracy: float = 5e-5):
        self.osim = _osim()
        self.path = str(path)
        self.accuracy = accuracy
        self.model = self.osim.Model(self.path)
        self.muscles = self.model.getMuscles()
        self.state = self.model.initSystem()
        names = [self.muscles.get(i).getName() for i in range(self.muscles.getSize())]
        if tuple(names) != MUSCLE_NAMES:
            raise ValueError(f"unexpected muscle order in {path}: {names}")

    def _controlled_model(self, u):
        # PrescribedController copies its functions, so each excitation pattern gets a
        # freshly built model (cheap next to the simulation itself).
        osim = self.osim
        model = osim.Model(self.path)
        brain = osim.PrescribedController()
        muscles = model.getMuscles()
        for i in range(muscles.getSize()):
            brain.addActuator(muscles.get(i))
            brain.prescribeControlForActuator(muscles.get(i).getName(), osim.Constant(float(u[i])))
        model.addController(brain)
        model.initSystem()
        return model

    # ------------------------------------------------------------------ kinematics
    def set_pose(self, q: dict):
        cs = self.model.getCoordinateSet()
        for c in COORDINATES:
            cs.get(c).setValue(self.state, float(q.get(c, 0.0)), False)
        self.model.realizePosition(self.state)

    def mtu_lengths(self):
        return np.array([self.muscles.get(i).getLength(self.state) for i in range(22)])

    def moment_arms(self, coords):
        cs = self.model.getCoordinateSet()
        out = np.zeros((22, len(coords)))
        for j, c in enumerate(coords):
            coord = cs.get(c)
            for i in range(22):
                out[i, j] = self.muscles.get(i).computeMomentArm(self.state, coord)
        return out

    def mass_and_com(self):
        s = self.model.initSystem()
        self.model.realizePosition(s)
        c = self.model.calcMassCenterPosition(s)
        return self.model.getTotalMass(s), np.array([c.get(0), c.get(1), c.get(2)])

    # -------------------------------------------------------------------- dynamics
    def simulate(self, excitation, pelvis_ty: float = 0.94, steps: int = 100,
                 dt: float = 0.01) -> dict:
        """Forward simulation from the default pose, excitations held constant.

        Returns per-step arrays (after each step): time, coordinates (14), vertical GRF
        on each foot (N, upward), tendon forces, activations, fibre lengths.
        """
        osim = self.osim
        u = np.broadcast_to(np.asarray(excitation, float), (22,))
        model = self._controlled_model(u)
        muscles = model.getMuscles()
        s = model.initializeState()
        model.getCoordinateSet().get("pelvis_ty").setValue(s, pelvis_ty, False)
        model.equilibrateMuscles(s)
        mgr = osim.Manager(model)
        mgr.setIntegratorAccuracy(self.accuracy)
        mgr.initialize(s)
        feet = [osim.HuntCrossleyForce.safeDownCast(model.getForceSet().get(n))
                for n in ("foot_r", "foot_l")]
        cs = model.getCoordinateSet()
        rec = {k: [] for k in ("time", "q", "grf", "force", "activation", "fibre")}
        t0 = time.perf_counter()
        for k in range(steps):
            s = mgr.integrate(dt * (k + 1))
            model.realizeDynamics(s)
            rec["time"].append(s.getTime())
            rec["q"].append([cs.get(c).getValue(s) for c in COORDINATES])
            # OpenSim records the force on the ground; the foot feels its negative.
            rec["grf"].append([-f.getRecordValues(s).get(1) for f in feet])
            rec["force"].append([muscles.get(i).getTendonForce(s) for i in range(22)])
            rec["activation"].append([muscles.get(i).getActivation(s) for i in range(22)])
            rec["fibre"].append([muscles.get(i).getFiberLength(s) for i in range(22)])
        out = {k: np.asarray(v) for k, v in rec.items()}
        out["wall_s"] = time.perf_counter() - t0
        return out
