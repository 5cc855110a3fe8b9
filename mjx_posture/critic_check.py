"""``python -m mjx_posture.critic_check``: does the critic's action gradient point uphill?

The documented command stays here; the code is :mod:`mjx_posture.learn.critic_check`.
"""

from mjx_posture.learn.critic_check import main

if __name__ == "__main__":
    raise SystemExit(main())
