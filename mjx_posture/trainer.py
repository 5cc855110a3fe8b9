"""The host side of training: drives the compiled chunks of :mod:`mjx_posture.learner`
through the stages, writes ``metrics.csv`` and the orbax checkpoints, shows progress,
resumes a killed run (see :mod:`mjx_posture.train` for the command line)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from mjx_posture.learner import build, carry_shardings, make_mesh
from mjx_posture.trainer_checkpoints import TrainerCheckpoints

METRIC_FIELDS = ("chunk", "seed", "stage", "env_steps", "episodes", "updates", "wall_s",
                 "env_steps_per_s", "updates_per_s", "episode_return_mean", "episode_return_max",
                 "standing_time_mean", "standing_time_max", "critic_loss", "actor_loss", "q_mean",
                 "active_policy", "best_reward", "best_mean10", "best_median10", "nonfinite", "implausible",
                 "variant")  # variant: the sweep's values of this agent (mjx_posture.sweep); "" without
TIMING_FIELDS = ("wall_s", "env_steps_per_s", "updates_per_s")


class Trainer(TrainerCheckpoints):
    """Drives the compiled chunks: stages, checkpoints, metrics, progress, resume.

    ``devices``: how many local devices to spread the environments (and the replay
    buffer, and each gradient batch) over; None picks the most accelerators that divide
    ``num_envs`` and ``batch_size`` (1 on a CPU). The results equal the one-device
    run's up to the order of floating-point reductions. The checkpoints it writes and
    reads (``latest``, ``best_*``, ``stage_*_end``, warm starts) are
    :class:`~mjx_posture.trainer_checkpoints.TrainerCheckpoints`.
    """

    def __init__(self, cfg, out: Path, env=None, progress: bool = True, devices: int | None = None):
        import jax
        import jax.numpy as jnp

        from mjx_posture import diagnostics, schedule
        from mjx_posture import sweep as sw

        self.cfg = cfg
        self.out = Path(out)
        self.progress = progress
        self.mesh = make_mesh(devices, cfg.num_envs, cfg.ddpg.batch_size)
        self.env, self.agent, init, chunk, reset_best = build(cfg, env, self.mesh)
        self.num_agents = S = sw.num_agents(cfg)
        # Seed index i % num_seeds: every variant of a sweep draws the same random numbers.
        keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(cfg.seed), i))(
            jnp.arange(S) % cfg.num_seeds)
        self.hparams = jax.device_put(sw.hparams(cfg))
        self.variant_names = [sw.variant_label(cfg, i) for i in range(S)]
        self._keys = keys
        self.carry_sharding = None
        if self.mesh is not None:
            self.carry_sharding = carry_shardings(jax.eval_shape(jax.vmap(init), keys), self.mesh)
        self._init = jax.jit(jax.vmap(init), out_shardings=self.carry_sharding)
        self._chunk = jax.jit(jax.vmap(chunk), donate_argnums=0,
                              in_shardings=(self.carry_sharding, None, None) if self.mesh is not None else None,
                              out_shardings=(self.carry_sharding, None) if self.mesh is not None else None)
        self._compiled = None
        vreset = jax.vmap(reset_best)

        def reset_seeds(carry, mask):
            """The seeds in ``mask`` start a stage: their best points and window reset."""
            fresh = vreset(carry)
            return jax.tree_util.tree_map(
                lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (a.ndim - 1)), a, b),
                fresh, carry)

        # One compiled call (eager per-leaf ops would compile a program per leaf shape).
        self._reset_seeds = jax.jit(reset_seeds, donate_argnums=0)
        self.specs = [schedule.StageSpec.from_config(s) for s in cfg.stages]
        self.done_spec = schedule.StageSpec.from_config(cfg.stages[-1], enabled=False)
        self.stage_idx = [0] * S
        self.stage_start_episodes = [0] * S
        self.stage_start_steps = [0] * S
        self.finished = [False] * S
        self.chunk_index = 0
        self.saved_best = {}  # checkpoint name -> per-seed episode index last saved
        self.stage_end_trees = {}  # checkpoint name -> per-seed numpy trees (or None)
        self.compile_s = None
        self.fields = METRIC_FIELDS + diagnostics.fields(cfg.network.num_policies)

    @property
    def num_devices(self) -> int:
        return 1 if self.mesh is None else self.mesh.devices.size

    def place(self, carry):
        """Put a (host-modified) carry back on the devices with its sharding."""
        import jax

        return carry if self.carry_sharding is None else jax.device_put(carry, self.carry_sharding)

    # ----------------------------------------------------------------- utilities
    def spec_batch(self):
        import jax

        rows = [self.done_spec if fin else self.specs[i]
                for i, fin in zip(self.stage_idx, self.finished)]
        return jax.device_put(jax.tree_util.tree_map(lambda *x: np.stack(x), *rows))

    # ---------------------------------------------------------------------- stages
    def progress_fraction(self, stats) -> float:
        """Share of all stage budgets done (0..1), counting each stage of each seed as
        one unit and, inside a stage, whichever budget (episodes or env steps) is nearer
        its end - so the progress bar's ETA holds for either kind of budget."""
        n_st = len(self.cfg.stages)
        done = 0.0
        for s in range(self.num_agents):
            if self.finished[s]:
                done += n_st
            else:
                done += self.stage_idx[s] + min(self._stage_fraction(stats, s), 1.0)
        return done / (n_st * self.num_agents)

    def _stage_fraction(self, stats, s: int) -> float:
        """How far seed ``s`` is through its current stage: the larger of its episode
        and env-step shares (>= 1 once either budget is spent)."""
        stage = self.cfg.stages[self.stage_idx[s]]
        eps = int(np.asarray(stats["total_episodes"])[s]) - self.stage_start_episodes[s]
        frac = eps / stage.episodes
        if stage.env_steps:
            steps = int(np.asarray(stats["iterations"])[s]) * self.cfg.num_envs
            frac = max(frac, (steps - self.stage_start_steps[s]) / stage.env_steps)
        return frac

    def advance_stages(self, carry, stats):
        S = self.num_agents
        reset = np.zeros(S, bool)
        eps = np.asarray(stats["total_episodes"])
        steps = np.asarray(stats["iterations"]) * self.cfg.num_envs
        for s in range(S):
            if self.finished[s]:
                continue
            st = self.stage_idx[s]
            over = self._stage_fraction(stats, s) >= 1.0
            if self.cfg.max_env_steps and steps[s] >= self.cfg.max_env_steps:
                self.save_stage_end(carry, s, st)
                self.finished[s] = True
                continue
            if not over:
                continue
            self.save_stage_end(carry, s, st)
            if st + 1 >= len(self.cfg.stages):
                self.finished[s] = True
                continue
            self.stage_idx[s] = st + 1
            self.stage_start_episodes[s] = int(eps[s])
            self.stage_start_steps[s] = int(steps[s])
            reset[s] = True
            nxt = self.cfg.stages[st + 1]
            if nxt.init_from:
                carry = self.load_into(carry, s, nxt.init_from)
        if reset.any():
            carry = self._reset_seeds(carry, reset)
        return self.place(carry)

    # ---------------------------------------------------------------------- metrics
    def metric_rows(self, stats, wall, d_steps, d_updates):
        from mjx_posture import diagnostics

        rows = []
        for s in range(self.num_agents):
            g = lambda k: np.asarray(stats[k])[s]  # noqa: E731
            n_ep = int(g("episodes"))
            n_up = int(g("updates"))
            rows.append(dict(
                chunk=self.chunk_index, seed=s, variant=self.variant_names[s], stage=self.cfg.stages[min(self.stage_idx[s], len(self.cfg.stages) - 1)].name,
                env_steps=int(g("iterations")) * self.cfg.num_envs, episodes=int(g("total_episodes")),
                updates=int(g("total_updates")), wall_s=round(wall, 4),
                env_steps_per_s=round(d_steps / max(wall, 1e-9), 1),
                updates_per_s=round(d_updates / max(wall, 1e-9), 1),
                episode_return_mean=float(g("return_sum")) / n_ep if n_ep else "",
                episode_return_max=float(g("return_max")) if n_ep else "",
                standing_time_mean=float(g("standing_sum")) / n_ep if n_ep else "",
                standing_time_max=float(g("standing_max")) if n_ep else "",
                critic_loss=float(g("critic_loss")) / n_up if n_up else "",
                actor_loss=float(g("actor_loss")) / n_up if n_up else "",
                q_mean=float(g("q_mean")) / n_up if n_up else "",
                active_policy=int(g("active_policy")),
                best_reward=float(g("best_reward")), best_mean10=float(g("best_mean10")),
                best_median10=float(g("best_median10")), nonfinite=int(g("nonfinite")),
                implausible=int(g("implausible")),
                **diagnostics.columns(g, self.cfg.network.num_policies)))
        return rows

    # ------------------------------------------------------------------------- run
    def run(self, resume: bool = False, stop_after_chunks: int | None = None,
            checkpoint_every: int = 10, budget_s: float | None = None):
        """Train until every seed finished its stages, or until the chunk that passes
        ``budget_s`` of wall time after the compile (then ``latest`` is written, and
        ``resume`` continues). ``stop_after_chunks`` stops abruptly, as a kill would,
        for tests."""
        import jax

        from mjx_posture import config as cfgmod
        from mjx_posture.csvlog import CsvLog

        self.out.mkdir(parents=True, exist_ok=True)
        log = CsvLog(self.out / "metrics.csv", self.fields)
        carry = self._init(self._keys)
        if resume:
            carry = self.restore_latest(carry)
            log.start(resume=True, keep=lambda r: int(r["chunk"]) <= self.chunk_index)
        else:
            log.start()
            first = self.cfg.stages[0].init_from  # a warm start (validated: RUN:NAME)
            if first:
                for s in range(self.num_agents):
                    carry = self.load_into(carry, s, first)
                carry = self.place(carry)
        # On --resume too: --set may change what is left (e.g. a stage's budget), and
        # config.yaml must say what the run finally was.
        cfgmod.dump(self.cfg, self.out / "config.yaml")
        t_lower = time.perf_counter()
        if self._compiled is None:
            self._compiled = self._chunk.lower(carry, self.spec_batch(), self.hparams).compile()
        self.compile_s = time.perf_counter() - t_lower
        if self.progress:
            print(f"compiled the training chunk in {self.compile_s:.1f} s", file=sys.stderr)
        bar = _progress(self.progress)  # after the compile, so that its ETA is the run's
        chunks_run = 0
        started = time.perf_counter()
        self.out_of_time = False
        while not all(self.finished):
            t0 = time.perf_counter()
            before = (carry.iterations, carry.ts.updates)
            d_iters0 = np.asarray(jax.device_get(before[0])).sum()
            d_upd0 = np.asarray(jax.device_get(before[1])).sum()
            carry, stats = self._compiled(carry, self.spec_batch(), self.hparams)
            stats = jax.device_get(stats)
            wall = time.perf_counter() - t0
            self.chunk_index += 1
            broken = np.asarray(stats["nonfinite"]) + np.asarray(stats["implausible"])
            if broken.any():
                seeds = {int(s): (int(stats["nonfinite"][s]), int(stats["implausible"][s]))
                         for s in np.nonzero(broken)[0]}
                print(f"WARNING: chunk {self.chunk_index}: broken physics steps (non-finite, "
                      f"implausible) per seed index {seeds}; those steps were ended, reset and "
                      "kept from the learner (metrics.csv: nonfinite, implausible)",
                      file=sys.stderr, flush=True)
            d_steps = (np.asarray(stats["iterations"]).sum() - d_iters0) * self.cfg.num_envs
            d_upd = np.asarray(stats["total_updates"]).sum() - d_upd0
            rows = self.metric_rows(stats, wall, d_steps, d_upd)
            log.append(rows)
            self.save_bests(carry, stats)
            if bar is not None:
                bar.n = round(100.0 * self.progress_fraction(stats), 2)
            carry = self.advance_stages(carry, stats)
            if bar is not None:
                bar.set_postfix_str(_postfix(rows), refresh=True)
            chunks_run += 1
            if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
                return carry  # as if killed: nothing more is written
            self.out_of_time = budget_s is not None and time.perf_counter() - started >= budget_s
            if self.chunk_index % checkpoint_every == 0 or all(self.finished) or self.out_of_time:
                self.save_latest(carry)
            if self.out_of_time and not all(self.finished):
                print(f"--budget-s {budget_s:g} reached after chunk {self.chunk_index}; "
                      "continue with --resume", file=sys.stderr, flush=True)
                break
        if bar is not None:
            bar.close()
        return carry



def _progress(enabled):
    if not enabled:
        return None
    from tqdm import tqdm

    # Percent of the stage budgets (episodes or env steps, whichever ends a stage).
    return tqdm(total=100.0, unit="%", dynamic_ncols=True, smoothing=0.1,
                bar_format="{l_bar}{bar}| {n:.1f}/100% [{elapsed}<{remaining}{postfix}]")


def _postfix(rows):
    r = rows[0]
    parts = [f"stage={r['stage']}", f"ep={r['episodes']}"]
    if r["episode_return_mean"] != "":
        parts.append(f"R={r['episode_return_mean']:.2f}")
        parts.append(f"T={r['standing_time_mean']:.2f}s")
        parts.append(f"Tmax={r['standing_time_max']:.2f}s")
    if r["active_policy"] >= 0:
        parts.append(f"policy={r['active_policy']}")
    parts.append(f"upd/s={r['updates_per_s']:.0f}")
    parts.append(f"steps/s={r['env_steps_per_s']:.0f}")
    return " ".join(parts)
