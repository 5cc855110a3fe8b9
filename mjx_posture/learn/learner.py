"""The compiled training loop: one ``lax.scan`` chunk of DDPG iterations on the device.

:func:`build` returns a :class:`Learner` of pure functions the trainer compiles:
``init(key)`` makes a seed's :class:`~mjx_posture.learn.learner_state.LearnerState`;
``chunk(state, plan, hp, sources)`` runs ``chunk_steps`` iterations, each (1) acting in
``num_envs`` environments with exploration noise, (2) stepping them (auto-reset), (3)
writing the transitions to the device replay buffer, (4) doing ``updates_per_step``
masked DDPG updates, and (5) tracking the paper's checkpoint-selection rules and the
diagnostics (:mod:`mjx_posture.learn.diagnostics`) at every episode end; then (6) it runs the
stage machine: a stage whose budget is spent ends, and the next begins from its
``init_from`` (:class:`~mjx_posture.learn.schedule.StagePlan`), all as traced selects, so the
host only reports and writes checkpoints. ``hp`` (:class:`~mjx_posture.sweep.HParams`)
holds the agent's numeric DDPG settings as traced values; the trainer vmaps
``num_seeds`` agents, times the variants of a sweep (:mod:`mjx_posture.sweep`), side by
side. :func:`make_mesh` and :func:`carry_shardings` place the state on several devices.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

class Learner(NamedTuple):
    """What :func:`build` returns: the env and the agent, the pure functions to compile
    (one agent's; the trainer vmaps them) and the stage plan they take."""

    env: Any
    agent: Any  # ddpg.DDPG
    init: Callable  # init(key, ts=None) -> LearnerState (ts: init_agent(key), made beforehand)
    # init_agent(key) -> the agent's TrainState init(key) starts from. Its own program
    # depends on the networks only, so trainers of other configs load it from the
    # compilation cache (the parameter initialisers are most of init's compile time).
    init_agent: Callable
    # chunk(state, plan, hp, sources) -> (state, stats, ends): cfg.chunk_steps iterations,
    # then the stage machine. The plan is data (not vmapped): runs that differ only in
    # their stages' budgets and trained parts share one program. ``sources``:
    # {str(stage): Policy} of the stages that start from another run's checkpoint
    # (RUN_DIR:NAME). ``ends``: the policy and the best points as they were before the
    # stage machine moved (what the host checkpoints).
    chunk: Callable
    start: Callable  # start(state, policy) -> state: begin the first stage from a Policy
    plan: Any  # schedule.StagePlan: the stages the chunk steps through


def build(cfg, env=None, mesh=None) -> Learner:
    """Build the :class:`Learner` of a TrainConfig.

    ``env`` overrides the posture env (any object with the same interface, e.g.
    :class:`toy_env.PointReach`). With a ``mesh`` (axis ``"dev"``), each gradient
    batch is constrained to be split over the devices, so gradients are computed
    data-parallel and summed by XLA; envs and replay rows are sharded by the caller.
    """
    import jax
    import jax.numpy as jnp
    from mjx_posture.learn import diagnostics, replay, schedule
    from mjx_posture import sweep as sw
    from mjx_posture.learn.ddpg import DDPG
    from mjx_posture.sim.env import OBS_GROUPS, make_env
    from mjx_posture.learn.learner_state import Best, LearnerState, Policy

    if env is None:
        env = make_env(cfg.env, auto_reset=True)
        obs_groups = OBS_GROUPS
    else:
        obs_groups = env.obs_groups
    agent = DDPG(cfg.ddpg, cfg.network, obs_groups, env.observation_size, env.action_size,
                 anchored=sw.needs_anchor(cfg))
    n_env = cfg.num_envs
    K = cfg.network.num_policies
    U = cfg.ddpg.updates_per_step
    bs = cfg.ddpg.batch_size
    vstep = jax.vmap(env.step)
    vreset = jax.vmap(env.reset)
    neg = jnp.asarray(-jnp.inf, jnp.float32)
    smoothing = sw.needs_target_noise(cfg)
    n_step = sw.max_n_step(cfg)  # > 1: the buffer stores episode ends, samples sum n steps

    def constrain_batch(batch):
        if mesh is None:
            return batch
        from jax.sharding import NamedSharding, PartitionSpec as P

        return jax.tree_util.tree_map(
            lambda x: jax.lax.with_sharding_constraint(x, NamedSharding(mesh, P("dev"))), batch)

    def init_agent(key):
        return agent.init(jax.random.split(key, 3)[0])

    def init(key, ts=None):
        _, k_env, k_loop = jax.random.split(key, 3)
        ts = init_agent(key) if ts is None else ts
        env_state = vreset(jax.random.split(k_env, n_env))

        def fresh_best():
            return Best(neg, ts.actor, ts.norm, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))

        return LearnerState(ts=ts, env=env_state,
                     buffer=replay.init(cfg.ddpg.buffer_size, n_env, env.observation_size,
                                        env.action_size, episode_ends=n_step > 1),
                     noise=jnp.zeros((n_env, env.action_size)), key=k_loop,
                     iterations=jnp.zeros((), jnp.int32), stage=jnp.zeros((), jnp.int32),
                     stage_start_episodes=jnp.zeros((), jnp.int32),
                     stage_start_iterations=jnp.zeros((), jnp.int32),
                     finished=jnp.zeros((), bool), stage_updates=jnp.zeros((), jnp.int32),
                     episodes=jnp.zeros((), jnp.int32), ring=jnp.full((10,), neg),
                     best={n: fresh_best() for n in ("reward", "mean10", "median10")},
                     mc=diagnostics.MonteCarlo.create(n_env))

    plan0 = schedule.StagePlan.from_config(cfg)
    n_stages = len(cfg.stages)
    own_rules = {i: schedule.own_init_rule(cfg, i) for i in range(1, n_stages)}

    def load(ts, policy, take):
        """Where ``take``: the actor, its target, its anchor (ddpg.anchor_weight) and the
        normaliser become ``policy``'s. (The target too: bootstrapping through another
        policy's target would value the wrong behaviour.)"""
        sel = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(take, a, b), new, old)  # noqa: E731
        return ts.replace(actor=sel(policy.actor, ts.actor), actor_target=sel(policy.actor, ts.actor_target),
                          anchor=sel(policy.actor, ts.anchor), norm=sel(policy.norm, ts.norm))

    def start(carry, policy):
        return carry.replace(ts=load(carry.ts, policy, jnp.asarray(True)))

    def advance(carry, plan, sources):
        """The stage machine, after each chunk: a stage whose budget is spent ends; the
        next one begins (its best points and episode window forgotten, its ``init_from``
        loaded), or the agent is finished."""
        over, out_of_steps = schedule.stage_over(
            plan, carry.stage, carry.episodes - carry.stage_start_episodes,
            carry.iterations - carry.stage_start_iterations, carry.iterations)
        ending = ~carry.finished & (over | out_of_steps)
        finish = ending & (out_of_steps | (carry.stage + 1 >= n_stages))
        enter = ending & ~finish
        nxt = carry.stage + 1
        ts, missing = carry.ts, jnp.zeros((), bool)
        for i, st in enumerate(cfg.stages[1:], start=1):
            if not st.init_from:
                continue
            take = enter & (nxt == i)
            rule = own_rules[i]
            if rule is None:  # another run's checkpoint, loaded by the host beforehand
                ts = load(ts, sources[str(i)], take)
                continue
            b = carry.best[rule]  # the previous stage's best point (not yet forgotten)
            found = b.value > neg
            missing = missing | (take & ~found)  # no episode ended: go on from the current actor
            ts = load(ts, Policy(b.actor, b.norm), take & found)
        keep = lambda new, old: jnp.where(enter, new, old)  # noqa: E731
        best = {n: b.replace(value=keep(neg, b.value)) for n, b in carry.best.items()}
        carry = carry.replace(
            ts=ts, best=best, ring=jnp.where(enter, jnp.full((10,), neg), carry.ring),
            stage_updates=keep(0, carry.stage_updates), stage=keep(nxt, carry.stage),
            stage_start_episodes=keep(carry.episodes, carry.stage_start_episodes),
            stage_start_iterations=keep(carry.iterations, carry.stage_start_iterations),
            finished=carry.finished | finish)
        return carry, dict(stage_ended=ending, init_missing=missing)

    def track(carry, done, ret, ts, enabled):
        n_done = jnp.sum(done.astype(jnp.int32))
        order = jnp.cumsum(done.astype(jnp.int32)) - 1
        keep = done & (order >= n_done - 10)
        pos = jnp.where(keep, (carry.episodes + order) % 10, 10)
        ring = carry.ring.at[pos].set(ret, mode="drop")
        episodes = carry.episodes + n_done
        any_done = n_done > 0
        full = episodes >= 10
        values = dict(reward=jnp.max(jnp.where(done, ret, neg)),
                      mean10=jnp.where(full, jnp.mean(ring), neg),
                      median10=jnp.where(full, jnp.median(ring), neg))
        best = {}
        for name, b in carry.best.items():
            better = enabled & any_done & (values[name] > b.value)
            cand = Best(values[name], ts.actor, ts.norm, episodes, carry.iterations * n_env)
            best[name] = jax.tree_util.tree_map(lambda x, y: jnp.where(better, x, y), cand, b)
        return ring, episodes, best

    def iteration(carry, spec, hp):
        key, k_act, k_upd = jax.random.split(carry.key, 3)
        ts = carry.ts
        obs = carry.env.obs
        obs_first = carry.env.info["steps"] == 0  # this step begins an episode
        warm = carry.iterations * n_env < hp.warmup_steps
        action, noise, weights = agent.explore(ts, obs, carry.noise, k_act, warm, details=True, hp=hp)
        q_now = agent.q_value(ts, obs, action)
        env_state = vstep(carry.env, action)
        done = env_state.done > 0.5
        # A step that ended in a broken state (non-finite or implausible, which the env
        # also ends and resets) must never reach the learner: it is stored weightless
        # and zeroed, left out of the episode statistics, and counted per seed.
        nonfinite = env_state.info["nonfinite"] - carry.env.info["nonfinite"]
        implausible = env_state.info["implausible"] - carry.env.info["implausible"]
        fields = (obs, action, env_state.reward[:, None], env_state.info["final_obs"])
        finite = jnp.all(jnp.concatenate([jnp.isfinite(x) for x in fields], axis=1), axis=1)
        nonfinite = jnp.maximum(nonfinite, (~finite).astype(nonfinite.dtype))
        broken = (nonfinite + implausible) > 0
        trans = replay.Transition(obs, action, env_state.reward, env_state.info["final_obs"],
                                  env_state.info["terminated"], (~broken).astype(jnp.float32),
                                  last=done.astype(jnp.float32) if n_step > 1 else None)
        trans = jax.tree_util.tree_map(
            lambda x: jnp.where(broken.reshape((-1,) + (1,) * (x.ndim - 1)), jnp.zeros_like(x), x),
            trans)
        done = done & ~broken
        # This iteration's batches come from the buffer as it was before this row,
        # drawn at once outside the update loop: a buffer captured by the loop (or the
        # cond) becomes one of its operands, which makes XLA copy it every iteration.
        batches, buffer = replay.sample_then_insert(carry.buffer, k_upd, U * bs, trans,
                                                    n_step, hp.gamma, hp.n_step)
        batches = jax.tree_util.tree_map(lambda x: x.reshape((U, bs) + x.shape[1:]), batches)
        learn = spec.enabled
        if cfg.network.normalize_obs:
            # Frozen with the observers and the critic (schedule.normalizer_trains). It sees
            # the observations acted on (always finite: a broken env was reset), not the
            # zeroed replay rows.
            learn_norm = learn & schedule.normalizer_trains(spec)
            ts = ts.replace(norm=jax.tree_util.tree_map(
                lambda a, b: jnp.where(learn_norm, a, b), ts.norm.update(obs), ts.norm))
        noise = jnp.where(done[:, None], 0.0, noise)
        can_update = (carry.buffer.size >= bs) & ~warm & learn

        tgt_keys = None  # TD3's target-policy noise; the paper's DDPG draws nothing here
        if smoothing:  # off the main stream: an agent's other draws do not depend on it
            tgt_keys = jax.random.split(jax.random.fold_in(k_upd, 1), U)

        actives = schedule.active_policy(spec, carry.stage_updates + jnp.arange(U), K)
        ts, losses = agent.update_many(ts, batches, spec, actives, tgt_keys, hp,
                                       prepare=constrain_batch, enabled=can_update)
        n_upd = U * can_update.astype(jnp.int32)
        ret = env_state.metrics["episode_return"]
        standing = env_state.metrics["standing_time"]
        carry = carry.replace(ts=ts, env=env_state, buffer=buffer, noise=noise, key=key,
                              iterations=carry.iterations + 1,
                              stage_updates=carry.stage_updates + n_upd)
        ring, episodes, best = track(carry, done, ret, ts, learn)
        fell = done & (env_state.info["terminated"] > 0.5)
        mc, diag = diagnostics.step_stats(
            carry.mc, obs_first, q_now, env_state.reward * hp.reward_scale, fell, ~broken, action,
            weights, env_state.metrics, hp.gamma)
        carry = carry.replace(ring=ring, episodes=episodes, best=best, mc=mc)
        stats = dict(
            episodes=jnp.sum(done.astype(jnp.int32)),
            return_sum=jnp.sum(jnp.where(done, ret, 0.0)),
            return_max=jnp.max(jnp.where(done, ret, neg)),
            standing_sum=jnp.sum(jnp.where(done, standing, 0.0)),
            standing_max=jnp.max(jnp.where(done, standing, 0.0)),
            updates=n_upd, **losses,
            nonfinite=jnp.sum(nonfinite).astype(jnp.int32),
            implausible=jnp.sum(implausible).astype(jnp.int32),
            **diag,
        )
        return carry, stats

    def in_form(carry, form, actor_form):
        """The carry with its agent state and its best points' actors in another form."""
        return carry.replace(ts=form(carry.ts), best={n: b.replace(actor=actor_form(b.actor))
                                                      for n, b in carry.best.items()})

    def chunk(carry, plan, hp, sources):
        spec = plan.spec(carry.stage, carry.finished)
        # The iterations carry the networks in the update layout's form (one vector each
        # with ddpg.flat_updates), so that no control step joins and splits the trees.
        A = agent.actor_layout
        carry = in_form(carry, agent.to_layout, A.ravel)
        carry, stats = jax.lax.scan(lambda c, _: iteration(c, spec, hp), carry, None,
                                    length=cfg.chunk_steps)
        carry = in_form(carry, agent.to_trees, A.unravel)
        summed = {k: jnp.sum(v, axis=0) for k, v in stats.items()
                  if k not in ("return_max", "standing_max")}
        summed["return_max"] = jnp.max(stats["return_max"])
        summed["standing_max"] = jnp.max(stats["standing_max"])
        summed["active_policy"] = schedule.active_policy(spec, carry.stage_updates, K)
        summed["iterations"] = carry.iterations
        summed["total_episodes"] = carry.episodes
        summed["total_updates"] = carry.ts.updates
        summed["stage"] = carry.stage  # the stage this chunk trained
        summed["stage_episodes"] = carry.episodes - carry.stage_start_episodes
        summed["stage_iterations"] = carry.iterations - carry.stage_start_iterations
        for name, b in carry.best.items():
            summed[f"best_{name}"] = b.value
            summed[f"best_{name}_episode"] = b.episode
        ends = dict(policy=Policy(carry.ts.actor, carry.ts.norm), best=carry.best)
        carry, flags = advance(carry, plan, sources)
        summed.update(flags, finished=carry.finished)
        return carry, summed, ends

    return Learner(env, agent, init, init_agent, chunk, start, plan0)


def make_mesh(devices: int | None, num_envs: int, batch_size: int):
    """The training mesh (:func:`mjx_posture.devices.mesh`) or None for one device: envs,
    replay rows and gradient batches are split, so both sizes must divide."""
    from mjx_posture import devices as dv

    split = dict(num_envs=num_envs, **{"ddpg.batch_size": batch_size})
    return dv.mesh(dv.default_count(**split) if devices is None else devices, **split)


def carry_shardings(carry_shape, mesh):
    """Shardings of the training carry: envs, exploration noise and replay rows split
    over the env axis; networks, optimizer states and counters replicated."""
    import jax
    from jax.sharding import NamedSharding, PartitionSpec as P

    rep = NamedSharding(mesh, P())
    env_axis = NamedSharding(mesh, P(None, "dev"))  # (seed, env, ...)
    replay_axis = NamedSharding(mesh, P(None, None, "dev"))  # (seed, row, env, ...)
    sh = jax.tree_util.tree_map(lambda _: rep, carry_shape)
    sh = sh.replace(env=jax.tree_util.tree_map(lambda _: env_axis, carry_shape.env),
                    noise=env_axis,
                    buffer=sh.buffer.replace(data=jax.tree_util.tree_map(
                        lambda _: replay_axis, carry_shape.buffer.data)))
    return sh
