"""Generate ``assets/gait14dof22musc.xml`` from the OpenSim model facts.

Run ``python -m mjx_posture.build_model`` to regenerate the MJCF, ``--check`` to verify
that the committed file is what this generator writes (the tests do this), ``--report``
to print the path-approximation errors. The check compares the text exactly and every
number to within :data:`CHECK_TOL`: the fitted path points come out of a SciPy
least-squares fit, whose last digits move with the SciPy and NumPy versions (by ~1e-5 m
between SciPy releases), far below what matters for a moment arm.

The generator reads :mod:`mjx_posture.sim.model_facts`: what MuJoCo can express is written
exactly by :mod:`.mjcf`; the knee and the conditional and moving path points, which it
cannot, are fitted to OpenSim's kinematics (:mod:`.osim_kinematics`) by :mod:`.fit`.
"""

from __future__ import annotations

import argparse
import re
import sys

from mjx_posture.modeltools.fit import fit_report
from mjx_posture.modeltools.mjcf import ASSET, write_mjcf

CHECK_TOL = 1e-4  # absolute (m, rad, ...) plus relative: 0.1 mm on a site position
_NUMBER = re.compile(r"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def differences(old: str, new: str, tol: float = CHECK_TOL) -> str | None:
    """None if ``new`` is ``old`` up to numbers within ``tol``; else what differs first."""
    if _NUMBER.split(old) != _NUMBER.split(new):
        a, b = old.splitlines(), new.splitlines()
        i = next((i for i, (x, y) in enumerate(zip(a, b)) if _NUMBER.split(x) != _NUMBER.split(y)),
                 min(len(a), len(b)))
        return f"line {i + 1} differs beyond its numbers"
    for x, y in zip(_NUMBER.findall(old), _NUMBER.findall(new)):
        if abs(float(x) - float(y)) > tol * (1.0 + abs(float(y))):
            return f"{x} is now {y} (tolerance {tol:g})"
    return None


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
        why = differences(ASSET.read_text(), text) if ASSET.exists() else "it does not exist"
        if why:
            print(f"{ASSET} is out of date ({why}): run python -m mjx_posture.build_model", file=sys.stderr)
            return 1
        return 0
    ASSET.parent.mkdir(parents=True, exist_ok=True)
    ASSET.write_text(text)
    print(f"wrote {ASSET}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
