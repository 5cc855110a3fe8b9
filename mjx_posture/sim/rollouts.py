"""The one fixed-length batched rollout loop: a policy acting in ``num_envs`` envs for
``num_steps`` steps under ``lax.scan``, recording what ``keep`` picks from each step.

:func:`rollout` is the public one (``from mjx_posture import rollout``); DAgger's data
collection (:func:`mjx_posture.learn.imitation.collect`), the recorded episodes of the figures
and videos (:func:`mjx_posture.eval.trials.record_episode`) and the env-throughput benchmarks
are built on it. Evaluation, which stops early once every test has fallen, runs
:func:`mjx_posture.sim.episodes.until_fallen` instead.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp


class Step(NamedTuple):
    """One step of a rollout, as ``keep`` sees it (batched over envs)."""

    state: Any  # EnvState acted in
    action: jax.Array  # (num_envs, action_size)
    aux: Any  # what the policy returned beside the action (``with_aux``), else None
    next: Any  # EnvState after the step (before ``reset_done`` starts a fresh episode)


def default_keep(t: Step):
    return dict(obs=t.next.obs, reward=t.next.reward, done=t.next.done, metrics=t.next.metrics)


def rollout(env, policy_fn: Callable, params: Any, key, num_envs: int, num_steps: int,
            scenario=None, keep: Callable[[Step], Any] | None = None, *, state=None,
            reset_done: bool = False, with_aux: bool = False):
    """Batched rollout: ``num_envs`` envs for ``num_steps`` steps, jittable.

    ``policy_fn(params, obs, key) -> action`` (or ``(action, aux)`` with ``with_aux``) is
    applied per env (vmapped here). The envs start from ``reset`` (or ``reset_with``
    ``scenario``, batched with leading axis ``num_envs``), or from a given batched
    ``state``. Without ``reset_done`` they are not reset when they end (they keep
    simulating past a fall; use the recorded ``done`` flags); with it, an env whose
    episode ended starts a fresh one (from the same ``scenario`` row, if given), and
    ``env`` must not auto-reset. ``keep(step)`` selects what to record from each
    :class:`Step` (default: the new state's obs, reward, done, metrics). Returns (final
    batched state, per-step records with leading axis ``num_steps``).

    Keys: ``key`` splits into the start's reset keys and a chain of step keys; each step
    key gives the step's reset keys and, folded with 1, its policy keys.
    """
    if reset_done and getattr(env, "auto_reset", False):
        raise ValueError("rollout(reset_done=True) needs an env without auto_reset")
    keep = keep or default_keep
    step = jax.vmap(env.step)
    if scenario is None:
        reset = jax.vmap(env.reset)
    else:
        reset = lambda keys: jax.vmap(env.reset_with)(keys, scenario)  # noqa: E731
    act = jax.vmap(policy_fn, in_axes=(None, 0, 0))
    k_reset, k_steps = jax.random.split(key)
    if state is None:
        state = reset(jax.random.split(k_reset, num_envs))

    def body(carry, _):
        s, key = carry
        key, k = jax.random.split(key)
        out = act(params, s.obs, jax.random.split(jax.random.fold_in(k, 1), num_envs))
        a, aux = out if with_aux else (out, None)
        new = step(s, a)
        rec = keep(Step(s, a, aux, new))
        if reset_done:
            done = new.done > 0.5
            new = jax.tree_util.tree_map(
                lambda f, x: jnp.where(done.reshape((-1,) + (1,) * (x.ndim - 1)), f, x),
                reset(jax.random.split(k, num_envs)), new)
        return (new, key), rec

    (final, _), recs = jax.lax.scan(body, (state, k_steps), None, length=num_steps)
    return final, recs
