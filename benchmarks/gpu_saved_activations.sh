#!/usr/bin/env bash
# GPU, one card, one call: issue 10's training chunk (gpu_targets.sh step 1: batch 4096,
# 512 envs, 32 updates per control step, flat updates at bfloat16) without and with
# network.saved_activations: bfloat16, then with XLA's loops as CUDA graphs as well, each
# in its own process, same card, same call (H100, 2026-12-25: 1,238 / 1,379 / 1,441
# updates/s; BENCHMARKS.md). Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
BF16="--set ddpg.flat_updates=true --set network.precision=bfloat16"
S="--set network.saved_activations=bfloat16"
G=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL
echo "== flat, bfloat16"; timeout 170 python3 $T $BF16 --out $OUT/train_fast.json 2>&1 | q
echo "== the same, saved activations in bfloat16"
timeout 170 python3 $T $BF16 $S --out $OUT/train_fast_saved.json 2>&1 | q
echo "== the same, loops as CUDA graphs"
XLA_FLAGS=$G timeout 170 python3 $T $BF16 $S --out $OUT/train_fast_saved_graph.json 2>&1 | q
ls $OUT
