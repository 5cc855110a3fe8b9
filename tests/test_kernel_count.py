"""benchmarks/kernel_count.py's walk of an optimised HLO module: which instructions launch
a kernel, and loops counted by their trip counts. (The GPU compile itself needs JAX's
CUDA plugin, which CI does not install.)"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
import kernel_count as kc  # noqa: E402

# A loop of 5 trips; its body launches a fusion, a copy and an add, its condition a
# compare; the rest are aliases and constants.
HLO = """HloModule m, is_scheduled=true

%fused_neg (p: f32[4]) -> f32[4] {
  %p = f32[4]{0} parameter(0)
  ROOT %n = f32[4]{0} negate(%p)
}

%body (t: (s32[], f32[4])) -> (s32[], f32[4]) {
  %t = (s32[], f32[4]{0}) parameter(0)
  %i = s32[] get-tuple-element(%t), index=0
  %x = f32[4]{0} get-tuple-element(%t), index=1
  %f = f32[4]{0} fusion(%x), kind=kLoop, calls=%fused_neg
  %c = f32[4]{0} copy(%f)
  %one = s32[] constant(1)
  %i2 = s32[] add(%i, %one)
  ROOT %r = (s32[], f32[4]{0}) tuple(%i2, %c)
}

%cond (t: (s32[], f32[4])) -> pred[] {
  %t = (s32[], f32[4]{0}) parameter(0)
  %i = s32[] get-tuple-element(%t), index=0
  %n = s32[] constant(5)
  ROOT %lt = pred[] compare(%i, %n), direction=LT
}

ENTRY %main (x: f32[4]) -> f32[4] {
  %x = f32[4]{0} parameter(0)
  %z = s32[] constant(0)
  %t = (s32[], f32[4]{0}) tuple(%z, %x)
  %w = (s32[], f32[4]{0}) while(%t), condition=%cond, body=%body, backend_config={"known_trip_count":{"n":"5"}}
  ROOT %o = f32[4]{0} get-tuple-element(%w), index=1
}
"""


def test_loops_count_their_trips_and_aliases_launch_nothing():
    out = kc.count_hlo(HLO)
    assert out["kernels"] == 5 * (3 + 1)
    assert out["by_opcode"] == {"fusion (kLoop)": 5, "copy": 5, "add": 5, "compare": 5}


def test_counts_xla_output_by_trip_count():
    """On a program XLA compiled (here for the CPU), the loop's launches scale with its
    trips and the rest stays."""
    def prog(n):
        fn = jax.jit(lambda x: jax.lax.fori_loop(0, n, lambda i, x: jnp.sin(x) @ x + jnp.cumsum(x, 0), x))
        return kc.count_hlo(fn.lower(jnp.ones((8, 8))).compile().as_text())["kernels"]

    a, b = prog(7), prog(14)
    per_trip, rest = (b - a) // 7, a - (b - a)
    assert per_trip > 0 and b - a == 7 * per_trip and rest >= 0


def test_no_entry_is_an_error():
    with pytest.raises(ValueError, match="no ENTRY"):
        kc.count_hlo("HloModule m\n")
