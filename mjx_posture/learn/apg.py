"""Short-horizon analytic policy gradients through the simulator: ``python -m mjx_posture.apg``.

    python -m mjx_posture.apg [--config baseline] [--envs 32] [--horizon 32] [--iterations 300]
                              [--actor SOURCE] [--set FIELD=VALUE] [--seeds 1] [--out runs/apg]

DDPG's actor climbs its critic's action gradient, and on this task that gradient carries
no signal (RESULTS.md, "its critic's action gradient carries no signal"): a 10 ms change
of excitation moves the return by ~1 % of the critic's own TD error. The simulator knows
that slope exactly. The physics (:mod:`mjx_posture.sim.physics`) is differentiable JAX
end to end, so this learner follows SHAC (Xu et al. 2022, "Accelerated policy learning
with parallel differentiable simulation"):

* every iteration runs the ``envs`` (auto-reset) for ``horizon`` control steps with the
  deterministic actor and back-propagates the window's discounted return through the
  physics into the actor's parameters;
* a state-value critic V(obs) closes the window: each episode still running at its end
  adds gamma^k V(s_k), a time-limit truncation adds V of the state it stopped in, a fall
  adds nothing (the paper's reward is positive, so falling costs the rest of it). The
  actor loss is ``-(rewards + bootstraps) / (envs x horizon)``;
* V is fitted to the window's TD(lambda) returns (computed with a Polyak-averaged target
  V) by Adam over minibatches; it needs the returns' *level* over states, which TD fits
  here (the critic check), not a slope in the action;
* the windows continue one another (the envs carry over), so episodes are as long as
  the env's time limit, not the window.

The actor is the paper's modular actor of ``--config`` (its networks and env), from a
fresh initialisation or from ``--actor SOURCE`` (``pretrained:NAME``, ``RUN_DIR:NAME``).
Observations are normalised by running statistics updated after each window (as in
SHAC), from the source's normaliser with ``--actor``; ``update_norm=False``
(``--freeze-norm``) keeps the start's, as anchored DDPG keeps the clone's.

Stiff contact makes a few envs' backward signal explode: in a CPU window whose median env
sent back a state cotangent of norm ~1 per step, one env's reached 1e14 across a touchdown,
and after the global clip of the actor's gradient that one env sets its direction.
``state_grad_clip`` bounds each env's state cotangent per control step (SHAC itself has
no such bound). Every window logs the cotangents' median,
maximum and the share clipped (``state_grad_*`` in ``apg.csv``), read through
:func:`clip_rows`'s probes, whether the bound is on or not.

Broken physics is never learned from: a window in which any env reached a non-finite or
implausible state updates neither the actor (its gradient is not trusted, and is usually
NaN) nor the normaliser, and its broken steps are left out of V's targets; both are
counted in ``apg.csv`` (``broken``, ``skipped``). A window whose gradient overflowed
(finite physics, an infinite or NaN slope: windows longer than ~0.3 s, or a hop and its
touchdown, RESULTS.md) is skipped and counted the same way.

Outputs in ``--out``: ``apg.json`` (the settings), ``apg.csv`` (one row per iteration and
seed), ``config.yaml`` (the TrainConfig the actor and env come from, one row per seed),
the policy checkpoints ``apg`` (the actor of every seed and its normaliser at the last
checkpoint; ``python -m mjx_posture.evaluate --run OUT --checkpoint apg``) and
``apg_best`` (each seed's actor at the checkpoint after which its training episodes had
stood longest, :class:`BestTracker`), and ``checkpoints/latest`` (the whole learner state
by name, for ``--resume``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from flax import struct


@dataclasses.dataclass(frozen=True)
class APGConfig:
    """SHAC's settings (defaults near Xu et al.'s for their humanoid, sized for a CPU)."""

    envs: int = 32  # parallel envs per seed
    horizon: int = 32  # control steps per window (the gradient's reach: 0.32 s)
    gamma: float = 0.99
    lam: float = 0.95  # TD(lambda) of V's targets
    actor_lr: float = 2e-3
    value_lr: float = 2e-3
    betas: tuple = (0.9, 0.999)  # Adam's, actor and V (SHAC's humanoids: 0.7, 0.95)
    grad_clip: float = 1.0  # global norm of the actor's gradient
    value_iters: int = 16  # Adam steps on V per window
    value_batches: int = 4  # minibatches the window's samples are split into
    value_sizes: tuple = (256, 256)
    target_alpha: float = 0.2  # target V <- alpha target + (1 - alpha) V, each window
    remat: bool = True  # recompute each control step in the backward pass (memory)
    bootstrap: bool = True  # V closes the windows in the actor's loss; False: plain truncated APG
    # Update the observation normaliser after each window. Off: it stays the start's
    # (a fine-tuned clone keeps its own; under noise its statistics would move, RESULTS.md).
    update_norm: bool = True
    value_warmup: int = 0  # first windows in which only V learns (the actor, e.g. a clone, waits for it)
    # Largest norm of each env's state cotangent (d future return / d state) carried back
    # into a control step; 0: unbounded. One touchdown's stiff contact then cannot
    # dominate the window's gradient (the forward pass is untouched).
    state_grad_clip: float = 0.0

    def validate(self):
        def need(ok, field, what):
            if not ok:
                raise ValueError(f"apg.{field}: {what} (got {getattr(self, field)!r})")
        need(self.envs >= 1, "envs", "must be >= 1")
        need(self.horizon >= 1, "horizon", "must be >= 1")
        need(0.0 < self.gamma <= 1.0, "gamma", "must be in (0, 1]")
        need(0.0 <= self.lam <= 1.0, "lam", "must be in [0, 1]")
        need(self.actor_lr > 0, "actor_lr", "must be > 0")
        need(self.value_lr > 0, "value_lr", "must be > 0")
        need(self.grad_clip > 0, "grad_clip", "must be > 0")
        need(len(self.betas) == 2 and all(0.0 <= float(b) < 1.0 for b in self.betas), "betas",
             "must be two numbers in [0, 1) (Adam's b1, b2)")
        need(self.value_iters >= 1, "value_iters", "must be >= 1")
        need(self.value_batches >= 1 and (self.envs * self.horizon) % self.value_batches == 0,
             "value_batches", f"must be >= 1 and divide envs x horizon = {self.envs * self.horizon}")
        need(len(self.value_sizes) >= 1 and all(int(s) >= 1 for s in self.value_sizes),
             "value_sizes", "must be one or more positive layer widths")
        need(0.0 <= self.target_alpha < 1.0, "target_alpha", "must be in [0, 1)")
        need(self.state_grad_clip >= 0.0, "state_grad_clip", "must be >= 0 (0: off)")
        need(self.value_warmup >= 0, "value_warmup", "must be >= 0 windows")


@struct.dataclass
class APGState:
    actor: Any
    actor_opt: Any
    value: Any
    value_target: Any
    value_opt: Any
    norm: Any  # mjx_posture.learn.ddpg.Normalizer
    envs: Any  # EnvState of the ``envs`` envs, carried from window to window
    key: Any
    iteration: Any
    env_steps: Any
    skipped: Any  # windows whose actor update was skipped (broken env or non-finite gradient), all so far


def lambda_returns(reward, value_next, terminated, truncated, gamma, lam):
    """TD(lambda) returns over a window, (T, N) each; ``value_next`` is V of the state
    each step ends in (before a reset). A fall ends the return; a truncation, and the
    window's last step, bootstrap from ``value_next``."""
    import jax
    import jax.numpy as jnp

    def back(g_next, x):
        r, v, term, trunc = x
        cut = jnp.maximum(term, trunc)
        g = r + gamma * (1.0 - term) * jnp.where(cut > 0.5, v, (1.0 - lam) * v + lam * g_next)
        return g, g

    last = value_next[-1]  # the window's end: a one-step target there
    _, g = jax.lax.scan(back, last, (reward, value_next, terminated, truncated), reverse=True)
    return g


def clip_rows(tree, max_norm: float, probe=None):
    """The identity in the forward pass; in the backward pass each row's cotangent (the
    leading axis: one env) is scaled to a global norm of at most ``max_norm`` (``inf``:
    left as it is), over every floating leaf of ``tree`` (integer leaves have no
    cotangent and pass). With ``probe`` (zeros, one per row) the result is ``(tree,
    probe)`` and the cotangent of ``probe`` is each row's norm before the clip: the
    gradient with respect to the probes reads the backward signal without changing it."""
    import jax
    import jax.numpy as jnp

    def inexact(x):
        return jnp.issubdtype(x.dtype, jnp.inexact)

    def clipped(g):
        leaves = [x for x in jax.tree_util.tree_leaves(g) if inexact(x)]
        norm = jnp.sqrt(sum(jnp.sum(jnp.square(x.reshape(x.shape[0], -1)), axis=1) for x in leaves))
        scale = jnp.where(norm > max_norm, max_norm / jnp.where(norm > 0, norm, 1.0), 1.0)
        rows = lambda x: x * scale.reshape((-1,) + (1,) * (x.ndim - 1)).astype(x.dtype)  # noqa: E731
        return jax.tree_util.tree_map(lambda x: rows(x) if inexact(x) else x, g), norm

    @jax.custom_vjp
    def ident(t, p):
        return t, p

    def fwd(t, p):
        return (t, p), None

    def bwd(_, g):
        ct, norm = clipped(g[0])
        return ct, norm.astype(g[1].dtype)

    ident.defvjp(fwd, bwd)
    if probe is None:
        leaf = next(x for x in jax.tree_util.tree_leaves(tree) if inexact(x))
        return ident(tree, jnp.zeros(leaf.shape[:1], leaf.dtype))[0]
    return ident(tree, probe)


class SHAC:
    """The learner: ``init_seeds`` and ``iterations`` (one window, every seed, one call)."""

    def __init__(self, env, agent, cfg: APGConfig):
        import flax.linen as nn
        import jax
        import jax.numpy as jnp
        import optax

        from mjx_posture.learn.networks import MLP

        cfg.validate()
        self.env, self.agent, self.cfg = env, agent, cfg
        self.value_net = nn.Sequential([MLP(tuple(int(s) for s in cfg.value_sizes), "relu"),
                                        nn.Dense(1)])
        b1, b2 = (float(b) for b in cfg.betas)
        self.actor_tx = optax.chain(optax.clip_by_global_norm(cfg.grad_clip),
                                    optax.adam(cfg.actor_lr, b1=b1, b2=b2))
        self.value_tx = optax.adam(cfg.value_lr, b1=b1, b2=b2)
        N, T = cfg.envs, cfg.horizon
        step = jax.vmap(env.step)

        def value(params, norm, obs):
            return self.value_net.apply({"params": params}, norm(obs))[..., 0]

        def control(actor, norm, s):
            new = step(s, agent.policy(actor, norm, s.obs))
            return new

        control_step = jax.checkpoint(control) if cfg.remat else control

        clip = cfg.state_grad_clip if cfg.state_grad_clip > 0 else float("inf")

        def window(actor, st, probes=None):
            """The actor's loss over one window, and what V and the log need. The gradient
            with respect to ``probes`` ((horizon, envs) zeros) is the norm of each env's
            state cotangent after each step, before ``state_grad_clip``."""
            def body(carry, probe):
                s, disc, acc, total = carry
                out = control_step(actor, st.norm, s)
                # The carried state's cotangent bounds what later steps send back through
                # this one; this step's own reward and bootstrap reach its physics unclipped.
                new, _ = clip_rows(out, clip, probe)
                info = out.info
                broken = ((info["nonfinite"] + info["implausible"])
                          > (s.info["nonfinite"] + s.info["implausible"]))
                term, trunc = info["terminated"], info["truncated"]
                r = jnp.where(broken, 0.0, out.reward)
                v_next = value(st.value_target, st.norm, info["final_obs"])
                v_next = jnp.where(broken, 0.0, v_next)
                boot = v_next if cfg.bootstrap else 0.0
                acc = acc + disc * r
                done = new.done > 0.5
                total = total + jnp.where(done, acc + disc * cfg.gamma * trunc * boot, 0.0)
                acc = jnp.where(done, 0.0, acc)
                disc = jnp.where(done, 1.0, disc * cfg.gamma)
                rec = dict(obs=s.obs, reward=jax.lax.stop_gradient(r),
                           value_next=jax.lax.stop_gradient(v_next), terminated=term,
                           truncated=trunc, broken=broken, done=done,
                           standing=new.metrics["standing_time"],
                           episode_return=new.metrics["episode_return"])
                return (new, disc, acc, total), rec

            zero = jnp.zeros(N)
            if probes is None:
                probes = jnp.zeros((T, N))
            (s, disc, acc, total), rec = jax.lax.scan(
                body, (st.envs, jnp.ones(N), zero, zero), probes)
            # Episodes still running: the rest of their return is V's.
            if cfg.bootstrap:
                total = total + disc * value(st.value_target, st.norm, s.obs)
            total = total + acc
            loss = -jnp.sum(total) / (N * T)
            return loss, (jax.lax.stop_gradient(s), rec)

        def fit_value(st, rec, key):
            tgt = lambda_returns(rec["reward"], rec["value_next"], rec["terminated"],
                                 rec["truncated"], cfg.gamma, cfg.lam)
            ok = ~rec["broken"]
            obs = rec["obs"].reshape(N * T, -1)
            tgt = jnp.where(ok, tgt, 0.0).reshape(-1)
            w = ok.reshape(-1).astype(jnp.float32)
            B = N * T // cfg.value_batches

            def loss_fn(params, idx):
                v = value(params, st.norm, obs[idx])
                return jnp.sum(w[idx] * (v - tgt[idx]) ** 2) / jnp.maximum(jnp.sum(w[idx]), 1.0)

            def one(c, k):
                params, opt = c
                idx = jax.random.permutation(k, N * T)[:B]
                l, g = jax.value_and_grad(loss_fn)(params, idx)
                upd, opt = self.value_tx.update(g, opt, params)
                return (optax.apply_updates(params, upd), opt), l

            (params, opt), losses = jax.lax.scan(
                one, (st.value, st.value_opt), jax.random.split(key, cfg.value_iters))
            return params, opt, jnp.mean(losses), jnp.sum(w * tgt) / jnp.maximum(jnp.sum(w), 1.0)

        def iteration(st: APGState):
            key, k_val = jax.random.split(st.key)
            (loss, (envs, rec)), (grad, state_grad) = jax.value_and_grad(
                window, argnums=(0, 2), has_aux=True)(st.actor, st, jnp.zeros((T, N)))
            gnorm = optax.global_norm(grad)
            broken = jnp.sum(rec["broken"].astype(jnp.int32))
            trust = (broken == 0) & jnp.isfinite(gnorm) & jnp.isfinite(loss)
            upd, opt = self.actor_tx.update(grad, st.actor_opt, st.actor)
            new_actor = optax.apply_updates(st.actor, upd)
            pick = lambda ok, new, old: jax.tree_util.tree_map(  # noqa: E731
                lambda a, b: jnp.where(ok, a, b), new, old)
            learn = trust & (st.iteration >= cfg.value_warmup)
            actor, actor_opt = pick(learn, new_actor, st.actor), pick(learn, opt, st.actor_opt)
            value_p, value_opt, value_loss, target_mean = fit_value(st, rec, k_val)
            a = cfg.target_alpha
            value_target = jax.tree_util.tree_map(lambda t, v: a * t + (1 - a) * v,
                                                  st.value_target, value_p)
            norm = pick(trust, st.norm.update(rec["obs"]), st.norm) if cfg.update_norm else st.norm
            ended = rec["done"]
            n_end = jnp.sum(ended.astype(jnp.float32))

            def mean_at_end(x):
                return jnp.sum(jnp.where(ended & ~rec["broken"], x, 0.0)) / jnp.maximum(
                    jnp.sum((ended & ~rec["broken"]).astype(jnp.float32)), 1.0)

            stats = dict(episodes=n_end, standing_time_mean=mean_at_end(rec["standing"]),
                         episode_return_mean=mean_at_end(rec["episode_return"]),
                         falls=jnp.sum(rec["terminated"] * ~rec["broken"]),
                         truncations=jnp.sum(rec["truncated"]), broken=broken,
                         actor_loss=loss, grad_norm=gnorm, value_loss=value_loss,
                         state_grad_median=jnp.median(state_grad), state_grad_max=jnp.max(state_grad),
                         state_grad_clipped=jnp.mean((state_grad > clip).astype(jnp.float32)),
                         value_mean=jnp.mean(value(value_p, norm, rec["obs"])),
                         target_mean=target_mean,
                         reward_mean=jnp.sum(jnp.where(rec["broken"], 0.0, rec["reward"])) / (N * T))
            new = st.replace(actor=actor, actor_opt=actor_opt, value=value_p,
                             value_target=value_target, value_opt=value_opt, norm=norm,
                             envs=envs, key=key, iteration=st.iteration + 1,
                             env_steps=st.env_steps + N * T,
                             skipped=st.skipped + (~trust).astype(jnp.int32))
            return new, stats

        self.value = value
        self.window = jax.jit(window)
        self.iteration = jax.jit(iteration, donate_argnums=0)
        self.iterations = jax.jit(jax.vmap(iteration), donate_argnums=0)

    def init(self, key, actor=None, norm=None, warmup_steps: int = 100) -> APGState:
        """A learner from a fresh actor (or ``actor``); the normaliser from ``norm``, else
        from ``warmup_steps`` steps of the start actor in the envs (which then go on from
        fresh resets)."""
        import jax
        import jax.numpy as jnp

        from mjx_posture.learn.ddpg import Normalizer
        from mjx_posture.sim.rollouts import rollout

        k_net, k_val, k_env, k_warm, key = jax.random.split(key, 5)
        if actor is None:
            actor = self.agent.init(k_net).actor
        envs = jax.vmap(self.env.reset)(jax.random.split(k_env, self.cfg.envs))
        if norm is None:
            identity = Normalizer.create(self.env.observation_size)
            _, obs = rollout(self.env, lambda p, o, k: self.agent.policy(p, identity, o), actor,
                             k_warm, self.cfg.envs, warmup_steps, keep=lambda t: t.next.obs)
            norm = identity.update(jnp.concatenate([envs.obs[None], obs]))
        dummy = jnp.zeros((1, self.env.observation_size))
        value = self.value_net.init(k_val, dummy)["params"]
        z = lambda: jnp.zeros((), jnp.int32)  # noqa: E731
        target = jax.tree_util.tree_map(jnp.copy, value)  # its own buffers: states are donated
        return APGState(actor, self.actor_tx.init(actor), value, target, self.value_tx.init(value),
                        norm, envs, key, z(), z(), z())

    def init_seeds(self, seeds, actor=None, norm=None, warmup_steps: int = 100) -> APGState:
        import jax
        import jax.numpy as jnp

        states = [self.init(jax.random.PRNGKey(s), actor, norm, warmup_steps) for s in seeds]
        return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
