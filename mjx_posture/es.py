"""``python -m mjx_posture.es``: evolution strategies on the linear-feedback controller.

The documented command stays here; the code is :mod:`mjx_posture.learn.es`.
"""

from mjx_posture.learn.es import main

if __name__ == "__main__":
    raise SystemExit(main())
