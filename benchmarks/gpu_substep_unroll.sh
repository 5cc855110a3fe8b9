#!/usr/bin/env bash
# GPU, one card, one call: the env (issue 9's >= 1M env steps/s at 4096 envs on one H100;
# 805-809k there with the default pipeline) with env.substep_unroll, the physics steps one
# iteration of the env step's loop runs. Compiled for an H100 without a card, unrolling by 2
# fuses one step's end with the next's start: 76.6 instead of 89.7 kernels per physics step
# at 4096 envs, 72.0 by 5 (7f2814b; 70.0 instead of 82.1 at 2 since; BENCHMARKS.md), for a
# compile 1.6x and 3.1x as long; at 4096 envs the env is bound by its kernels' latency.
# Timed on an H100 (2026-12-25, sixth session, after the elementwise Euler step): 2 gave
# +5.6-6.4 % (871,379 at best), 5 +3.4 %. UNROLLS picks and orders the rows (default
# "1 2 5"), BATCHES the envs (default 4096). Each row its own process.
# Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
for u in ${UNROLLS:-1 2 5}; do
  echo "== substep_unroll $u"
  timeout 280 python3 $E --batch ${BATCHES:-4096} --substep-unroll $u --out $OUT/env_substep_unroll_$u.json 2>&1 | q 3
done
ls $OUT
