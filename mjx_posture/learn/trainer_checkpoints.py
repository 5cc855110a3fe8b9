"""The trainer's checkpoints: what :class:`mjx_posture.learn.trainer.Trainer` writes and reads.

``latest`` (the whole learner state, its stage machine included, for ``--resume``),
the policy checkpoints ``best_*`` (the paper's selection rules, per stage) and
``stage_<name>_end``, and the warm start of a stage from a policy checkpoint
(``init_from``). The files themselves are :mod:`mjx_posture.learn.checkpoint`'s.
"""

from __future__ import annotations

import numpy as np


class TrainerCheckpoints:
    """Checkpoint methods of :class:`~mjx_posture.learn.trainer.Trainer`, a mixin: they use its
    ``cfg``, ``out``, ``num_agents``, ``chunk_index``, ``saved_best``, ``stage_end_trees``
    and :meth:`~mjx_posture.learn.trainer.Trainer.place`."""

    def _meta(self, **kw):
        from mjx_posture import config as cfgmod

        return dict(kw, num_seeds=self.cfg.num_seeds, num_agents=self.num_agents, run=self.cfg.name,
                    config=cfgmod.to_dict(self.cfg))

    # ------------------------------------------------------------------ checkpoints
    def save_latest(self, carry):
        """The whole learner state by name (its stage machine included), and the host's
        record of the checkpoints already written."""
        from mjx_posture.learn import checkpoint as ck
        from mjx_posture.learn import learner_state as ls

        host = dict(chunk_index=self.chunk_index, saved_best=dict(self.saved_best))
        ck.save(self.out, "latest", ls.to_named(carry), self._meta(host=host, layout=ls.LAYOUT),
                step=self.chunk_index)

    def restore_latest(self, template):
        import jax

        from mjx_posture.learn import checkpoint as ck
        from mjx_posture.learn import learner_state as ls

        tree, meta = ck.load(self.out, "latest")
        if meta.get("layout") != ls.LAYOUT:
            raise ck.CheckpointError(
                f"{self.out / 'checkpoints' / 'latest'}: learner-state layout "
                f"{meta.get('layout', 'flat leaf_NNNN (mjx_posture <= stop 8)')}, this version "
                f"resumes only {ls.LAYOUT!r}; start a new run (its policy checkpoints still "
                "load for evaluation) or resume with the version that wrote it")
        try:
            restored = ls.from_named(tree, template)
        except ls.LayoutError as e:
            raise ck.CheckpointError(f"{self.out / 'checkpoints' / 'latest'}: {e}") from None
        carry = self.place(jax.device_put(restored))
        h = meta["host"]
        self.chunk_index = h["chunk_index"]
        self.saved_best = {k: list(v) for k, v in h["saved_best"].items()}
        for name in ck.available(self.out):
            if name.startswith("stage_") and name.endswith("_end"):
                self.stage_end_trees[name] = ck.load(self.out, name)
        return carry

    def save_bests(self, best, stats):
        """Write the ``best_*`` checkpoints (of the stage each agent trained in this chunk)
        whose episode index moved since the last save. ``best``: rule -> Best, as the
        chunk left it before the stage machine moved."""
        from mjx_posture.learn import checkpoint as ck
        from mjx_posture.learn import schedule

        groups = {}
        for st in sorted({int(x) for x in np.asarray(stats["stage"])}):
            for n in schedule.selection_rules(self.cfg.stages[st]):
                groups[schedule.checkpoint_prefix(self.cfg, st) + f"best_{n}"] = (st, n)
        for ck_name, (st, n) in groups.items():
            episodes = [int(x) for x in np.asarray(stats[f"best_{n}_episode"])]
            values = [float(x) for x in np.asarray(stats[f"best_{n}"])]
            prev = self.saved_best.get(ck_name)
            if prev == episodes or all(np.isneginf(values)):
                continue
            ck.save(self.out, ck_name, ck.policy_tree(best[n].actor, best[n].norm),
                    self._meta(rule=n, stage=self.cfg.stages[st].name, value=values,
                               episode=episodes),
                    step=self.chunk_index)
            self.saved_best[ck_name] = episodes

    def save_stage_end(self, policy, stats, seed):
        """``stage_<name>_end`` with a slot per agent (agents finish stages at different
        times). ``policy``: the actors and normalisers as the stage left them."""
        import jax

        from mjx_posture.learn import checkpoint as ck

        stage_i = int(np.asarray(stats["stage"])[seed])
        name = f"stage_{self.cfg.stages[stage_i].name}_end"
        tree = ck.policy_tree(policy.actor, policy.norm)
        old = self.stage_end_trees.get(name)
        S = self.num_agents
        merged, meta = old if old is not None else (tree, dict(seed_done=[False] * S, env_steps=[0] * S))
        done, env_steps = list(meta["seed_done"]), list(meta["env_steps"])
        merged = jax.tree_util.tree_map(
            lambda a, b: np.concatenate([np.asarray(a[:seed]), np.asarray(b[seed:seed + 1]),
                                         np.asarray(a[seed + 1:])]), merged, tree)
        done[seed] = True
        env_steps[seed] = int(np.asarray(stats["iterations"])[seed]) * self.cfg.num_envs
        meta = self._meta(stage=self.cfg.stages[stage_i].name, seed_done=done, env_steps=env_steps)
        ck.save(self.out, name, merged, meta, step=self.chunk_index)
        self.stage_end_trees[name] = (merged, meta)

    # ------------------------------------------------------------------ warm starts
    def policy_rows(self, name):
        """Another run's policy checkpoint (``RUN_DIR:NAME``, e.g. a cloned actor,
        ``runs/bc:imitation``) or a shipped agent (``pretrained:NAME``, e.g.
        ``pretrained:clone_es``) as a :class:`~mjx_posture.learn.learner_state.Policy` with
        a row per agent, on the devices. A checkpoint of one agent fills every row; one of
        several gives each agent its own (by seed index, for every variant of a sweep,
        when it has ``num_seeds`` rows). With ``network.per_muscle_coordination`` an actor
        whose coordinator gives one weight per sub-policy starts as the per-muscle actor
        of the same action (:func:`~mjx_posture.learn.networks.per_muscle_coordinator`)."""
        import jax

        from mjx_posture.learn import checkpoint as ck
        from mjx_posture.learn.learner_state import Policy

        actor, norm = ck.load_policy_params(name)
        if self.cfg.network.per_muscle_coordination:  # e.g. from a clone of one weight per sub-policy
            from mjx_posture.learn.networks import per_muscle_coordinator

            actor = per_muscle_coordinator(actor, self.cfg.network.num_policies)
        S, n_seeds = self.num_agents, self.cfg.num_seeds
        rows = int(np.shape(jax.tree_util.tree_leaves(actor)[0])[0])
        if rows == S:
            pick = np.arange(S)
        elif rows == 1:
            pick = np.zeros(S, int)
        elif rows == n_seeds:  # a run of as many seeds, no sweep: by seed index
            pick = np.arange(S) % n_seeds
        else:
            raise ck.CheckpointError(
                f"init_from {name!r}: it holds {rows} agents; this run has {S} ({n_seeds} seed(s) "
                f"per variant): give it 1, {n_seeds} or {S}")
        policy = Policy(actor, norm)
        return jax.device_put(jax.tree_util.tree_map(lambda x: np.asarray(x)[pick], policy))

    def stage_sources(self) -> dict:
        """``{str(stage): Policy}`` of the later stages that start from another run's
        checkpoint: the compiled loop loads them when the stage begins."""
        return {str(i): self.policy_rows(st.init_from) for i, st in enumerate(self.cfg.stages)
                if i > 0 and ":" in st.init_from}
