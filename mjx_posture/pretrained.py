"""``python -m mjx_posture.pretrained``: the agents shipped in the package.

The documented command stays here; the code is :mod:`mjx_posture.eval.pretrained`.
"""

from mjx_posture.eval.pretrained import main

if __name__ == "__main__":
    raise SystemExit(main())
