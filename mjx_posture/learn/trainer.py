"""The host side of training: drives the compiled chunks of :mod:`mjx_posture.learn.learner`
(which also run the stages), writes ``metrics.csv`` and the orbax checkpoints, shows
progress, resumes a killed run (see :mod:`mjx_posture.train` for the command line)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from mjx_posture.learn import trainer_report as report
from mjx_posture.learn.learner import build, carry_shardings, make_mesh
from mjx_posture.learn.trainer_checkpoints import TrainerCheckpoints
from mjx_posture.learn.trainer_report import METRIC_FIELDS, TIMING_FIELDS  # noqa: F401  (public names)


class Trainer(TrainerCheckpoints):
    """Drives the compiled chunks and writes what they report: metrics, checkpoints,
    progress, resume.

    ``devices``: how many local devices to spread the environments (and the replay
    buffer, and each gradient batch) over; None picks the most accelerators that divide
    ``num_envs`` and ``batch_size`` (1 on a CPU). The results equal the one-device
    run's up to the order of floating-point reductions. The checkpoints it writes and
    reads (``latest``, ``best_*``, ``stage_*_end``, warm starts) are
    :class:`~mjx_posture.learn.trainer_checkpoints.TrainerCheckpoints`.
    """

    def __init__(self, cfg, out: Path, env=None, progress: bool = True, devices: int | None = None):
        import jax
        import jax.numpy as jnp

        from mjx_posture import sweep as sw

        self.cfg, self.out, self.progress = cfg, Path(out), progress
        self.mesh = make_mesh(devices, cfg.num_envs, cfg.ddpg.batch_size)
        self.learner = build(cfg, env, self.mesh)
        self.env, self.agent = self.learner.env, self.learner.agent
        self.num_agents = S = sw.num_agents(cfg)
        # Seed index i % num_seeds: every variant of a sweep draws the same random numbers.
        self._keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(cfg.seed), i))(
            jnp.arange(S) % cfg.num_seeds)
        self.hparams = jax.device_put(sw.hparams(cfg))
        self.variant_names = [sw.variant_label(cfg, i) for i in range(S)]
        sh = None
        if self.mesh is not None:
            sh = carry_shardings(jax.eval_shape(jax.vmap(self.learner.init), self._keys), self.mesh)
        self.carry_sharding = sh
        self._init_agent = jax.jit(jax.vmap(self.learner.init_agent),
                                   out_shardings=None if sh is None else sh.ts)
        self._init = jax.jit(jax.vmap(self.learner.init), out_shardings=sh)
        self._start = jax.jit(jax.vmap(self.learner.start), donate_argnums=0, out_shardings=sh)
        self._chunk = jax.jit(jax.vmap(self.learner.chunk, in_axes=(0, None, 0, 0)), donate_argnums=0,
                              in_shardings=None if sh is None else (sh, None, None, None),
                              out_shardings=None if sh is None else (sh, None, None))
        self.plan = jax.device_put(self.learner.plan)
        self._compiled = None
        self.chunk_index = 0
        self.saved_best = {}  # checkpoint name -> per-agent episode index last saved
        self.stage_end_trees = {}  # checkpoint name -> per-agent numpy trees (or None)
        self.compile_s = None
        self.fields = report.fields(cfg)

    def init_carry(self):
        """Every agent's fresh LearnerState, on the devices."""
        return self._init(self._keys, self._init_agent(self._keys))

    @property
    def num_devices(self) -> int:
        return 1 if self.mesh is None else self.mesh.devices.size

    def place(self, carry):
        """Put a (host-modified) carry back on the devices with its sharding."""
        import jax

        return carry if self.carry_sharding is None else jax.device_put(carry, self.carry_sharding)

    def run(self, resume: bool = False, stop_after_chunks: int | None = None,
            checkpoint_every: int = 10, budget_s: float | None = None):
        """Train until every agent finished its stages, or until the chunk that passes
        ``budget_s`` of wall time after the compile (then ``latest`` is written, and
        ``resume`` continues). ``stop_after_chunks`` stops abruptly, as a kill would,
        for tests."""
        import jax

        from mjx_posture import config as cfgmod
        from mjx_posture.csvlog import CsvLog

        self.out.mkdir(parents=True, exist_ok=True)
        log = CsvLog(self.out / "metrics.csv", self.fields)
        carry = self.init_carry()
        if resume:
            carry = self.restore_latest(carry)
            log.start(resume=True, keep=lambda r: int(r["chunk"]) <= self.chunk_index)
        else:
            log.start()
            if self.cfg.stages[0].init_from:  # a warm start (validated: RUN:NAME)
                carry = self._start(carry, self.policy_rows(self.cfg.stages[0].init_from))
        sources = self.stage_sources()
        # On --resume too: --set may change what is left (e.g. a stage's budget), and
        # config.yaml must say what the run finally was.
        cfgmod.dump(self.cfg, self.out / "config.yaml")
        t_lower = time.perf_counter()
        if self._compiled is None:
            self._compiled = self._chunk.lower(carry, self.plan, self.hparams, sources).compile()
        self.compile_s = time.perf_counter() - t_lower
        if self.progress:
            print(f"compiled the training chunk in {self.compile_s:.1f} s", file=sys.stderr)
        bar = report.progress_bar(self.progress)  # after the compile: its ETA is the run's
        finished = np.asarray(jax.device_get(carry.finished))
        started, chunks_run, self.out_of_time = time.perf_counter(), 0, False
        while not finished.all():
            t0 = time.perf_counter()
            before = np.asarray(jax.device_get((carry.iterations, carry.ts.updates))).sum(axis=1)
            carry, stats, ends = self._compiled(carry, self.plan, self.hparams, sources)
            stats = jax.device_get(stats)
            wall = time.perf_counter() - t0
            self.chunk_index += 1
            report.warn(self.cfg, stats, self.chunk_index)
            d_steps = (np.asarray(stats["iterations"]).sum() - before[0]) * self.cfg.num_envs
            d_upd = np.asarray(stats["total_updates"]).sum() - before[1]
            rows = report.metric_rows(self.cfg, stats, self.chunk_index, self.variant_names,
                                      wall, d_steps, d_upd, anchored=self.agent.anchored)
            log.append(rows)
            self.save_bests(ends["best"], stats)
            for s in np.nonzero(np.asarray(stats["stage_ended"]))[0]:
                self.save_stage_end(ends["policy"], stats, int(s))
            finished = np.asarray(stats["finished"])
            if bar is not None:
                bar.n = round(100.0 * report.progress_fraction(self.cfg, stats), 2)
                bar.set_postfix_str(report.postfix(rows), refresh=True)
            chunks_run += 1
            if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
                return carry  # as if killed: nothing more is written
            self.out_of_time = budget_s is not None and time.perf_counter() - started >= budget_s
            if self.chunk_index % checkpoint_every == 0 or finished.all() or self.out_of_time:
                self.save_latest(carry)
            if self.out_of_time and not finished.all():
                print(f"--budget-s {budget_s:g} reached after chunk {self.chunk_index}; "
                      "continue with --resume", file=sys.stderr, flush=True)
                break
        if bar is not None:
            bar.close()
        return carry
