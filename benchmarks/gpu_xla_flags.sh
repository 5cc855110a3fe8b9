#!/usr/bin/env bash
# GPU, one card, one call: does XLA's CUDA-graph capture of loops lift the env and the
# training chunk past their launch-bound fixed cost (issues 9 and 10)? The same
# benchmarks as benchmarks/gpu_targets.sh (the env at 4096 envs, the fast update
# variant's chunk) under XLA_FLAGS variants, the default first, each in its own process
# (the flags are read once per process), each row's JSON in $OUT/<variant>_{env,train}.json.
# A variant XLA refuses fails its row only. On a fresh machine the first row also pays the
# cold start (2026-12-23, an H200: the default rows ran past 90 and 105 s), so keep the
# limits (ENV_TIMEOUT, TRAIN_TIMEOUT) at their defaults there. Repo root, cp312 wheels in
# .whl/, OUT set.
#   bash benchmarks/gpu_xla_flags.sh [VARIANT ...]     (default: all of them, in order)
declare -A FLAGS=(
  [default]=""
  [graph_loops]="--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL"
  [graph_loops_min1]="--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL --xla_gpu_graph_min_graph_size=1"
)
VARIANTS=("$@"); [ $# -gt 0 ] || VARIANTS=(default graph_loops graph_loops_min1)
for name in "${VARIANTS[@]}"; do
  [ -n "${FLAGS[$name]+set}" ] || { echo "unknown variant '$name'; allowed: default graph_loops graph_loops_min1"; exit 2; }
done
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
for name in "${VARIANTS[@]}"; do
  echo "== $name: XLA_FLAGS=${FLAGS[$name]}"
  XLA_FLAGS="${FLAGS[$name]}" timeout ${ENV_TIMEOUT:-120} python3 $E --batch 4096 --out $OUT/${name}_env.json 2>&1 | q 3
  [ -n "${NO_TRAIN-}" ] || XLA_FLAGS="${FLAGS[$name]}" timeout ${TRAIN_TIMEOUT:-150} python3 $T $FAST \
    --out $OUT/${name}_train.json 2>&1 | q 2
done
ls $OUT
