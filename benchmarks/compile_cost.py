"""What one env step costs before it runs: its program's size, trace and compile times.

Every distinct compiled program that holds the physics (a training chunk, an ES
generation, an evaluator, a rollout) traces and compiles the env step again, so this is
the floor under each one's start-up: on a 2-core CPU it is most of the test suite's time
(BENCHMARKS.md; not measured on a GPU yet). For the default env's ``step`` (and
``vmap``-ped over a batch, and under ``--vmaps`` nested ``vmap``s, as an ES generation
over seeds nests them) it reports:

- ``eqns``: the jaxpr's equations, nested ones included (the program's size);
- ``trace_s``, ``lower_s``, ``compile_s``: tracing, lowering to StableHLO, and XLA's
  compile on this machine's default device;
- ``by_function``: the equations by the innermost function of ``mjx_posture`` or
  ``mujoco`` that made them, the largest first.

``--solver unrolled`` or ``lapack`` forces one of the step matrix's two Cholesky solves
(:func:`mjx_posture.sim.physics.spd_solve` takes LAPACK's on a CPU and the unrolled one
elsewhere), to see its share.

Examples:
  python benchmarks/compile_cost.py --out compile_cost.json
  python benchmarks/compile_cost.py --vmaps 0 1 3 --no-compile --top 30
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path


def count_eqns(jaxpr, by: collections.Counter | None = None, parent: str = "?") -> int:
    """Equations of ``jaxpr`` and of every jaxpr nested in its equations' parameters
    (loop bodies, branches, inner jits); ``by`` counts them by making function (a nested
    equation without a traceback of its own counts for its parent's)."""
    n = 0
    for e in jaxpr.eqns:
        n += 1
        who = maker(e)
        who = parent if who == "?" else who
        if by is not None:
            by[who] += 1
        for p in e.params.values():
            for q in p if isinstance(p, (list, tuple)) else (p,):
                inner = getattr(q, "jaxpr", q)
                if hasattr(inner, "eqns"):
                    n += count_eqns(inner, by, who)
    return n


def maker(eqn) -> str:
    """``file:function`` of the innermost frame in mjx_posture or mujoco that made ``eqn``
    ("?" where JAX kept none)."""
    tb = eqn.source_info.traceback
    for f in tb.frames if tb is not None else ():
        path = f.file_name.replace("\\", "/")
        for root in ("mjx_posture/", "mujoco/"):
            if root in path:
                return f"{root}{path.rsplit(root, 1)[1]}:{f.function_name}"
    return "?"


def measure(env, vmaps: int, batch: int, compile_: bool, top: int) -> dict:
    import jax
    import jax.numpy as jnp

    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    args = (state, jnp.zeros(22))
    fn = env.step
    for _ in range(vmaps):
        fn = jax.vmap(fn)
        args = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), args)
    return dict(vmaps=vmaps, batch=batch if vmaps else None,
                **size_program(lambda: jax.jit(fn).trace(*args), compile_, top))


def size_program(trace, compile_: bool, top: int) -> dict:
    """What the program ``trace()`` (a zero-argument call returning a ``jax.stages.Traced``)
    costs: ``eqns``, ``trace_s``, ``lower_s``, ``stablehlo_lines``, ``compile_s`` (with
    ``compile_``) and the ``top`` functions of ``by_function``."""
    t0 = time.perf_counter()
    traced = trace()
    t1 = time.perf_counter()
    by = collections.Counter()
    row = dict(eqns=count_eqns(traced.jaxpr.jaxpr, by), trace_s=round(t1 - t0, 2))
    lowered = traced.lower()
    t2 = time.perf_counter()
    row["lower_s"] = round(t2 - t1, 2)
    row["stablehlo_lines"] = lowered.as_text().count("\n")
    if compile_:
        lowered.compile()
        row["compile_s"] = round(time.perf_counter() - t2, 2)
    row["by_function"] = dict(by.most_common(top))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vmaps", type=int, nargs="+", default=[0, 1],
                    help="nested vmaps around the step, one measurement each (default 0 1)")
    ap.add_argument("--batch", type=int, default=4, help="size of each vmapped axis")
    ap.add_argument("--solver", choices=["auto", "unrolled", "lapack"], default="auto",
                    help="the step matrix's Cholesky: auto (as shipped: LAPACK on a CPU, "
                         "unrolled elsewhere), or either one forced")
    ap.add_argument("--no-compile", action="store_true", help="trace and lower only")
    ap.add_argument("--top", type=int, default=15, help="functions listed per measurement")
    ap.add_argument("--out", type=Path, default=None, help="JSON file for the results")
    args = ap.parse_args(argv)
    if min(args.vmaps) < 0 or args.batch < 1 or args.top < 1:
        ap.error("--vmaps must be >= 0, --batch and --top >= 1")

    from mjx_posture import make_env
    from mjx_posture.sim import physics

    sys.path.insert(0, str(Path(__file__).parent))
    from env_throughput import machine_info

    if args.solver != "auto":
        physics.spd_solve = physics.SPD_SOLVES[args.solver]
    env = make_env()
    rows = [measure(env, v, args.batch, not args.no_compile, args.top) for v in args.vmaps]
    result = dict(machine=machine_info(), solver=args.solver, rows=rows)
    for r in rows:
        print(json.dumps({k: v for k, v in r.items() if k != "by_function"}))
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
