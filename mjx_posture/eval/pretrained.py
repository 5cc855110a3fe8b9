"""Agents shipped inside the package, usable on a fresh install without training.

    python -m mjx_posture.evaluate --pretrained [NAME] --protocol drop --out DIR
    python -m mjx_posture.render --pretrained [NAME] --out standing.mp4
    python -m mjx_posture.pretrained --list
    python -m mjx_posture.pretrained --from RUN[:CHECKPOINT] --name NAME [--seed-index I] --note "..."
    python -m mjx_posture.pretrained --from RUN:CHECKPOINT --name NAME --best-in EVAL/results.json --by noise

Each agent is one file, ``mjx_posture/assets/pretrained/NAME.npz``: the actor's
parameters (``actor/<module>/<layer>/<param>``, float32, exactly as trained), the
observation normaliser (``normalizer/mean|var|count``), the run's config (YAML, which
fixes the networks and the env it was trained in) and a JSON record of where it came
from (run, checkpoint, seed, note). :func:`load` returns what
:func:`mjx_posture.learn.checkpoint.load_policy` returns for a run of one seed.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from mjx_posture.learn.shipped import (  # noqa: F401  (re-exported: the agents' files)
    DEFAULT, DIR, _flatten, available, is_pretrained_file, load, path)


def _source(source: str) -> tuple[str, str]:
    """``RUN[:CHECKPOINT]`` -> (run, checkpoint), the checkpoint best_median10 by default."""
    run, _, checkpoint = source.partition(":")
    return run, checkpoint or "best_median10"


def best_seed(results_json: Path, source: str, protocol: str) -> tuple[int, float]:
    """(seed index, mean standing) of the training seed of ``RUN:CHECKPOINT`` that stood
    longest on average in ``protocol`` of an evaluation's ``results.json`` (ties: the
    lowest index). A seed with a broken test there is never picked."""
    run, checkpoint = _source(source)
    res = json.loads(Path(results_json).read_text())
    picks, seen = [], []
    for label, r in res.items():
        m = r["meta"]
        if Path(m["run"]) != Path(run) or m["checkpoint"] != checkpoint:
            continue
        seen.append(label)
        if protocol not in r["protocols"]:
            raise ValueError(f"--by {protocol}: {results_json} evaluated {label} on "
                             f"{', '.join(r['protocols'])} only")
        p = r["protocols"][protocol]
        if p["nonfinite"] == 0 and p["implausible"] == 0:
            picks.append((-p["mean"], int(m["seed_index"])))
    if not picks:
        why = "every seed has a broken test" if seen else "it holds no evaluation of it"
        raise ValueError(f"--best-in {results_json}: no seed of {source} to pick ({why})")
    mean, index = min(picks)
    return index, -mean


def export(source: str, name: str, seed_index: int = 0, note: str = "", directory: Path = DIR) -> Path:
    """Write seed ``seed_index`` of the policy checkpoint ``RUN[:CHECKPOINT]`` (default
    checkpoint best_median10) as ``directory/NAME.npz`` (atomically)."""
    import jax

    from mjx_posture.learn import checkpoint as ck
    from mjx_posture import config as cfgmod

    run, checkpoint = _source(source)
    _, actors, norm, cfg, meta = ck.load_policy(Path(run), checkpoint)
    n = jax.tree_util.tree_leaves(actors)[0].shape[0]
    if not 0 <= seed_index < n:
        raise ValueError(f"--seed-index {seed_index}: {run}:{checkpoint} has seeds 0..{n - 1}")
    pick = lambda t: jax.tree_util.tree_map(lambda x: np.asarray(x)[seed_index], t)  # noqa: E731
    import yaml

    one = cfgmod.replace(cfg, num_seeds=1, sweep=())
    record = dict(source_run=str(run), source_checkpoint=checkpoint, seed_index=seed_index,
                  train_seed=cfg.seed, note=note,
                  source_meta={k: v for k, v in meta.items() if k not in ("config",)})
    flat = dict(_flatten(pick(actors), "actor"),
                **_flatten(pick(dict(mean=norm.mean, var=norm.var, count=norm.count)), "normalizer"))
    directory.mkdir(parents=True, exist_ok=True)
    out = directory / f"{name}.npz"
    tmp = directory / f".{name}.tmp.npz"
    np.savez_compressed(tmp, config_yaml=np.asarray(yaml.safe_dump(cfgmod.to_dict(one), sort_keys=False)),
                        meta_json=np.asarray(json.dumps(record)), **flat)
    os.replace(tmp, out)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.pretrained", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--list", action="store_true", help="list the shipped agents and where each came from")
    ap.add_argument("--from", dest="source", metavar="RUN[:CHECKPOINT]", help="policy checkpoint to ship")
    ap.add_argument("--name", help="the agent's name (its file: assets/pretrained/NAME.npz)")
    ap.add_argument("--seed-index", type=int, default=0)
    ap.add_argument("--best-in", type=Path, metavar="RESULTS_JSON",
                    help="instead of --seed-index: the seed that stood longest in this evaluation "
                         "of the same RUN:CHECKPOINT (python -m mjx_posture.evaluate), on --by")
    ap.add_argument("--by", metavar="PROTOCOL", help="with --best-in: the protocol whose mean decides")
    ap.add_argument("--dir", type=Path, default=DIR, help="where the file goes (default: the package's)")
    ap.add_argument("--note", default="", help="what it is, for --list and the reports")
    args = ap.parse_args(argv)
    if args.source:
        if not args.name:
            raise SystemExit("--from needs --name")
        if (args.best_in is None) != (args.by is None):
            raise SystemExit("--best-in and --by go together")
        try:
            note, index = args.note, args.seed_index
            if args.best_in is not None:
                index, mean = best_seed(args.best_in, args.source, args.by)
                note = (f"{note} " if note else "") + (
                    f"The best of its seeds on {args.by} in {args.best_in}: {mean:.2f} s mean.")
            print(f"wrote {export(args.source, args.name, index, note, args.dir)} (seed index {index})")
        except (ValueError, FileNotFoundError) as e:
            raise SystemExit(f"error: {e}") from None
        return 0
    for n in available():
        with np.load(path(n)) as z:
            m = json.loads(str(z["meta_json"]))
        print(f"{n}: {m['source_run']}:{m['source_checkpoint']} seed index {m['seed_index']} "
              f"(train seed {m['train_seed']}). {m['note']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
