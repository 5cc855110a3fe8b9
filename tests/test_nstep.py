"""n-step returns (ddpg.n_step): the replay's n-step samples against a reference that
walks each env's steps in time order, the update's gamma ** steps, and the training
loop's episode ends."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture import config as C
from mjx_posture import sweep as sw
from mjx_posture.learn import replay, schedule
from mjx_posture.config import StageConfig
from mjx_posture.sim.toy_env import PointReach
from mjx_posture.train import Trainer

from test_learning import _tiny_agent_and_batch, short_config

ROWS, ENVS, INSERTED = 6, 2, 9  # 9 rows into a ring of 6: the first 3 are overwritten
# (insertion index, env) -> what that step was; every other step is an ordinary one.
FELL = {(2, 0), (7, 1)}  # terminal and last
TIME_LIMIT = {(5, 0), (1, 1)}  # last, not terminal
BROKEN = {(4, 1)}  # zeroed, valid 0 (the env ended and reset there)


def _step(i, e):
    """Insertion ``i``'s transition of env ``e``, as the training loop stores it."""
    if (i, e) in BROKEN:
        return dict(obs=0.0, reward=0.0, next_obs=0.0, terminal=0.0, valid=0.0, last=0.0)
    return dict(obs=10.0 * i + e, reward=1.0 + i + 0.1 * e, next_obs=10.0 * i + e + 0.5,
                terminal=float((i, e) in FELL), valid=1.0,
                last=float((i, e) in FELL or (i, e) in TIME_LIMIT))


def _buffer():
    buf = replay.init(ROWS * ENVS, ENVS, obs_size=1, action_size=1, episode_ends=True)
    for i in range(INSERTED):
        s = [_step(i, e) for e in range(ENVS)]
        col = lambda k: jnp.array([x[k] for x in s])  # noqa: E731
        buf = replay.insert(buf, replay.Transition(
            obs=col("obs")[:, None], action=col("obs")[:, None], reward=col("reward"),
            next_obs=col("next_obs")[:, None], terminal=col("terminal"), valid=col("valid"),
            last=col("last")))
    return buf


def _expected(i, e, n, gamma):
    """(return, next_obs, terminal, steps) of the step inserted ``i``-th in env ``e``:
    its reward and those of the steps after it, while they exist, lie in the episode and
    are not broken, at most n."""
    ret, j = 0.0, i
    while True:
        s = _step(j, e)
        ret += gamma ** (j - i) * s["reward"]
        nxt = j + 1
        if s["last"] or nxt >= INSERTED or nxt - i >= n or not _step(nxt, e)["valid"]:
            return ret, s["next_obs"], s["terminal"], j - i + 1
        j = nxt


@pytest.mark.parametrize("n", [3, 2])
def test_n_step_samples_sum_one_episodes_steps_and_stop_at_its_end(n):
    buf = _buffer()
    gamma = 0.9
    s = jax.jit(lambda b, k, n: replay.sample_n_step(b, k, 2048, 3, jnp.float32(gamma), n))(
        buf, jax.random.PRNGKey(0), jnp.int32(n))
    seen = set()
    for obs, ret, nxt, term, steps, valid in zip(*map(np.asarray, (s.obs[:, 0], s.reward, s.next_obs[:, 0],
                                                                   s.terminal, s.steps, s.valid))):
        if not valid:  # the broken step itself: weightless
            assert (obs, term, steps) == (0.0, 0.0, 1.0)
            seen.add("broken")
            continue
        i, e = divmod(int(round(obs)), 10)
        assert i >= INSERTED - ROWS, "an overwritten row was sampled"
        want = _expected(i, e, n, gamma)
        np.testing.assert_allclose([ret, nxt, term, steps], want, rtol=1e-6, err_msg=str((i, e)))
        seen.add((i, e))
    stored = {(i, e) for i in range(INSERTED - ROWS, INSERTED) for e in range(ENVS)} - BROKEN
    assert seen == stored | {"broken"}
    # What the cases exercise: a fall, a time limit, a broken next step, the newest row.
    assert _expected(1, 0, 3, 1.0)[3] == 2 and _expected(1, 0, 3, 1.0)[2] == 1.0  # falls at 2
    assert _expected(4, 0, 3, 1.0)[3] == 2  # the time limit at 5 ends it
    assert _expected(3, 1, 3, 1.0)[3] == 1  # 4 is broken
    assert _expected(7, 0, 3, 1.0)[3] == 2  # 8 is the newest row


def test_one_step_of_an_n_step_sample_is_the_plain_sample():
    buf = _buffer()
    key = jax.random.PRNGKey(3)
    one = replay.sample_n_step(buf, key, 256, 3, jnp.float32(0.9), jnp.int32(1))
    plain = replay.sample(buf, key, 256)
    for f in ("obs", "action", "reward", "next_obs", "terminal", "valid"):
        np.testing.assert_array_equal(getattr(one, f), getattr(plain, f), err_msg=f)
    np.testing.assert_array_equal(one.steps, 1.0)
    with pytest.raises(ValueError, match="episode_ends=True"):
        replay.sample_n_step(replay.init(12, 2, 1, 1), key, 4, 3, 0.9)
    with pytest.raises(ValueError, match="disagree on Transition.last"):
        replay.insert(buf, jax.tree_util.tree_map(lambda x: x[-1], buf.data).replace(last=None))


def test_the_update_bootstraps_an_n_step_sample_with_gamma_to_its_steps():
    agent9, ts, batch = _tiny_agent_and_batch(gamma=0.9)
    agent81, _, _ = _tiny_agent_and_batch(gamma=0.81)
    spec = schedule.StageSpec.from_config(StageConfig())

    def upd(agent, b):
        return jax.jit(lambda ts: agent.update(ts, b, spec, jnp.int32(-1))[0])(ts)

    two = upd(agent9, batch.replace(steps=jnp.full(batch.reward.shape, 2.0)))
    for x, y in zip(jax.tree_util.tree_leaves(two.critic), jax.tree_util.tree_leaves(upd(agent81, batch).critic)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-7)
    one = upd(agent9, batch.replace(steps=jnp.ones(batch.reward.shape)))
    for x, y in zip(jax.tree_util.tree_leaves(one.critic), jax.tree_util.tree_leaves(upd(agent9, batch).critic)):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-8)


def test_the_training_loop_stores_every_episode_end_for_n_step_agents(tmp_path):
    # One program, a one-step and a 3-step agent: the buffer stores episode ends (what
    # the 3-step samples are cut at), still written in place, and the two learn apart.
    cfg = C.replace(short_config(normalize_obs=False), sweep={"ddpg.n_step": [1, 3]})
    assert sw.max_n_step(cfg) == 3 and list(sw.hparams(cfg).n_step) == [1, 3]
    tr = Trainer(cfg, tmp_path, env=PointReach(), progress=False, devices=1)
    carry = tr.init_carry()
    tr._compiled = tr._chunk.lower(carry, tr.plan, tr.hparams, {}).compile()
    rows = cfg.ddpg.buffer_size // cfg.num_envs
    hlo = tr._compiled.as_text()
    assert not [ln for ln in hlo.splitlines() if f",{rows},{cfg.num_envs}" in ln and " copy(" in ln]
    carry = tr.run(stop_after_chunks=3)
    data = carry.buffer.data
    assert carry.iterations.tolist() == [120, 120] and int(carry.buffer.rows_filled[0]) == 120
    # every finished episode (PointReach: 50 steps, or leaving the box) is one stored end
    np.testing.assert_array_equal(np.asarray(data.last).sum(axis=(1, 2)), np.asarray(carry.episodes))
    assert int(carry.episodes[0]) >= 16
    assert np.asarray(data.last)[:, :50].max(axis=1).all()  # the time limit, at the latest
    assert np.all(np.asarray(data.last) >= np.asarray(data.terminal))  # a fall ends it too
    kernel = jax.tree_util.tree_leaves(carry.ts.critic)[-1]
    assert not np.allclose(kernel[0], kernel[1])
    assert sw.max_n_step(short_config()) == 1
    with pytest.raises(C.ConfigError, match=r"n_step: must be an integer >= 1"):
        C.replace(short_config().ddpg, n_step=0)
