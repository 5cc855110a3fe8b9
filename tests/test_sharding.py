"""Sharding envs, replay and gradient batches over devices (4 CPU devices here)."""

from __future__ import annotations

import csv

import jax
import pytest

from mjx_posture.learn import diagnostics
from mjx_posture.sim.toy_env import PointReach
from mjx_posture.train import TIMING_FIELDS, Trainer, carry_shardings
from test_learning import SHARDED, toy_config

NUMERIC = ("episode_return_mean", "episode_return_max", "standing_time_mean", "standing_time_max",
           "critic_loss", "actor_loss", "q_mean", "bc_mse", "anchor_mse", "best_reward", "best_mean10",
           "best_median10") + tuple(
    f for f in diagnostics.fields(0) if f != "mc_episodes")


def test_four_cpu_devices_are_available():
    assert len(jax.devices()) >= 4  # setup_host_devices(4) in conftest


def _metrics(path):
    with (path / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def _config(**ddpg):
    return toy_config(**dict(SHARDED, ddpg=dict(SHARDED["ddpg"], **ddpg)),
                      stages=[dict(name="s1", episodes=150, cycle_policies=True, cycle_every=40)])


def _same_training(a, b):
    """Two runs' metrics.csv: the same rows, numbers equal to float32-rounding drift."""
    assert len(a) == len(b) >= 3
    numeric = NUMERIC + tuple(k for k in a[0] if k.startswith("coordinator_share_"))
    for ra, rb in zip(a, b):
        assert {k: v for k, v in ra.items() if k not in TIMING_FIELDS + numeric} == \
               {k: v for k, v in rb.items() if k not in TIMING_FIELDS + numeric}
        for k in numeric:
            if ra[k] == "":
                assert rb[k] == ""
                continue
            assert float(rb[k]) == pytest.approx(float(ra[k]), rel=2e-3, abs=1e-4), (ra["chunk"], k)


@pytest.fixture(scope="module")
def one_device_run(tmp_path_factory):
    """The toy run on one device (test_learning's in-place replay program: 2 updates per step)."""
    out = tmp_path_factory.mktemp("one")
    Trainer(_config(), out, env=PointReach(), progress=False, devices=1).run(checkpoint_every=100)
    return _metrics(out)


def test_sharded_training_matches_one_device(tmp_path, one_device_run):
    t4 = Trainer(_config(), tmp_path, env=PointReach(), progress=False, devices=4)
    assert t4.num_devices == 4
    carry = t4.run(checkpoint_every=100)
    # The envs and the replay buffer really are split over the devices.
    assert len(carry.env.obs.sharding.device_set) == 4
    assert carry.buffer.data.obs.sharding.shard_shape(carry.buffer.data.obs.shape)[2] == 4
    _same_training(one_device_run, _metrics(tmp_path))


def test_flat_updates_train_like_the_per_leaf_updates(tmp_path, one_device_run):
    """ddpg.flat_updates changes how the updates are computed, not what the run learns."""
    Trainer(_config(flat_updates=True), tmp_path, env=PointReach(), progress=False,
            devices=1).run(checkpoint_every=100)
    _same_training(one_device_run, _metrics(tmp_path))


def test_indivisible_config_fails_clearly(tmp_path):
    cfg = toy_config(num_envs=6, ddpg=dict(batch_size=64, buffer_size=600))
    with pytest.raises(ValueError, match=r"num_envs = 6 cannot be split evenly over 4 devices"):
        Trainer(cfg, tmp_path, env=PointReach(), progress=False, devices=4)
    with pytest.raises(ValueError, match=r"ddpg.batch_size = 63"):
        Trainer(toy_config(num_envs=8, ddpg=dict(batch_size=63, buffer_size=800)), tmp_path,
                env=PointReach(), progress=False, devices=4)
    with pytest.raises(ValueError, match="device"):
        Trainer(cfg, tmp_path, env=PointReach(), progress=False, devices=64)
    # On a CPU several devices are opt-in.
    assert Trainer(cfg, tmp_path, env=PointReach(), progress=False).num_devices == 1


def test_cli_reports_indivisible_devices(tmp_path):
    from mjx_posture.train import main

    with pytest.raises(SystemExit, match=r"--devices 3: num_envs = 16 and ddpg.batch_size = 64 cannot be split"):
        main(["--config", "configs/smoke.yaml", "--devices", "3", "--out", str(tmp_path / "r")])


def test_carry_shardings_cover_envs_and_replay():
    from mjx_posture.train import build, make_mesh

    cfg = toy_config(num_envs=8, ddpg=dict(batch_size=64, buffer_size=800))
    mesh = make_mesh(4, 8, 64)
    init = build(cfg, PointReach(), mesh).init
    shape = jax.eval_shape(jax.vmap(init), jax.random.split(jax.random.PRNGKey(0), 1))
    sh = carry_shardings(shape, mesh)
    assert sh.env.obs.spec == jax.sharding.PartitionSpec(None, "dev")
    assert sh.buffer.data.reward.spec == jax.sharding.PartitionSpec(None, None, "dev")
    assert sh.ts.actor["coordinator"]["dense_0"]["kernel"].spec == jax.sharding.PartitionSpec()


def _fresh_cpu_python(code: str, timeout: float):
    """``code`` run by a new Python on the CPU, with none of conftest's device settings
    (XLA_FLAGS, NPROC) inherited: what a user's command starts from."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "NPROC")}
    env["JAX_PLATFORMS"] = "cpu"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_evaluate_sets_up_cpu_devices_before_jax_starts(tmp_path):
    """``evaluate --devices 2`` on a CPU gets 2 host devices (conftest's 4 are not inherited)."""
    code = ("from mjx_posture import evaluate\n"
            "try:\n"
            f"    evaluate.main(['--run', {str(tmp_path)!r}, '--devices', '2', '--out', {str(tmp_path / 'o')!r}])\n"
            "except SystemExit as e:\n"
            "    assert 'not a training run' in str(e), e\n"
            "import jax\n"
            "print(len(jax.devices()), jax.devices()[0].platform)\n")
    out = _fresh_cpu_python(code, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["2", "cpu"], out.stdout


# Batched LAPACK solves (the fitted pose's, the step matrix's Cholesky on a CPU) split
# over 2 host devices, big enough batches for jaxlib to fan each out into XLA's intra-op
# pool: with the pool as large as the cores (2 here) both devices blocked its threads and
# the run stalled for good (devices.setup_host_devices).
_LAPACK_OVER_DEVICES = """
from mjx_posture import devices
devices.setup_host_devices(2)
import jax, jax.numpy as jnp
from jax.sharding import NamedSharding, PartitionSpec as P
from mjx_posture.sim import physics

def loop(a, b):
    def body(c):
        x, i = c
        m = a + 0.01 * jnp.abs(x[..., :1, :1])  # changes every pass: nothing is hoisted
        x = 0.5 * x + 0.5 * jnp.linalg.solve(m, b)
        y = jax.vmap(physics.library_spd_solve)(m, x[..., 0])
        return x.at[..., 0].add(y), i + 1
    return jax.lax.while_loop(lambda c: c[1] < 100, body, (b, 0))[0]

split = NamedSharding(devices.mesh(2), P(devices.AXIS))
run = jax.jit(loop, in_shardings=(split, split), out_shardings=split)
k = jax.random.split(jax.random.PRNGKey(0))
a = jax.random.normal(k[0], (256, 14, 14))
a = a @ jnp.swapaxes(a, 1, 2) + 14.0 * jnp.eye(14)
b = jax.random.normal(k[1], (256, 14, 89))
for _ in range(10):  # the old pool stalled within these, every try
    out = run(a, b)
print(bool(jnp.all(jnp.isfinite(out))), __import__("os").environ["NPROC"])
"""


def test_batched_lapack_over_cpu_devices_does_not_stall():
    from mjx_posture.devices import host_cores

    # A stall never ends, so the limit only bounds one: the run itself took 138 s beside
    # another 2-device job on the 2-core CPU, and past 240 s under the suite's own load.
    out = _fresh_cpu_python(_LAPACK_OVER_DEVICES, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["True", str(host_cores() + 2)], out.stdout
