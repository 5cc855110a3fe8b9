"""``python -m mjx_posture.imitation``: DAgger imitation of a controller by the modular actor.

The documented command stays here; the code is :mod:`mjx_posture.learn.imitation`.
"""

from mjx_posture.learn.imitation import main

if __name__ == "__main__":
    raise SystemExit(main())
