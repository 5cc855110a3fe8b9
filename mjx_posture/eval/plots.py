"""Figures of the paper's kinds from evaluation results (matplotlib, PNG).

* ``standing_per_agent.png`` - standing duration per agent, all tests (Fig. 2b);
* ``noise.png`` - standing duration against perception / actuation noise sigma (Fig. 3);
* ``drop.png`` - box plots against drop height (Fig. 4a);
* ``incline.png`` - box plots against forward and lateral inclination (Fig. 4b, 4c);
* ``activation_<agent>.png`` - muscle-activation heat map of an episode (Fig. 6);
* ``coordinator_<agent>.png`` - coordinator weights over time: which sub-policy acts;
* :func:`es_curve` - an ES run's learning curve from its ``es.csv``;
* :func:`training_curve` - a DDPG run's, from ``metrics.csv``; :func:`ppo_curve` - a
  Brax PPO run's, from ``progress.csv``; :func:`apg_curve` - a SHAC run's, from ``apg.csv``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from mjx_posture.sim.model_facts import MUSCLE_NAMES


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _values(results, agent, proto, prefix=""):
    conds = results[agent]["protocols"].get(proto, {}).get("conditions", {})
    return {c: d for c, d in conds.items() if c.startswith(prefix)}


def _standing(cond: dict) -> np.ndarray:
    """Standing times of a condition's tests, less the broken ones (None)."""
    return np.asarray([v for v in cond["standing"] if v is not None], float)


def standing_per_agent(results, out: Path):
    plt = _plt()
    agents = list(results)
    data = [np.concatenate([_standing(c) for p in results[a]["protocols"].values()
                            for c in p["conditions"].values()]) for a in agents]
    fig, ax = plt.subplots(figsize=(max(4, 1.4 * len(agents)), 3.6))
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(agents) + 1), agents, rotation=25, ha="right")
    ax.set_ylabel("standing duration (s)")
    ax.set_title("standing duration per agent (all tests)")
    ax.grid(alpha=0.3)
    fig.savefig(out / "standing_per_agent.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def noise(results, out: Path):
    plt = _plt()
    if not any("noise" in results[a]["protocols"] for a in results):
        return
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, kind in zip(axes, ("perception", "actuation")):
        for a in results:
            conds = _values(results, a, "noise", kind)
            if not conds:
                continue
            x = np.array([c["value"] for c in conds.values()])
            med = np.array([c["median"] for c in conds.values()])
            lo = np.array([c["q25"] for c in conds.values()])
            hi = np.array([c["q75"] for c in conds.values()])
            xs = np.where(x > 0, x, 0.005)  # sigma 0 drawn at the left edge of the log axis
            ax.plot(xs, med, "o-", label=a)
            ax.fill_between(xs, lo, hi, alpha=0.2)
        ax.set_xscale("log")
        ax.set_xlabel(f"{kind} noise sigma (0 at the left edge)")
        ax.set_title(f"{kind} noise, 6 cm drop")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("standing duration (s): median, IQR")
    axes[0].legend(fontsize=8)
    fig.savefig(out / "noise.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def _grouped_boxes(ax, results, proto, prefix, xlabel, fmt):
    agents = list(results)
    conds = list(_values(results, agents[0], proto, prefix))
    width = 0.8 / len(agents)
    for i, a in enumerate(agents):
        vals = _values(results, a, proto, prefix)
        data = [_standing(vals[c]) for c in conds if c in vals]
        pos = np.arange(len(data)) + (i - (len(agents) - 1) / 2) * width
        bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True, showfliers=False)
        for patch in bp["boxes"]:
            patch.set_facecolor(f"C{i}")
            patch.set_alpha(0.5)
        ax.plot([], [], color=f"C{i}", lw=6, alpha=0.5, label=a)
    values = [_values(results, agents[0], proto, prefix)[c]["value"] for c in conds]
    ax.set_xticks(range(len(conds)), [fmt(v) for v in values])
    ax.set_xlabel(xlabel)
    ax.set_ylabel("standing duration (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def drop(results, out: Path):
    plt = _plt()
    if not any("drop" in results[a]["protocols"] for a in results):
        return
    fig, ax = plt.subplots(figsize=(9, 3.6))
    _grouped_boxes(ax, results, "drop", "drop", "drop height bin (cm)", lambda v: f"{v - 0.5:.0f}-{v + 0.5:.0f}")
    ax.set_title("standing duration against drop height (flat ground)")
    fig.savefig(out / "drop.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def incline(results, out: Path):
    plt = _plt()
    if not any("incline" in results[a]["protocols"] for a in results):
        return
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, axis in zip(axes, ("forward", "lateral")):
        _grouped_boxes(ax, results, "incline", axis, f"{axis} inclination mean (deg), sd 2.5",
                       lambda v: f"{v:+g}")
        ax.set_title(f"{axis} inclination, drop 0-4 cm")
    fig.savefig(out / "incline.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def activation_heatmap(ep, label, out: Path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.2))
    t = ep["time"]
    im = ax.imshow(np.asarray(ep["activation"]).T, aspect="auto", cmap="magma", vmin=0, vmax=1,
                   extent=(0, t[-1], len(MUSCLE_NAMES) - 0.5, -0.5), interpolation="nearest")
    ax.set_yticks(range(len(MUSCLE_NAMES)), MUSCLE_NAMES, fontsize=7)
    ax.set_xlabel("time (s)")
    ax.set_title(f"{label}: muscle activations ({'fell' if ep['fell'] else 'stood'} at {t[-1]:.2f} s)")
    fig.colorbar(im, ax=ax, label="activation")
    fig.savefig(out / f"activation_{_safe(label)}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def coordinator(ep, label, out: Path):
    plt = _plt()
    w = np.asarray(ep["weights"])
    if w.ndim == 3:  # per-muscle coordination: average over muscles
        w = w.mean(axis=-1)
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.stackplot(ep["time"], w.T, labels=[f"policy {k}" for k in range(w.shape[1])])
    ax.set_ylim(0, 1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("coordinator weight")
    ax.set_title(f"{label}: which sub-policy is engaged")
    ax.legend(fontsize=7, ncol=4, loc="upper right")
    fig.savefig(out / f"coordinator_{_safe(label)}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def _save_curve(plt, fig, ax, out: Path, xlabel: str, ylabel: str, title: str, legend: bool = True) -> Path:
    """The learning curves' common finish: axes labels, title, grid, file."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return Path(out)


def es_curve(csv_path, out: Path, title: str = "") -> Path:
    """Fitness of the population (mean, best member) and of the mean controller, and the
    episode horizon, against wall-clock time (``es.csv`` of :mod:`mjx_posture.learn.es`); one
    set of lines per seed of a ``--seeds`` run (the mean controller's line labelled).
    ``csv_path`` may be a list, runs of one recipe with other seeds: their seeds are
    drawn together (a file from before ``--seeds``, without the column, takes its seed
    from the ``es.json`` beside it)."""
    plt = _plt()
    paths = [Path(csv_path)] if isinstance(csv_path, (str, Path)) else [Path(p) for p in csv_path]
    by_seed: dict = {}
    for path in paths:
        for seed, rows in _rows_by(path, "seed").items():
            if "seed" not in rows[0] and (path.parent / "es.json").is_file():
                seed = str(json.loads((path.parent / "es.json").read_text()).get("seed", seed))
            if seed in by_seed:
                raise ValueError(f"es_curve: seed {seed} is in two of {[str(p) for p in paths]}")
            by_seed[seed] = rows
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for i, (seed, rows) in enumerate(by_seed.items()):
        t = np.cumsum([float(r["wall_s"]) for r in rows])
        col = {k: np.array([float(r[k]) for r in rows]) for k in
               ("horizon_s", "fitness_mean", "fitness_max", "centre_fitness")}
        one = len(by_seed) == 1
        ax.plot(t, col["horizon_s"], "k:", lw=0.8, label="episode horizon" if i == 0 else None)
        if one:
            ax.plot(t, col["fitness_max"], color="tab:green", lw=1, label="best member")
            ax.plot(t, col["fitness_mean"], color="tab:blue", label="population mean")
        ax.plot(t, col["centre_fitness"], color="tab:red" if one else f"C{i}", lw=1,
                label="mean controller" if one else f"mean controller, seed {seed}")
    n_gen = len(next(iter(by_seed.values())))
    return _save_curve(plt, fig, ax, out, "wall-clock (s)", "standing (s)",
                       title or f"ES: {n_gen} generations, {len(by_seed)} seed(s)")


def training_curve(csv_path: Path, out: Path, title: str = "") -> Path:
    """Mean standing time of the finished training episodes per chunk against env steps,
    one line per seed (per agent of a sweep, labelled by its values), with the stage
    changes marked (``metrics.csv`` of a training run).
    Training episodes carry exploration noise: this is the behaviour policy's curve."""
    plt = _plt()
    by_seed = _rows_by(csv_path, "seed")
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for i, (seed, rows) in enumerate(by_seed.items()):
        pts = [(int(r["env_steps"]), float(r["standing_time_mean"])) for r in rows
               if r["standing_time_mean"] not in ("", "nan")]
        if pts:
            x, y = np.array(pts).T
            variant = rows[0].get("variant") or ""  # a sweep's agent: its values
            ax.plot(x, y, color=f"C{i % 10}", lw=1,
                    label=f"{variant}, agent {seed}" if variant else f"seed index {seed}")
    rows = next(iter(by_seed.values()))
    for a, b in zip(rows, rows[1:]):  # stage changes of the first seed
        if a["stage"] != b["stage"]:
            ax.axvline(int(b["env_steps"]), color="k", ls=":", lw=0.8)
            ax.text(int(b["env_steps"]), ax.get_ylim()[1], f" {b['stage']}", fontsize=7, va="top")
    return _save_curve(plt, fig, ax, out, "env steps per seed", "standing (s), training episodes",
                       title or f"DDPG: {len(by_seed)} seed(s)")


def ppo_curve(csv_path, out: Path, title: str = "") -> Path:
    """Standing seconds per evaluation episode of Brax's periodic evaluations against env
    steps (``progress.csv`` of :mod:`mjx_posture.learn.ppo`). ``csv_path`` may be a list,
    one run per training seed: one line each, labelled by the seed in the run's
    ``ppo.json``."""
    plt = _plt()
    paths = [Path(csv_path)] if isinstance(csv_path, (str, Path)) else [Path(p) for p in csv_path]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for i, path in enumerate(paths):
        rows = list(csv.DictReader(path.open()))
        meta = path.with_name("ppo.json")
        seed = json.loads(meta.read_text()).get("seed") if meta.is_file() else None
        ax.plot([int(r["env_steps"]) for r in rows], [float(r["episode_standing_s"]) for r in rows],
                "o-", color="tab:purple" if len(paths) == 1 else f"C{i % 10}", lw=1,
                label=path.parent.name if seed is None else f"seed {seed}")
    return _save_curve(plt, fig, ax, out, "env steps", "standing (s), evaluation episodes",
                       title or "Brax PPO", legend=len(paths) > 1)


def apg_curve(csv_path: Path, out: Path, title: str = "", every: int = 10) -> Path:
    """Mean standing time of the training episodes that ended in each block of ``every``
    iterations (episode-weighted) against env steps, one line per seed (``apg.csv`` of
    :mod:`mjx_posture.learn.apg`). SHAC's actor is deterministic: the episodes are the
    learning policy's own, under the env's noise. Where the log has the state cotangents
    (``state_grad_median``), a lower panel shows their median and the share clipped per
    block."""
    plt = _plt()
    by_seed = _rows_by(csv_path, "seed")
    grads = all((rows[0].get("state_grad_median") or "") != "" for rows in by_seed.values())
    if grads:
        fig, (ax, low) = plt.subplots(2, 1, figsize=(7, 5.4), sharex=True,
                                      gridspec_kw=dict(height_ratios=(2, 1)))
    else:
        fig, ax = plt.subplots(figsize=(7, 3.6))
    for i, (seed, rows) in enumerate(by_seed.items()):
        x, y, gx, med, clipped = [], [], [], [], []
        for j in range(0, len(rows), every):
            block = rows[j:j + every]
            n = np.array([float(r["episodes"]) for r in block])
            if n.sum():
                st = np.array([float(r["standing_time_mean"]) for r in block])
                x.append(int(block[-1]["env_steps"]))
                y.append(float((st * n).sum() / n.sum()))
            if grads:
                gx.append(int(block[-1]["env_steps"]))
                med.append(float(np.median([float(r["state_grad_median"]) for r in block])))
                clipped.append(float(np.mean([float(r["state_grad_clipped"]) for r in block])))
        ax.plot(x, y, color=f"C{i % 10}", lw=1, label=f"seed {seed}")
        if grads:
            low.semilogy(gx, med, color=f"C{i % 10}", lw=1)
            if max(clipped) > 0:
                low.semilogy(gx, np.maximum(clipped, 1e-3), color=f"C{i % 10}", lw=1, ls=":")
    if grads:
        low.set_ylabel("state cotangent\nmedian (-), clipped (:)", fontsize=8)
        low.grid(alpha=0.3)
        low.set_xlabel("env steps per seed")
    return _save_curve(plt, fig, ax, out, "" if grads else "env steps per seed",
                       "standing (s), training episodes", title or f"SHAC: {len(by_seed)} seed(s)")


def _rows_by(csv_path: Path, key: str) -> dict:
    """CSV rows grouped by ``key`` (files without that column: one group)."""
    groups: dict = {}
    for r in csv.DictReader(Path(csv_path).open()):
        groups.setdefault(r.get(key) or "0", []).append(r)
    return groups


def _safe(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in label)


def all_figures(results, episodes, out: Path) -> list[Path]:
    out = Path(out)
    standing_per_agent(results, out)
    noise(results, out)
    drop(results, out)
    incline(results, out)
    for label, ep in episodes.items():
        activation_heatmap(ep, label, out)
        if "weights" in ep:
            coordinator(ep, label, out)
    return sorted(out.glob("*.png"))
