"""What a training chunk costs before it runs: the trainer's compiled DDPG loop, sized.

The learner's chunk is the largest program most runs (and the test suite) compile, once
per distinct config. For a config (a name or a YAML path, with ``--set`` overrides) it
traces the trainer's chunk exactly as :class:`~mjx_posture.learn.trainer.Trainer` does
and reports, as ``benchmarks/compile_cost.py`` does for the env step: its jaxpr
equations (``eqns``, nested ones included), trace, lowering and XLA compile times on
this machine's default device, its StableHLO lines, and the equations by making function
(``by_function``).
``--toy`` swaps the posture env for the toy ``PointReach`` task, leaving the learner
alone in the program.

Examples:
  python benchmarks/chunk_cost.py --config smoke --set num_envs=4 --set chunk_steps=20
  python benchmarks/chunk_cost.py --config smoke --toy --set num_envs=8 --top 30
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path


def measure(cfg, env, compile_: bool, top: int) -> dict:
    from compile_cost import size_program
    from mjx_posture.learn.trainer import Trainer

    tr = Trainer(cfg, Path(tempfile.mkdtemp(prefix="chunk_cost_")), env=env, progress=False,
                 devices=1)
    carry = tr.init_carry()
    return size_program(lambda: tr._chunk.trace(carry, tr.plan, tr.hparams, tr.stage_sources()),
                        compile_, top)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="smoke", help="config name or YAML path (default smoke)")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    help="KEY=VALUE config override (repeatable)")
    ap.add_argument("--toy", action="store_true", help="the toy PointReach env instead of the posture env")
    ap.add_argument("--no-compile", action="store_true", help="trace and lower only")
    ap.add_argument("--top", type=int, default=15, help="functions listed (default 15)")
    ap.add_argument("--out", type=Path, default=None, help="JSON file for the result")
    args = ap.parse_args(argv)
    if args.top < 1:
        ap.error("--top must be >= 1")

    sys.path.insert(0, str(Path(__file__).parent))
    from env_throughput import machine_info
    from mjx_posture import config as C

    cfg = C.load(args.config, args.overrides)
    env = None
    if args.toy:
        from mjx_posture.sim.toy_env import PointReach

        env = PointReach()
    row = measure(cfg, env, not args.no_compile, args.top)
    row.update(config=args.config, overrides=args.overrides, toy=args.toy)
    print(json.dumps({k: v for k, v in row.items() if k != "by_function"}))
    for name, n in row["by_function"].items():
        print(f"{n:7d} {name}")
    if args.out:
        args.out.write_text(json.dumps(dict(machine=machine_info(), **row), indent=1))
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
