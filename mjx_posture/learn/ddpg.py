"""Pure-functional DDPG with masked (freezable) updates.

:class:`TrainState` holds online and target networks, Adam states and the observation
normaliser; :class:`DDPG` holds the static parts (networks, optimizers, config) and
exposes pure functions: ``init``, ``explore``, ``update`` and ``update_many`` (the
training loop's updates in a row; ``ddpg.flat_updates`` runs them on one vector per
network, :mod:`~mjx_posture.learn.flat`). Targets bootstrap only through
non-terminal transitions (a time-limit truncation is not terminal).

The paper's DDPG is the default. TD3's three changes (Fujimoto et al. 2018) are options
of :class:`~mjx_posture.config.DDPGConfig`: ``twin_critics`` (two critics, stored on a
leading axis of size 2 of every ``critic`` leaf; targets take the smaller Q, the actor
ascends the first), ``target_noise`` (clipped Gaussian noise on the target action) and
``policy_delay`` (the actor and both targets move every ``policy_delay`` critic updates).

The numeric settings (learning rates, gamma, tau, noise scales, reward scale, policy
delay) come in as an :class:`~mjx_posture.sweep.HParams` of traced scalars, so that one
program can train a sweep of them (``hp=None``: this agent's config).
"""

from __future__ import annotations

from typing import Mapping

import jax
import jax.numpy as jnp
import optax
from flax import struct

from mjx_posture.learn import schedule
from mjx_posture.learn.flat import UpdateState, layouts
from mjx_posture.config import PARTS, DDPGConfig, NetworkConfig
from mjx_posture.learn.networks import Critic, ModularActor, stack_actor, unstack_actor
from mjx_posture.learn.replay import Transition
from mjx_posture.sweep import HParams


# What DDPG.update reports per gradient update.
METRICS = ("critic_loss", "actor_loss", "q_mean", "bc_mse", "anchor_mse")


@struct.dataclass
class Normalizer:
    """Running mean and variance of observations (Chan et al. parallel update)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @staticmethod
    def create(size: int) -> "Normalizer":
        return Normalizer(jnp.zeros(size), jnp.ones(size), jnp.zeros(()))

    def update(self, batch: jax.Array) -> "Normalizer":
        batch = batch.reshape(-1, batch.shape[-1])
        n = jnp.asarray(batch.shape[0], jnp.float32)
        b_mean = jnp.mean(batch, axis=0)
        b_var = jnp.var(batch, axis=0)
        tot = self.count + n
        delta = b_mean - self.mean
        mean = self.mean + delta * n / tot
        m2 = self.var * self.count + b_var * n + delta ** 2 * self.count * n / tot
        return Normalizer(mean, m2 / tot, tot)

    def __call__(self, obs):
        return jnp.clip((obs - self.mean) / jnp.sqrt(self.var + 1e-6), -10.0, 10.0)


@struct.dataclass
class TrainState:
    actor: dict
    critic: dict
    actor_target: dict
    critic_target: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    norm: Normalizer
    updates: jax.Array  # gradient updates done (all stages)
    anchor: dict  # the actor a warm start loaded (ddpg.anchor_weight pulls toward it)


def step(params, lr, updates):
    """``params + lr * updates`` (optax's unit-rate updates; the rate may be traced)."""
    return optax.apply_updates(params, jax.tree_util.tree_map(lambda u: lr * u, updates))


class DDPG:
    """DDPG for an env with ``obs_groups`` (name -> slice) and ``action_size`` in [0, 1]."""

    def __init__(self, cfg: DDPGConfig, net: NetworkConfig, obs_groups: Mapping[str, slice],
                 obs_size: int, action_size: int, anchored: bool | None = None):
        self.cfg = cfg
        # Whether update() runs the anchor actor (ddpg.anchor_weight): by default when this
        # config's weight is above 0; a sweep with any anchored agent passes True.
        self.anchored = cfg.anchor_weight > 0 if anchored is None else anchored
        self.net = net
        self.obs_size = obs_size
        self.action_size = action_size
        self.actor = ModularActor(dict(obs_groups), action_size, net)
        self.critic = Critic(net)
        self.actor_tx = self._optimizer()
        self.critic_tx = self._optimizer()
        self.hp = HParams.of(cfg)
        shapes = jax.eval_shape(self._init_params, jax.random.PRNGKey(0))
        self.actor_shapes = shapes[0]  # the actor tree's structure, for its masks
        groups = list(dict(obs_groups).items())
        self.actor_layout, self.critic_layout = layouts(
            cfg.flat_updates, *shapes, stack=lambda p: stack_actor(p, groups, net.num_policies),
            unstack=lambda p: unstack_actor(p, groups, net.num_policies))

    def _optimizer(self):
        # optax.adam's own chain with the learning rate left out (a unit step): the rate
        # multiplies the update in update(), so that it can be a traced (swept) value.
        # The state is optax.adam's, leaf for leaf.
        adam = optax.chain(optax.scale_by_adam(b1=self.cfg.adam_b1, b2=self.cfg.adam_b2),
                           optax.scale(-1.0))
        if self.cfg.max_grad_norm > 0:
            return optax.chain(optax.clip_by_global_norm(self.cfg.max_grad_norm), adam)
        return adam

    # ------------------------------------------------------------------------ init
    def _init_params(self, key):
        ka, kc = jax.random.split(key)
        obs = jnp.zeros((self.obs_size,))
        act = jnp.zeros((self.action_size,))
        actor = self.actor.init(ka, obs)["params"]
        if self.cfg.twin_critics:  # two independently initialised critics, stacked
            critic = jax.vmap(lambda k: self.critic.init(k, obs, act)["params"])(jax.random.split(kc))
        else:
            critic = self.critic.init(kc, obs, act)["params"]
        return actor, critic

    def init(self, key) -> TrainState:
        actor, critic = self._init_params(key)
        return TrainState(actor, critic, actor, critic, self.actor_tx.init(actor),
                          self.critic_tx.init(critic), Normalizer.create(self.obs_size),
                          jnp.zeros((), jnp.int32), actor)

    # ---------------------------------------------------------------------- acting
    def policy(self, actor_params, norm: Normalizer, obs, details: bool = False):
        """Deterministic action(s) in [0, 1] for raw observation(s); ``actor_params`` the
        tree or its stacked form (:func:`~mjx_posture.learn.networks.stack_actor`)."""
        x = norm(obs) if self.net.normalize_obs else obs
        actor_params = self.actor_layout.view(actor_params)  # a vector (to_layout) read as its form
        return self.actor.apply({"params": actor_params}, x, return_details=details)

    def explore(self, ts: TrainState, obs, noise, key, random_actions, details: bool = False,
                hp: HParams | None = None):
        """Behaviour actions for a batch of observations, and the new noise state (and,
        with ``details``, the coordinator weights of the deterministic action).

        Gaussian: mu + sigma N(0, 1); OU: x <- x - theta x + sigma N(0, 1), mu + x. During
        warm-up (``random_actions``) actions are uniform in [0, 1].
        """
        hp = self.hp if hp is None else hp
        k_n, k_u = jax.random.split(key)
        eps = jax.random.normal(k_n, noise.shape)
        if self.cfg.noise == "ou":
            noise = noise - hp.ou_theta * noise + hp.noise_sigma * eps
        else:
            noise = hp.noise_sigma * eps
        mu, det = self.policy(ts.actor, ts.norm, obs, details=True)
        a = jnp.clip(mu + noise, 0.0, 1.0)
        uniform = jax.random.uniform(k_u, a.shape)
        a = jnp.where(random_actions, uniform, a)
        return (a, noise, det["weights"]) if details else (a, noise)

    def q_value(self, ts: TrainState, obs, act):
        """The online critic's Q(s, a) for raw observations (the first of twin critics)."""
        return self._q(ts.critic, ts.norm, obs, act)

    # ---------------------------------------------------------------------- update
    def _q_all(self, critic_params, norm, obs, act):
        """Q of every critic: (2, ...) with twin critics, else (...)."""
        x = norm(obs) if self.net.normalize_obs else obs
        critic_params = self.critic_layout.view(critic_params)  # a vector (to_layout) read as its form
        apply = lambda p: self.critic.apply({"params": p}, x, act)  # noqa: E731
        return jax.vmap(apply)(critic_params) if self.cfg.twin_critics else apply(critic_params)

    def _q(self, critic_params, norm, obs, act):
        q = self._q_all(critic_params, norm, obs, act)
        return q[0] if self.cfg.twin_critics else q

    def to_layout(self, ts: TrainState) -> TrainState:
        """``ts`` with its networks, targets and Adam's moments in the update layout's form:
        one vector each with ``ddpg.flat_updates``, else ``ts`` itself. The training chunk
        carries this form from one control step to the next; :meth:`explore`,
        :meth:`q_value` and :meth:`update_many` take it and ``update_many`` returns it.
        Checkpoints and every other reader take the trees (:meth:`to_trees`)."""
        return UpdateState.of(ts, self.actor_layout, self.critic_layout).fields(ts)

    def to_trees(self, ts: TrainState) -> TrainState:
        """The inverse of :meth:`to_layout` (exact: the vectors are the trees' elements)."""
        return UpdateState.of(ts, self.actor_layout, self.critic_layout).into(
            ts, self.actor_layout, self.critic_layout)

    def update(self, ts: TrainState, batch: Transition, spec: schedule.StageSpec, active, key=None,
               hp: HParams | None = None):
        """One critic + one actor gradient step (masked by the stage), soft targets.
        ``key`` draws the target-policy noise: required when ``target_noise`` > 0. The
        training loop passes one whenever any agent of a sweep smooths its targets; an
        agent whose ``hp.target_noise`` is 0 then adds exactly zero."""
        us, m = self._step(UpdateState.of(ts, self.actor_layout, self.critic_layout), ts.norm,
                           ts.anchor, batch, spec, active, key, hp)
        return us.into(ts, self.actor_layout, self.critic_layout), m

    def update_many(self, ts: TrainState, batches: Transition, spec: schedule.StageSpec, actives,
                    keys=None, hp: HParams | None = None, prepare=None, enabled=None):
        """``len(actives)`` updates in a row, as :meth:`update` does them one by one: the
        batches, active sub-policies and (optional) target-noise keys stacked on a leading
        axis; ``prepare`` (e.g. a sharding constraint) is applied to each batch. With
        ``ddpg.flat_updates`` the networks are one vector each from the first update to
        the last (:mod:`~mjx_posture.learn.flat`); ``ts`` may come in that form already
        (:meth:`to_layout`), and then goes out in it. ``ddpg.unroll_updates`` of them run
        per iteration of the loop. Returns the new state and each metric of :meth:`update`
        summed over the updates.

        ``enabled`` (a traced bool scalar) gates them all: where it is off, the state
        comes back exactly as it went in (counts and Adam's step included) and the
        metrics are zero. The training loop passes it instead of a ``lax.cond``: under
        its vmap over seeds a cond runs both branches anyway and then selects every leaf
        of the state, an extra ~1,200 operations in each compiled chunk."""
        prepare = (lambda b: b) if prepare is None else prepare

        def one(c, xs):
            us, acc = c
            batch, active, key = xs
            us, m = self._step(us, ts.norm, ts.anchor, prepare(batch), spec, active, key, hp,
                               enabled)
            return (us, jax.tree_util.tree_map(jnp.add, acc, m)), None

        zero = {k: jnp.zeros(()) for k in METRICS}
        us = UpdateState.of(ts, self.actor_layout, self.critic_layout)
        (us, acc), _ = jax.lax.scan(one, (us, zero), (batches, actives, keys),
                                    unroll=self.cfg.unroll_updates)
        if self.actor_layout.is_params(ts.actor):  # given in the layout's form: returned so
            return us.fields(ts), acc
        return us.into(ts, self.actor_layout, self.critic_layout), acc

    def _step(self, us: UpdateState, norm: Normalizer, anchor, batch: Transition,
              spec: schedule.StageSpec, active, key, hp, enabled=None):
        c = self.cfg
        hp = self.hp if hp is None else hp
        A, C = self.actor_layout, self.critic_layout
        next_a = self.policy(A.view(us.actor_target), norm, batch.next_obs)
        if key is None and c.target_noise > 0:
            raise ValueError("ddpg.target_noise > 0: update() needs a key for the target noise")
        if key is not None:
            eps = jnp.clip(hp.target_noise * jax.random.normal(key, next_a.shape),
                           -hp.target_noise_clip, hp.target_noise_clip)
            next_a = jnp.clip(next_a + eps, 0.0, 1.0)
        q_next = self._q_all(C.unravel(us.critic_target), norm, batch.next_obs, next_a)
        if c.twin_critics:
            q_next = jnp.min(q_next, axis=0)
        # An n-step sample's reward sums batch.steps discounted rewards (replay.sample_n_step).
        discount = hp.gamma if batch.steps is None else hp.gamma ** batch.steps
        target = batch.reward * hp.reward_scale + discount * (1.0 - batch.terminal) * q_next
        target = jax.lax.stop_gradient(target)
        # Broken transitions (replay.Transition.valid == 0) carry no weight.
        w = batch.valid / jnp.maximum(jnp.sum(batch.valid), 1.0)

        # The losses are differentiated, not evaluated: their values (logged only) come from
        # one reduction of the per-sample terms at the end, not one kernel each per update.
        def critic_loss(p):
            q = self._q_all(C.unravel(p), norm, batch.obs, batch.action)
            return jnp.sum(w * (q - target) ** 2), q  # summed over twin critics

        c_grad, q_all = jax.grad(critic_loss, has_aux=True)(us.critic)
        q = q_all[0] if c.twin_critics else q_all
        c_upd, c_opt = self.critic_tx.update(c_grad, us.critic_opt, us.critic)
        on = jnp.ones((), bool) if enabled is None else enabled
        c_mask = C.uniform_mask(spec.train[PARTS.index("critic")] & on)
        critic = C.keep_frozen(step(us.critic, hp.critic_lr, c_upd), us.critic, c_mask)
        critic_opt = C.keep_frozen_opt(c_opt, us.critic_opt, c_mask, enabled)
        critic_tree = C.unravel(critic)

        def actor_loss(p):
            a = self.policy(A.view(p), norm, batch.obs)
            q = self._q(critic_tree, norm, batch.obs, a)
            bc = jnp.mean((a - batch.action) ** 2, axis=-1)
            drift = jnp.zeros_like(bc)
            if self.anchored:
                a0 = jax.lax.stop_gradient(self.policy(anchor, norm, batch.obs))
                drift = jnp.mean((a - a0) ** 2, axis=-1)
            # TD3+BC divides Q by its batch magnitude so that the weights mean the same at
            # any reward scale; with both weights 0 the loss is the paper's -Q, unscaled.
            q_abs = jax.lax.stop_gradient(jnp.sum(w * jnp.abs(q)))
            pulled = (hp.bc_weight > 0) | (hp.anchor_weight > 0)
            scale = jnp.where(pulled, 1.0 / jnp.maximum(q_abs, 1e-6), 1.0)
            loss = (-jnp.sum(w * q) * scale + hp.bc_weight * jnp.sum(w * bc)
                    + hp.anchor_weight * jnp.sum(w * drift))
            return loss, (q, bc, drift, scale)

        a_grad, (q_pi, bc, drift, scale) = jax.grad(actor_loss, has_aux=True)(us.actor)
        sq = (q_all - target) ** 2
        terms = jnp.stack([jnp.sum(sq, axis=0) if c.twin_critics else sq, q, q_pi, bc, drift])
        c_loss, q_mean, q_pi_mean, bc_mse, anchor_mse = jnp.sum(w * terms, axis=-1)
        a_loss = -q_pi_mean * scale + hp.bc_weight * bc_mse + hp.anchor_weight * anchor_mse
        a_upd, a_opt = self.actor_tx.update(a_grad, us.actor_opt, us.actor)
        # Delayed policy updates: the actor and the targets move on every policy_delay-th
        # update only (always, at the default 1).
        delayed = ((us.updates + 1) % hp.policy_delay == 0) & on
        a_mask = A.mask(jax.tree_util.tree_map(lambda m: m & delayed,
                                               schedule.actor_mask(self.actor_shapes, spec, active)))
        actor = A.keep_frozen(step(us.actor, hp.actor_lr, a_upd), us.actor, a_mask)
        actor_opt = A.keep_frozen_opt(a_opt, us.actor_opt, a_mask, enabled)

        tau = jnp.where(spec.tau > 0, spec.tau, hp.tau)

        def soft(t, o):
            return jax.tree_util.tree_map(lambda new, old: jnp.where(delayed, new, old),
                                          optax.incremental_update(o, t, tau), t)
        new = UpdateState(actor, critic, soft(us.actor_target, actor), soft(us.critic_target, critic),
                          actor_opt, critic_opt, us.updates + on.astype(us.updates.dtype))
        metrics = dict(critic_loss=c_loss, actor_loss=a_loss, q_mean=q_mean, bc_mse=bc_mse,
                       anchor_mse=anchor_mse)
        if enabled is not None:  # where() too: a skipped update's losses may be anything
            metrics = {k: jnp.where(enabled, v, 0.0) for k, v in metrics.items()}
        return new, metrics
