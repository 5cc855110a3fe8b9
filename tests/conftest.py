"""Shared, session-scoped compiled functions: JIT compiles dominate the suite's time."""

from __future__ import annotations

import os

# Four host devices for the sharding tests, set the way the commands set theirs, with
# XLA's pool widened to match (devices.setup_host_devices says why): before JAX starts.
from mjx_posture.devices import setup_host_devices

setup_host_devices(4)
if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest -n: the workers share the one GPU where there is one, so none of them may
    # take 75 % of its memory up front.
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

from mjx_posture import make_env  # noqa: E402

# Identical computations compiled by separate objects (a resumed Trainer, a CLI call in
# the same process) load from this cache instead of compiling again.
jax.config.update("jax_compilation_cache_dir", tempfile.mkdtemp(prefix="mjx_posture_xla_"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)

# A tiny posture-task training run shared by the trainer, evaluation, plotting and
# rendering tests.
SMOKE_OVERRIDES = ["stages.0.episodes=16", "stages.1.episodes=8", "num_envs=4",
                   "chunk_steps=20", "ddpg.buffer_size=2000", "ddpg.warmup_steps=40",
                   "env.time_limit=3.0"]

BATCH = 32  # envs in the shared batched rollout
HORIZON = 300  # control steps (3 s): the longest shared batched rollout
CHUNK = 100  # control steps per compiled call of the shared batched rollout


# Process-wide JAX options that entry points set (``train.main`` -> ``setup_jax``: the
# matmul precision and the compilation cache). The precision is part of every jit cache
# key: leaked out of a CLI test, it made every later test compile its shared functions
# again.
_JAX_OPTIONS = ("jax_default_matmul_precision", "jax_compilation_cache_dir",
                "jax_persistent_cache_min_compile_time_secs")


@pytest.fixture(autouse=True)
def _restore_jax_options():
    before = {k: getattr(jax.config, k) for k in _JAX_OPTIONS}
    yield
    for k, v in before.items():
        if getattr(jax.config, k) != v:
            jax.config.update(k, v)


def gpu_available() -> bool:
    return any(d.platform == "gpu" for d in jax.devices())


# Under pytest-xdist (the README's ``-n 2 --dist loadgroup``) each worker is its own
# process with its own session fixtures, so files that share an expensive one run on one
# worker: the smoke run (its training chunk, ~95 s) and the single-env step.
SHARED_FIXTURE_GROUPS = {"test_evaluate": "smoke_run", "test_train_posture": "smoke_run",
                         "test_env": "step1", "test_physics": "step1", "test_stability": "step1"}
# Seconds per group in one process on a 2-core machine like CI's (pytest --durations,
# 2026-12-18; test_ppo only with the brax extra; step1 and test_controllers estimated
# with the estimator tests of 2026-12-21). Handed out longest first, the two
# workers' test times came out 883 s and 882 s; a group not listed goes last.
GROUP_SECONDS = {"test_learning": 365, "smoke_run": 238, "test_ppo": 231, "step1": 170,
                 "test_apg": 73, "test_sharding": 58, "test_controllers": 80, "test_sweep": 47,
                 "test_nstep": 43, "test_actor_es": 39, "test_imitation": 33, "test_model": 25,
                 "test_kinematics": 24, "test_muscle": 11}


def _group(item) -> str:
    stem = Path(str(item.fspath)).stem
    return SHARED_FIXTURE_GROUPS.get(stem, stem)


def pytest_collection_modifyitems(config, items):
    for item in items:  # module- and session-scoped fixtures stay on one worker
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    # Stable: within a group, the collection's order (module fixtures are built once).
    items.sort(key=lambda item: -GROUP_SECONDS.get(_group(item), 0))
    if gpu_available():
        return
    skip = pytest.mark.skip(reason="needs a GPU")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def env():
    """The default environment (Hunt-Crossley contact, elastic tendons, 10 substeps)."""
    return make_env()


def strong(x):
    """``x`` as an array that is not weakly typed. ``jnp.full(22, 0.05)`` (a Python float
    fill) is weakly typed and ``jnp.zeros(22)`` is not: to ``jit`` they are two argument
    types, and the second one compiles the whole physics step again (same values)."""
    x = jnp.asarray(x)
    return jnp.asarray(x, x.dtype)


@pytest.fixture(scope="session")
def step1(env):
    """``env.step`` (already jitted) for one env, compiled once for the tests that step
    single states: actions of any weak type hit the same compiled step."""
    return lambda state, action: env.step(state, strong(action))


@pytest.fixture(scope="session")
def batched(env):
    """(reset_with, rollout) for BATCH envs, the rollout compiled once for CHUNK steps.

    ``rollout(states, actions)`` with actions (T, BATCH, 22), T a multiple of CHUNK,
    returns the final states and per-step records (obs, reward, done, metrics, qpos,
    info flags), each (T, BATCH, ...).
    """
    reset_with = jax.jit(jax.vmap(env.reset_with))
    step = jax.vmap(env.step)

    @jax.jit
    def chunk(states, actions):
        def body(s, a):
            s = step(s, a)
            rec = dict(obs=s.obs, reward=s.reward, done=s.done, metrics=s.metrics,
                       qpos=s.data.qpos, terminated=s.info["terminated"],
                       truncated=s.info["truncated"], nonfinite=s.info["nonfinite"])
            return s, rec

        return jax.lax.scan(body, states, actions)

    def rollout(states, actions):
        assert actions.shape[0] % CHUNK == 0, actions.shape
        actions = strong(actions)  # jnp.full(..., 0.05) or jnp.zeros(...): one compile
        recs = []
        for i in range(0, actions.shape[0], CHUNK):
            states, rec = chunk(states, actions[i:i + CHUNK])
            recs.append(rec)
        return states, jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *recs)

    return reset_with, rollout


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """(run directory, config) of an uninterrupted tiny run of configs/smoke.yaml."""
    from mjx_posture import config as C
    from mjx_posture.train import Trainer

    cfg = C.load(Path(__file__).parent.parent / "configs" / "smoke.yaml", SMOKE_OVERRIDES)
    out = tmp_path_factory.mktemp("smoke_run")
    trainer = Trainer(cfg, out, progress=False, devices=1)
    trainer.run(checkpoint_every=10)
    SMOKE_COMPILED["chunk"] = trainer._compiled
    return out, cfg


# The smoke run's compiled training chunk, for tests that run more Trainers of the same
# config: the same program, which tracing and lowering again would only cost time.
SMOKE_COMPILED = {}
