"""Import ``mujoco.mjx`` without its two "Failed to import warp" lines.

MJX prints them (to stdout, with ``print``) whenever the optional Warp backend is not
installed, which this package never uses. Only those two lines are dropped; anything
else the import prints goes through, and warnings (stderr) are untouched.
"""

from __future__ import annotations

import contextlib
import io
import sys

_DROP = ("Failed to import warp:", "Failed to import mujoco_warp:")

if "mujoco.mjx" not in sys.modules:
    _buf = io.StringIO()
    with contextlib.redirect_stdout(_buf):
        import mujoco.mjx  # noqa: F401
    for _line in _buf.getvalue().splitlines():
        if not _line.startswith(_DROP):
            print(_line)
