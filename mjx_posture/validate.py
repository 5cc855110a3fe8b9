"""``python -m mjx_posture.validate``: validate the MJX model against the real OpenSim.

A compatibility entry point: the command is documented (README, BENCHMARKS.md) and
written into ``docs/model_validation.md``, so it stays. The tool is
:mod:`mjx_posture.modeltools.validate` (checks and report beside it).
"""

from mjx_posture.modeltools.validate import main

if __name__ == "__main__":
    main()
