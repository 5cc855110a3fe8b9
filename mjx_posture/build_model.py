"""``python -m mjx_posture.build_model``: regenerate (or ``--check``) the MJCF.

A compatibility entry point: the command is documented (README) and written into the
generated MJCF's header, so it stays. The generator is
:mod:`mjx_posture.modeltools.build_model` (``fit`` and ``mjcf`` beside it).
"""

from mjx_posture.modeltools.build_model import main

if __name__ == "__main__":
    raise SystemExit(main())
