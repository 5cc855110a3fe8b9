#!/usr/bin/env bash
# GPU: where the env step's time goes at small batches (issue 9's "why 4096 envs do not
# saturate the card"): latency/work fit, kernel trace, and two candidate remedies
# (unrolled Cholesky solve; XLA command buffers for while loops), same card, same call.
# Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
P="python3 benchmarks/profile_step.py --steps 50 --repeats 2"
$P --batch 1024 4096 16384 --trace --out $OUT/profile_lapack.json 2>&1 | grep -v warp | grep -v '"top"' | tail -40
$P --batch 4096 16384 --solver unrolled --trace --out $OUT/profile_unrolled.json 2>&1 | grep -v warp | tail -30
XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL $P --batch 4096 16384 --out $OUT/profile_cmdbuf.json 2>&1 | grep -v warp | tail -4
