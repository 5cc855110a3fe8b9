"""Generate ``assets/gait14dof22musc.xml`` from the OpenSim model facts.

Run ``python -m mjx_posture.build_model`` to regenerate the MJCF, ``--check`` to verify
that the committed file is what this generator writes (the tests do this), ``--report``
to print the path-approximation errors.

The generator reads :mod:`mjx_posture.sim.model_facts`: what MuJoCo can express is written
exactly by :mod:`.mjcf`; the knee and the conditional and moving path points, which it
cannot, are fitted to OpenSim's kinematics (:mod:`.osim_kinematics`) by :mod:`.fit`.
"""

from __future__ import annotations

import argparse
import sys

from mjx_posture.modeltools.fit import fit_report
from mjx_posture.modeltools.mjcf import ASSET, write_mjcf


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
