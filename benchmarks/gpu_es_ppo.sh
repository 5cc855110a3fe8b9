#!/usr/bin/env bash
# GPU: ES over several seeds and Brax PPO side by side on one card (two processes, each
# with under half the GPU memory), then each one's drop protocol. Their wall-clock times
# are upper bounds: each shared the card with the other. Repo root, wheels in .whl/, OUT.
#   ES_BUDGET=300 PPO_TIMEOUT=420 bash benchmarks/gpu_es_ppo.sh [es args...]
. benchmarks/gpu_setup.sh || exit
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.45
EVAL_PER=4 bash benchmarks/gpu_es.sh runs/es3 ${ES_BUDGET:-300} "$@" > $OUT/es3.txt 2>&1 &
PPO_TIMEOUT=${PPO_TIMEOUT:-420} bash benchmarks/gpu_ppo.sh runs/ppo_gpu > $OUT/ppo.txt 2>&1 &
wait
tail -n 30 $OUT/es3.txt; tail -n 30 $OUT/ppo.txt
