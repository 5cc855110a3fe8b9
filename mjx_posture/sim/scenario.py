"""Each env's test conditions: drop height, floor inclination, perception and actuation noise.

A :class:`Scenario` holds them per env (angles in radians). :func:`sample_scenario`
draws one from an :class:`~mjx_posture.config.EnvConfig`'s distributions at reset
(``env.reset``); the evaluation protocols give theirs explicitly (``env.reset_with``).
:func:`floor_quat` is the inclined floor's orientation.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from mjx_posture.config import Dist, EnvConfig


@struct.dataclass
class Scenario:
    """Per-env test conditions, sampled at reset (angles in radians)."""

    drop_height: jax.Array  # m above the default pelvis height
    incline_forward: jax.Array
    incline_lateral: jax.Array
    obs_sigma: jax.Array
    act_sigma: jax.Array
    time_limit: jax.Array  # s; the episode is truncated after this much simulated time

    @classmethod
    def make(cls, drop_height=0.0, incline_forward=0.0, incline_lateral=0.0, obs_sigma=0.0,
             act_sigma=0.0, time_limit=10.0, shape=()):
        """Scenario from plain numbers (radians), broadcast to ``shape`` (e.g. (num_envs,))."""
        f = lambda v: jnp.broadcast_to(jnp.asarray(v, jnp.float32), shape)  # noqa: E731
        return cls(f(drop_height), f(incline_forward), f(incline_lateral), f(obs_sigma),
                   f(act_sigma), f(time_limit))


def sample_dist(d: Dist, key) -> jax.Array:
    """Sample a :class:`~mjx_posture.config.Dist` (static) with a JAX key."""
    if d.kind == "fixed":
        x = jnp.asarray(d.a, jnp.float32)
    elif d.kind == "uniform":
        x = jax.random.uniform(key, (), jnp.float32, d.a, d.b)
    elif d.kind == "normal":
        x = d.a + d.b * jax.random.normal(key, (), jnp.float32)
    else:
        x = jax.random.choice(key, jnp.asarray(d.values, jnp.float32))
    if d.clip is not None:
        x = jnp.clip(x, d.clip[0], d.clip[1])
    return x


def sample_scenario(c: EnvConfig, key) -> Scenario:
    """One env's scenario drawn from the config's distributions (``env.sample_scenario``)."""
    k = jax.random.split(key, 5)
    return Scenario(
        drop_height=sample_dist(c.drop_height, k[0]),
        incline_forward=jnp.deg2rad(sample_dist(c.incline_forward_deg, k[1])),
        incline_lateral=jnp.deg2rad(sample_dist(c.incline_lateral_deg, k[2])),
        obs_sigma=sample_dist(c.obs_noise, k[3]),
        act_sigma=sample_dist(c.act_noise, k[4]),
        time_limit=jnp.asarray(c.time_limit, jnp.float32),
    )


def floor_quat(forward, lateral):
    """Quaternion of the floor plane: pitch by -forward about Y (toes up), then roll."""
    qy = jnp.stack([jnp.cos(-forward / 2), 0.0 * forward, jnp.sin(-forward / 2), 0.0 * forward])
    qx = jnp.stack([jnp.cos(lateral / 2), jnp.sin(lateral / 2), 0.0 * lateral, 0.0 * lateral])
    w1, x1, y1, z1 = qx
    w2, x2, y2, z2 = qy
    return jnp.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
