"""``python -m mjx_posture.evaluate``: the paper's standing tests on trained agents.

The documented command stays here; the code is :mod:`mjx_posture.eval.evaluate`.
"""

from mjx_posture.eval.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
