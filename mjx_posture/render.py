"""``python -m mjx_posture.render``: an episode as a video.

The documented command stays here; the code is :mod:`mjx_posture.eval.render`.
"""

from mjx_posture.eval.render import main

if __name__ == "__main__":
    raise SystemExit(main())
