"""``python -m mjx_posture.apg``: short-horizon analytic policy gradients (SHAC) through
the differentiable simulator, on the paper's actor.

The documented command stays here; the code is :mod:`mjx_posture.learn.apg` (the learner) and :mod:`mjx_posture.learn.apg_cli`.
"""

from mjx_posture.learn.apg_cli import main

if __name__ == "__main__":
    raise SystemExit(main())
