"""``python -m mjx_posture.ppo``: Brax's PPO as a peer learner (the brax extra).

The documented command stays here; the code is :mod:`mjx_posture.learn.ppo`.
"""

from mjx_posture.learn.ppo import main

if __name__ == "__main__":
    raise SystemExit(main())
