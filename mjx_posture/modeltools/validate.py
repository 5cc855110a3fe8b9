"""Validate the MJX model against the real OpenSim and write ``docs/model_validation.md``.

    python -m mjx_posture.validate [--osim PATH] [--out docs/model_validation.md]

Needs the ``validate`` extra (``pip install -e '.[validate]'``: PyPI ``opensim`` and
matplotlib). Without ``--osim`` the published model file is taken from the osim-rl
source distribution on PyPI (cached under ``--cache``). Compares, on the same model:

1. mass and centre of mass;
2. MTU lengths and moment arms of all 22 muscles over random poses;
3. the Thelen muscle itself (equilibrium fibre lengths, fibre velocities at random
   states);
4. forward dynamics from the same start under constant excitation patterns (passive,
   low, co-contraction, extensors, a 4 cm drop): pelvis height, joint angles, ground
   reaction forces, muscle forces; for the default physics and for variants (physics
   substeps, rigid tendons, MuJoCo's own contacts);
5. simulation speed of both.

``--calibrate-mujoco-contact`` instead fits MuJoCo's soft-contact parameters (used by
``contact: mujoco``) to OpenSim's drop trajectories and prints them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjx_posture.modeltools.check_dynamics import calibrate_mujoco_contact, check_dynamics
from mjx_posture.modeltools.check_static import check_kinematics, check_mass, check_muscle
from mjx_posture.modeltools.report import Report, write_differences, write_header


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--osim", type=Path, help="path to gait14dof22musc_20170320.osim")
    ap.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "mjx_posture")
    ap.add_argument("--out", type=Path, default=Path("docs/model_validation.md"))
    ap.add_argument("--poses", type=int, default=200, help="random poses for the path check")
    ap.add_argument("--steps", type=int, default=150, help="0.01 s steps per simulation")
    ap.add_argument("--calibrate-mujoco-contact", action="store_true")
    args = ap.parse_args(argv)
    from mjx_posture.modeltools.opensim_ref import OsimModel, fetch_osim

    osim_path = args.osim or fetch_osim(args.cache)
    if not Path(osim_path).is_file():
        raise SystemExit(f"--osim {osim_path}: no such file")
    om = OsimModel(osim_path)
    if args.calibrate_mujoco_contact:
        calibrate_mujoco_contact(om)
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjx_posture.sim import model as modelmod

    args.out.parent.mkdir(parents=True, exist_ok=True)
    rep = Report(args.out)
    write_header(rep, osim_path)
    mj = modelmod.load_mj_model()
    check_mass(rep, om, mj)
    check_kinematics(rep, om, mj, args.poses, plt)
    check_muscle(rep, om)
    variants = {"MJX default (Hunt-Crossley, 1 ms)": {},
                "2 ms (5 substeps)": dict(substeps=5),
                "0.5 ms (20 substeps)": dict(substeps=20),
                "rigid tendons": dict(tendon="rigid"),
                "MuJoCo contacts": dict(contact="mujoco")}
    _, _, speeds = check_dynamics(rep, om, args.steps, variants, plt)
    write_differences(rep, speeds)
    rep.save()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
