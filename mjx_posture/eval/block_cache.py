"""Finished evaluation blocks kept on disk, so that a killed evaluation resumes.

An evaluation at the paper's horizon runs for hours on a CPU and fills a GPU command, and
a killed one used to lose every test it had run. ``evaluate --out DIR`` now writes each
block's standing times and broken codes to ``DIR/.blocks/<key>.npz`` as the block
finishes (atomically: a killed write leaves no file), and removes the folder once
``results.json`` is written. ``evaluate --resume`` with the same ``--out`` reads a block
whose key is there instead of running it; without ``--resume`` the folder is cleared
first.

The key is a SHA-256 of what a block's numbers depend on that the evaluation is given:
the agent (its class, its config and every parameter and normaliser value), the env's
config, the horizon, the block size and device count, whether the seeds run batched,
the block's tests (scenarios, keys, padding), the device kind and the versions of
mjx_posture, JAX and MuJoCo. A code change without a version change is not in it:
resume only an evaluation of the same code.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np


def _feed(h, tree) -> None:
    """Everything of a pytree of arrays (its structure, dtypes, shapes and bytes) into ``h``."""
    import jax

    leaves, treedef = jax.tree_util.tree_flatten(tree)
    h.update(str(treedef).encode())
    for x in leaves:
        a = np.ascontiguousarray(np.asarray(x))
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())


class BlockCache:
    """A folder of finished blocks (see the module doc); ``hits`` counts blocks read back."""

    def __init__(self, folder: Path, resume: bool):
        self.folder, self.resume, self.hits = Path(folder), resume, 0
        if not resume and self.folder.exists():
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def context(self, agent, env, params, **settings) -> "hashlib._Hash":
        """The hash of one evaluator's calls, to be extended by each block's tests."""
        import jax
        import mujoco

        from mjx_posture import __version__

        h = hashlib.sha256()
        for part in (type(agent).__qualname__, repr(getattr(agent, "cfg", None)),
                     repr(getattr(agent, "net", None)), repr(env.config), repr(sorted(settings.items())),
                     jax.devices()[0].device_kind, __version__, jax.__version__, mujoco.__version__):
            h.update(part.encode() + b"\0")
        _feed(h, params)
        return h

    def get_or_run(self, context, block, run):
        """``run()``'s (standing, code) of ``block``, or the ones stored for it."""
        h = context.copy()
        _feed(h, block)
        path = self.folder / f"{h.hexdigest()[:40]}.npz"
        if self.resume and path.is_file():
            with np.load(path) as f:
                self.hits += 1
                return f["standing"], f["code"]
        standing, code = (np.asarray(x) for x in run())
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        np.savez(tmp, standing=standing, code=code)
        os.replace(tmp, path)
        return standing, code

    def finish(self) -> None:
        """The evaluation is written: its blocks are no longer needed."""
        shutil.rmtree(self.folder, ignore_errors=True)
