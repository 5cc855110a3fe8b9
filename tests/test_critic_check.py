"""The critic-slope diagnostic (mjx_posture.learn.critic_check) against a known answer."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest

from mjx_posture.learn.critic_check import check_agent
from mjx_posture.sim.toy_env import PointReach

GAMMA, H = 0.9, 20


class HoldStill:
    """PointReach's still policy (a = 0.5) and its exact H-step Q, scaled by the critic's
    one parameter: after a first action a the point rests at x + 0.2 (a - 0.5), earning
    1 - |x'|^2 each step."""

    def policy(self, actor, norm, obs):
        return jnp.full(obs.shape[:-1] + (2,), 0.5)

    def _q(self, critic, norm, obs, a):
        x = obs[..., :2] + 0.2 * (a - 0.5)
        return critic["scale"] * (1.0 - jnp.sum(x ** 2, axis=-1)) * (1 - GAMMA ** H) / (1 - GAMMA)


@pytest.mark.parametrize("scale, uphill", [(1.0, 1.0), (-1.0, 0.0)])
def test_the_true_slope_is_measured_and_compared(scale, uphill):
    env = PointReach(horizon=100, auto_reset=False)
    r = check_agent(env, HoldStill(), None, {"scale": jnp.float32(scale)}, None, jax.random.PRNGKey(3),
                    n_states=8, n_dirs=4, eps=0.05, horizon=H, max_start=5, gamma=GAMMA)
    assert r["states"] == 8 and r["broken_rollouts"] == 0
    assert r["uphill_share"] == uphill
    assert r["slope_ratio_median"] == pytest.approx(scale, rel=1e-3)  # an exact critic: 1
    assert r["random_direction_corr"] == pytest.approx(scale, abs=1e-3)
    assert r["random_sign_agreement"] == uphill



def test_a_held_perturbation_moves_the_return_by_the_held_steps():
    """Held for K steps, the still point moves K times as far: the true slope over the
    exact one-step critic's is sum_t gamma^t min(t + 1, K) / sum_t gamma^t."""
    env = PointReach(horizon=100, auto_reset=False)
    r = check_agent(env, HoldStill(), None, {"scale": jnp.float32(1.0)}, None, jax.random.PRNGKey(3),
                    n_states=8, n_dirs=4, eps=0.05, horizon=H, max_start=5, gamma=GAMMA, hold=2)
    g = GAMMA ** jnp.arange(H)
    assert r["hold"] == 2
    assert r["slope_ratio_median"] == pytest.approx(float(jnp.sum(g * jnp.minimum(jnp.arange(H) + 1, 2)) / jnp.sum(g)),
                                                    rel=1e-3)
