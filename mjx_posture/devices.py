"""Devices: host-device setup for CPUs, the persistent compilation cache, and the one
1-D mesh (axis ``"dev"``) every sharded computation here uses (training, evaluation, the
benchmarks).

On a CPU, ``--devices N`` (N > 1) must split the host into N XLA devices before JAX
initialises (:func:`setup_host_devices`); entry points call it first thing.
"""

from __future__ import annotations

import os

import numpy as np

AXIS = "dev"


def setup_host_devices(n: int | None) -> None:
    """Let ``--devices N`` work on a CPU: expose N host devices to XLA (each then runs on
    its own thread), and give XLA's intra-op thread pool N threads more than the cores
    (``NPROC``, which XLA's CPU client reads for the pool's size). Must run before JAX
    initialises; an explicit setting of either wins.

    Why the pool grows: jaxlib's batched LAPACK kernels (the step matrix's Cholesky on a
    CPU, the fitted pose's solve) run on a pool thread and fan their batch out into that
    same pool, blocking until it is done. With one device the other threads take the
    work. With N devices each may block one thread at once, and on the 2-core CPU (a
    2-thread pool) two devices blocked both: the run stalled for good, every thread idle
    (native stacks: ``jax::ParallelBatchMap`` in ``lapack_strsm_ffi`` on both
    ``tf_XLAEigen`` threads; 2026-12-24). With N threads more, the cores' worth stay free
    while each device blocks one (a device's solves run one after another).
    """
    if not n or n <= 1:
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()
    os.environ.setdefault("NPROC", str(host_cores() + n))


def host_cores() -> int:
    """The cores this process may run on: what XLA sizes its pool by when NPROC is unset."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def enable_compile_cache() -> None:
    """Keep compiled programs on disk (``$MJX_POSTURE_CACHE/xla``, default
    ``~/.cache/mjx_posture/xla``), so that a second process with the same program skips
    its compile: on a GPU the training chunk and the evaluation's rollout take a minute or
    more each, which a short command would otherwise pay again at every call."""
    from pathlib import Path

    import jax

    cache = Path(os.environ.get("MJX_POSTURE_CACHE", Path.home() / ".cache" / "mjx_posture")) / "xla"
    cache.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def mesh(devices: int, **split: int):
    """A 1-D mesh over the first ``devices`` devices, or None for one device.

    ``split`` names the sizes that are cut along the mesh (e.g. ``num_envs=4096``); one
    that ``devices`` does not divide is an error naming it.
    """
    import jax
    from jax.sharding import Mesh

    have = len(jax.devices())
    if not 1 <= devices <= have:
        raise ValueError(f"--devices {devices}: {have} device(s) available "
                         f"({jax.devices()[0].platform})")
    bad = [f"{name} {size}" if name.startswith("--") else f"{name} = {size}"
           for name, size in split.items() if size % devices]
    if bad:
        raise ValueError(f"--devices {devices}: {' and '.join(bad)} cannot be split evenly "
                         f"over {devices} devices; use a multiple of {devices}")
    if devices == 1:
        return None
    return Mesh(np.array(jax.devices()[:devices]), (AXIS,))


def default_count(**split: int) -> int:
    """Accelerators: as many local ones as divide every size in ``split``. CPUs: 1.

    CPU "devices" are opt-in (``--devices``): they split the host's cores, which pays
    only with batches large enough for every device (BENCHMARKS.md).
    """
    import jax

    local = jax.local_devices()
    if local[0].platform == "cpu":
        return 1
    return max(d for d in range(1, len(local) + 1) if all(s % d == 0 for s in split.values()))
