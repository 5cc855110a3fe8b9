#!/usr/bin/env bash
# GPU, one card, one call: does XLA's CUDA-graph capture of loops lift the env and the
# training chunk past their launch-bound fixed cost (issues 9 and 10)? The same
# benchmarks under XLA_FLAGS variants, the default first, each in its own process (the
# flags are read once per process), each row's JSON in $OUT/<variant>_{env,train}.json.
# A variant XLA refuses fails its row only. Repo root, cp312 wheels in .whl/, OUT set.
#   bash benchmarks/gpu_xla_flags.sh [VARIANT ...]     (default: all of them below)
. benchmarks/gpu_setup.sh || exit
declare -A FLAGS=(
  [default]=""
  [graph_loops]="--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL"
  [graph_loops_min1]="--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL --xla_gpu_graph_min_graph_size=1"
)
E="benchmarks/env_throughput.py --backend mjx --steps 50 --repeats 2 --batch 4096"
T="benchmarks/train_throughput.py --config configs/iterative.yaml --chunk-steps 10 --repeats 2 --envs 512"
T="$T --set ddpg.batch_size=4096 --set ddpg.updates_per_step=32 --set ddpg.flat_updates=true --set network.precision=bfloat16"
for v in "${@:-default graph_loops graph_loops_min1}"; do
  for name in $v; do
    echo "== $name: XLA_FLAGS=${FLAGS[$name]}"
    XLA_FLAGS="${FLAGS[$name]}" timeout ${ENV_TIMEOUT:-120} python3 $E --out $OUT/${name}_env.json 2>&1 | grep -v -i warp | tail -3
    [ -n "${NO_TRAIN-}" ] || XLA_FLAGS="${FLAGS[$name]}" timeout ${TRAIN_TIMEOUT:-150} python3 $T \
      --out $OUT/${name}_train.json 2>&1 | grep -v -i warp | tail -2
  done
done
ls $OUT
