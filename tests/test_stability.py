"""Physics that never breaks: reproducer states, broken-state termination, a short stress.

The fixtures in ``tests/fixtures`` are states a few control steps before a blow-up seen
with the explicit-Euler step of earlier versions (found by ``benchmarks/stress.py``'s
regimes on the 2-core CPU), each with the excitation pattern it was under:

* ``incline_contact_ringing``: a heel loaded 5 cm deep on a 9 deg slope; the regularised
  friction rang at the step period (ankle speed +-45 rad/s and growing);
* ``rigid_tendon_ringing``: ``tendon: rigid`` at high soleus activation; its
  force-velocity damping rang at the step period (tension swinging 14 kN / -3 kN);
* ``pelvis_list_singularity``: a body rolled 84 deg sideways with its pelvis still
  above 0.6 m, next to the pelvis rotations' coordinate singularity (NaN within 9 steps).

Each ringing fixture stores a reference trajectory computed at 0.125 ms (80 substeps).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture import make_env
from mjx_posture.sim import physics
from mjx_posture.sim.env import IMPLAUSIBLE, Scenario

FIXTURES = Path(__file__).parent / "fixtures"


def load_fixture(env, name):
    f = np.load(FIXTURES / f"{name}.npz")
    assert str(f["tendon"]) == env.config.tendon
    sc = Scenario.make(float(f["drop_height"]), float(f["incline_forward"]),
                       float(f["incline_lateral"]), time_limit=100.0)
    s = env.reset_with(jax.random.PRNGKey(0), sc)
    s = s.replace(data=s.data.replace(qpos=jnp.asarray(f["qpos"]), qvel=jnp.asarray(f["qvel"])),
                  muscle=physics.MuscleState(jnp.asarray(f["activation"]),
                                             jnp.asarray(f["fibre_length"])))
    return s, jnp.asarray(f["excitation"]), f


@pytest.fixture(scope="module")
def rigid_env():
    return make_env(tendon="rigid")


@pytest.mark.parametrize("name", ["incline_contact_ringing", "rigid_tendon_ringing"])
def test_stiff_states_follow_a_fine_step_reference(env, step1, rigid_env, name):
    """From each reproducer, 30 control steps at 1 ms stay on the 0.125 ms trajectory
    (explicit Euler rang to 34 and 58 rad/s here)."""
    e, step = (rigid_env, jax.jit(rigid_env.step)) if name.startswith("rigid") else (env, step1)
    s, u, f = load_fixture(e, name)
    qvel, qpos = [], []
    for _ in range(30):
        s = step(s, u)
        qvel.append(np.asarray(s.data.qvel))
        qpos.append(np.asarray(s.data.qpos))
        assert float(s.done) == 0.0
    qvel, qpos = np.stack(qvel), np.stack(qpos)
    assert np.abs(qvel).max() < 10.0
    # First-order agreement: within 1 cm / 0.6 deg, and 2.5 rad/s for a few steps at a
    # stick-slip event of the friction (0.2 rad/s elsewhere), whose timing moves with
    # roundoff (the Cholesky's summation order shifts it: 1.5 or 2.2 rad/s); the ringing
    # was +-30 rad/s.
    np.testing.assert_allclose(qpos, f["ref_qpos"], atol=1e-2)
    np.testing.assert_allclose(qvel, f["ref_qvel"], atol=2.5)
    np.testing.assert_allclose(qvel[:6], f["ref_qvel"][:6], atol=0.2)
    np.testing.assert_allclose(qvel[-10:], f["ref_qvel"][-10:], atol=0.2)
    np.testing.assert_allclose(np.abs(qvel).max(1), np.abs(f["ref_qvel"]).max(1), atol=0.5)
    assert float(s.info["nonfinite"]) == 0.0 and float(s.info["implausible"]) == 0.0


def test_pelvis_near_the_coordinate_singularity_is_a_fall(env, step1):
    s, u, _ = load_fixture(env, "pelvis_list_singularity")
    s = step1(s, u)
    assert float(s.metrics["pelvis_height"]) > env.config.termination_height
    assert np.rad2deg(float(s.metrics["pelvis_roll"])) > env.config.termination_roll_deg
    assert float(s.metrics["pelvis_roll"]) == pytest.approx(abs(float(s.data.qpos[4])), abs=1e-4)
    assert float(s.done) == 1.0 and float(s.info["terminated"]) == 1.0
    assert float(s.info["nonfinite"]) == 0.0 and float(s.info["implausible"]) == 0.0


def test_a_nonfinite_state_ends_the_episode(env, step1):
    s = env.reset(jax.random.PRNGKey(3))
    s = s.replace(data=s.data.replace(qvel=s.data.qvel.at[9].set(jnp.nan)))
    s = step1(s, jnp.full(22, 0.05))
    assert float(s.done) == 1.0 and float(s.info["terminated"]) == 1.0
    assert float(s.info["nonfinite"]) == 1.0 and float(s.info["implausible"]) == 0.0
    # A NaN pelvis height compares False with 0.6: without the check it "stood" on.
    assert not np.isfinite(float(s.metrics["pelvis_height"]))


def test_an_implausible_state_ends_the_episode(env, step1):
    s = env.reset(jax.random.PRNGKey(4))
    fast = 1.5 * IMPLAUSIBLE["linear_speed"]  # pelvis_tx: flung forward
    s = s.replace(data=s.data.replace(qvel=s.data.qvel.at[env.info.linear_dofs[0]].set(fast)))
    s = step1(s, jnp.full(22, 0.05))
    assert float(s.done) == 1.0 and float(s.info["terminated"]) == 1.0
    assert float(s.info["implausible"]) == 1.0 and float(s.info["nonfinite"]) == 0.0
    s = env.reset(jax.random.PRNGKey(4))
    s = s.replace(data=s.data.replace(qpos=s.data.qpos.at[env.info.pelvis_ty_qpos].set(3.5)))
    s = step1(s, jnp.full(22, 0.05))
    assert float(s.info["implausible"]) == 1.0 and float(s.done) == 1.0


def test_auto_reset_keeps_the_broken_counts(env, step1):
    s = env.reset(jax.random.PRNGKey(5))
    s = s.replace(data=s.data.replace(qpos=s.data.qpos.at[3].set(jnp.inf)))
    s = step1(s, jnp.full(22, 0.05))
    assert float(s.done) == 1.0 and float(s.info["nonfinite"]) == 1.0
    # What make_env(auto_reset=True) does after every step (here outside jit).
    fresh = env._auto_reset(s, jax.random.PRNGKey(6))
    assert float(fresh.info["nonfinite"]) == 1.0 and float(fresh.done) == 1.0
    assert np.all(np.isfinite(np.asarray(fresh.obs)))  # the next episode starts clean
    assert np.all(np.isfinite(np.asarray(fresh.data.qpos))) and int(fresh.info["steps"]) == 0


def test_short_stress_over_the_paper_envelope():
    """The CPU version of benchmarks/stress.py: held random patterns (the regime that
    broke most often) over drops to 10 cm, inclines to +-10 deg and noise to 0.64."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
    from stress import stress_one

    row = stress_one("default", "paper", "held", num_envs=64, env_steps=64 * 200, chunk=100,
                     seed=1, max_seconds=1e9, runner_cache={})
    assert row["complete"] and row["falls"] > 0
    assert row["nonfinite"] == 0 and row["implausible"] == 0, row
    assert row["qvel_max"] < IMPLAUSIBLE["angular_speed"]
