"""What the trainer reports after each chunk: ``metrics.csv`` rows, the progress bar and
the warnings. Host-side and numpy-only: it reads the chunk's stats, never the state."""

from __future__ import annotations

import sys

import numpy as np

METRIC_FIELDS = ("chunk", "seed", "stage", "env_steps", "episodes", "updates", "wall_s",
                 "env_steps_per_s", "updates_per_s", "episode_return_mean", "episode_return_max",
                 "standing_time_mean", "standing_time_max", "critic_loss", "actor_loss", "q_mean",
                 "bc_mse", "anchor_mse", "active_policy", "best_reward", "best_mean10", "best_median10",
                 "nonfinite", "implausible",
                 "variant")  # variant: the sweep's values of this agent (mjx_posture.sweep); "" without
TIMING_FIELDS = ("wall_s", "env_steps_per_s", "updates_per_s")


def fields(cfg) -> tuple:
    from mjx_posture.learn import diagnostics

    return METRIC_FIELDS + diagnostics.fields(cfg.network.num_policies)


def metric_rows(cfg, stats, chunk: int, variants, wall: float, d_steps: int, d_updates: int,
                anchored: bool = False):
    """One ``metrics.csv`` row per agent for a chunk's (host) stats. ``anchored``: whether
    the update computed ``anchor_mse`` (``DDPG.anchored``); else its column stays empty."""
    from mjx_posture.learn import diagnostics

    rows = []
    for s, variant in enumerate(variants):
        g = lambda k: np.asarray(stats[k])[s]  # noqa: E731
        n_ep, n_up = int(g("episodes")), int(g("updates"))
        per_ep = lambda k: float(g(k)) / n_ep if n_ep else ""  # noqa: E731
        per_up = lambda k: float(g(k)) / n_up if n_up else ""  # noqa: E731
        rows.append(dict(
            chunk=chunk, seed=s, variant=variant, stage=cfg.stages[int(g("stage"))].name,
            env_steps=int(g("iterations")) * cfg.num_envs, episodes=int(g("total_episodes")),
            updates=int(g("total_updates")), wall_s=round(wall, 4),
            env_steps_per_s=round(d_steps / max(wall, 1e-9), 1),
            updates_per_s=round(d_updates / max(wall, 1e-9), 1),
            episode_return_mean=per_ep("return_sum"),
            episode_return_max=float(g("return_max")) if n_ep else "",
            standing_time_mean=per_ep("standing_sum"),
            standing_time_max=float(g("standing_max")) if n_ep else "",
            critic_loss=per_up("critic_loss"), actor_loss=per_up("actor_loss"),
            q_mean=per_up("q_mean"), bc_mse=per_up("bc_mse"), anchor_mse=per_up("anchor_mse") if anchored else "",
            active_policy=int(g("active_policy")),
            best_reward=float(g("best_reward")), best_mean10=float(g("best_mean10")),
            best_median10=float(g("best_median10")), nonfinite=int(g("nonfinite")),
            implausible=int(g("implausible")),
            **diagnostics.columns(g, cfg.network.num_policies)))
    return rows


def progress_fraction(cfg, stats) -> float:
    """Share of all stage budgets done (0..1), counting each stage of each agent as one
    unit and, inside a stage, whichever budget (episodes or env steps) is nearer its end,
    so that the progress bar's ETA holds for either kind of budget."""
    n_st = len(cfg.stages)
    stage = np.asarray(stats["stage"])
    done = 0.0
    for s in range(stage.shape[0]):
        if np.asarray(stats["finished"])[s]:
            done += n_st
            continue
        st = cfg.stages[int(stage[s])]
        frac = int(np.asarray(stats["stage_episodes"])[s]) / st.episodes
        if st.env_steps:
            frac = max(frac, int(np.asarray(stats["stage_iterations"])[s]) * cfg.num_envs / st.env_steps)
        done += int(stage[s]) + min(frac, 1.0)
    return done / (n_st * stage.shape[0])


def warn(cfg, stats, chunk: int) -> None:
    """Broken physics steps, and stages that found no best point to start from."""
    broken = np.asarray(stats["nonfinite"]) + np.asarray(stats["implausible"])
    if broken.any():
        seeds = {int(s): (int(stats["nonfinite"][s]), int(stats["implausible"][s]))
                 for s in np.nonzero(broken)[0]}
        print(f"WARNING: chunk {chunk}: broken physics steps (non-finite, implausible) per "
              f"seed index {seeds}; those steps were ended, reset and kept from the learner "
              "(metrics.csv: nonfinite, implausible)", file=sys.stderr, flush=True)
    for s in np.nonzero(np.asarray(stats["init_missing"]))[0]:
        st = cfg.stages[int(stats["stage"][s]) + 1]
        print(f"WARNING: chunk {chunk}: agent {int(s)} starts stage {st.name!r} without "
              f"init_from {st.init_from!r}: no episode ended in the stage before, so it goes on "
              "from its current actor", file=sys.stderr, flush=True)


def progress_bar(enabled):
    if not enabled:
        return None
    from tqdm import tqdm

    # Percent of the stage budgets (episodes or env steps, whichever ends a stage).
    return tqdm(total=100.0, unit="%", dynamic_ncols=True, smoothing=0.1,
                bar_format="{l_bar}{bar}| {n:.1f}/100% [{elapsed}<{remaining}{postfix}]")


def postfix(rows) -> str:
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
