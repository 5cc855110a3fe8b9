"""The trainer's checkpoints: what :class:`mjx_posture.trainer.Trainer` writes and reads.

``latest`` (the whole learner state and the host's stage bookkeeping, for ``--resume``),
the policy checkpoints ``best_*`` (the paper's selection rules, per stage) and
``stage_<name>_end``, and the warm start of a stage from a policy checkpoint
(``init_from``). The files themselves are :mod:`mjx_posture.checkpoint`'s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class TrainerCheckpoints:
    """Checkpoint methods of :class:`~mjx_posture.trainer.Trainer`, a mixin: they use its
    ``cfg``, ``out``, ``chunk_index``, stage bookkeeping (``stage_idx``,
    ``stage_start_episodes``, ``stage_start_steps``, ``finished``), ``saved_best``,
    ``stage_end_trees`` and :meth:`~mjx_posture.trainer.Trainer.place`."""

    def _policy_tree(self, best_or_ts, seed=None):
        import jax

        t = dict(actor=best_or_ts.actor,
                 normalizer=dict(mean=best_or_ts.norm.mean, var=best_or_ts.norm.var,
                                 count=best_or_ts.norm.count))
        t = jax.device_get(t)
        if seed is not None:
            t = jax.tree_util.tree_map(lambda x: x[seed], t)
        return t

    def _meta(self, **kw):
        from mjx_posture import config as cfgmod

        return dict(kw, num_seeds=self.cfg.num_seeds, num_agents=self.num_agents, run=self.cfg.name,
                    config=cfgmod.to_dict(self.cfg))

    def _stage_prefix(self, stage_i):
        return "" if stage_i == 0 else f"{self.cfg.stages[stage_i].name}_"

    # ------------------------------------------------------------------ checkpoints
    def save_latest(self, carry):
        from mjx_posture import checkpoint as ck
        from mjx_posture import learner_state as ls

        host = dict(chunk_index=self.chunk_index, stage_idx=self.stage_idx,
                    stage_start_episodes=self.stage_start_episodes,
                    stage_start_steps=self.stage_start_steps, finished=self.finished,
                    saved_best={k: v for k, v in self.saved_best.items()})
        ck.save(self.out, "latest", ls.to_named(carry), self._meta(host=host, layout=ls.LAYOUT),
                step=self.chunk_index)

    def restore_latest(self, template):
        import jax

        from mjx_posture import checkpoint as ck
        from mjx_posture import learner_state as ls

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
        self.stage_idx = h["stage_idx"]
        self.stage_start_episodes = h["stage_start_episodes"]
        self.stage_start_steps = h["stage_start_steps"]
        self.finished = h["finished"]
        self.saved_best = {k: list(v) for k, v in h["saved_best"].items()}
        for name in ck.available(self.out):
            if name.startswith("stage_") and name.endswith("_end"):
                t, m = ck.load(self.out, name)
                self.stage_end_trees[name] = (t, m)
        return carry

    def save_bests(self, carry, stats):
        """Write best_* checkpoints whose episode index moved since the last save."""
        from mjx_posture import checkpoint as ck

        S = self.num_agents
        groups = {}
        for s in range(S):
            st = min(self.stage_idx[s], len(self.cfg.stages) - 1)
            rule = self.cfg.stages[st].selection
            names = ("reward", "mean10", "median10") if rule == "stage1" else ("reward",)
            for n in names:
                groups.setdefault(self._stage_prefix(st) + f"best_{n}", (st, n))
        for ck_name, (st, n) in groups.items():
            episodes = [int(x) for x in np.asarray(stats[f"best_{n}_episode"])]
            values = [float(x) for x in np.asarray(stats[f"best_{n}"])]
            prev = self.saved_best.get(ck_name)
            if prev == episodes or all(np.isneginf(values)):
                continue
            tree = self._policy_tree(carry.best[n])
            ck.save(self.out, ck_name, tree,
                    self._meta(rule=n, stage=self.cfg.stages[st].name, value=values,
                               episode=episodes),
                    step=self.chunk_index)
            self.saved_best[ck_name] = episodes

    def save_stage_end(self, carry, seed, stage_i):
        """``stage_<name>_end`` with a slot per seed (seeds finish stages at different times)."""
        import jax

        from mjx_posture import checkpoint as ck

        name = f"stage_{self.cfg.stages[stage_i].name}_end"
        tree = self._policy_tree(carry.ts)
        old = self.stage_end_trees.get(name)
        S = self.num_agents
        merged, meta = old if old is not None else (tree, dict(seed_done=[False] * S, env_steps=[0] * S))
        done, env_steps = list(meta["seed_done"]), list(meta["env_steps"])
        merged = jax.tree_util.tree_map(
            lambda a, b: np.concatenate([np.asarray(a[:seed]), np.asarray(b[seed:seed + 1]),
                                         np.asarray(a[seed + 1:])]), merged, tree)
        done[seed] = True
        env_steps[seed] = int(np.asarray(carry.iterations)[seed]) * self.cfg.num_envs
        meta = self._meta(stage=self.cfg.stages[stage_i].name, seed_done=done, env_steps=env_steps)
        ck.save(self.out, name, merged, meta, step=self.chunk_index)
        self.stage_end_trees[name] = (merged, meta)

    def load_into(self, carry, seed, name):
        """Replace seed ``seed``'s actor, its target and the normaliser with a policy
        checkpoint's: ``name`` of this run, or ``RUN_DIR:NAME`` of another run (for
        example a cloned actor, ``runs/bc:imitation``). A checkpoint of one seed warm-starts
        every seed; one of several gives each seed its own row (by seed index, for every
        variant of a sweep, when it has ``num_seeds`` rows)."""
        import jax

        from mjx_posture import checkpoint as ck

        run, _, ckpt = name.rpartition(":")
        tree, _ = ck.load(Path(run) if run else self.out, ckpt)
        ts = carry.ts

        rows = int(np.shape(jax.tree_util.tree_leaves(tree["actor"])[0])[0])
        if rows == self.num_agents:
            row = seed
        elif rows == 1:
            row = 0
        elif rows == self.cfg.num_seeds:  # a run of as many seeds, no sweep: by seed index
            row = seed % self.cfg.num_seeds
        else:
            raise ck.CheckpointError(
                f"init_from {name!r}: it holds {rows} agents; this run has {self.num_agents} "
                f"({self.cfg.num_seeds} seed(s) per variant): give it 1, {self.cfg.num_seeds} or "
                f"{self.num_agents}")

        def put_row(cur, new):  # on the host: eager .at[].set would compile per leaf shape
            cur, new = np.array(cur), np.asarray(new)
            cur[seed] = new[row]
            return cur

        actor, norm = jax.device_get((ts.actor, ts.norm))
        actor = jax.tree_util.tree_map(put_row, actor, tree["actor"])
        n = tree["normalizer"]
        norm = jax.device_put(norm.replace(mean=put_row(norm.mean, n["mean"]),
                                           var=put_row(norm.var, n["var"]),
                                           count=put_row(norm.count, n["count"])))
        # The target starts at the loaded actor too: bootstrapping through another
        # policy's target would value the wrong behaviour. (Two transfers: the chunk
        # donates its inputs, and one buffer may not be donated twice.)
        return carry.replace(ts=ts.replace(actor=jax.device_put(actor), actor_target=jax.device_put(actor),
                                           norm=norm))
