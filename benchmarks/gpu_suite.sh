#!/usr/bin/env bash
# The GPU figures of BENCHMARKS.md. Each block fits one 10-minute device command;
# run them as separate calls (the stress runs alone take ~8 min each):
#   bash benchmarks/gpu_stress_default.sh                 # physics stress, default model, 1e8 steps/regime
#   bash benchmarks/gpu_stress_models_and_throughput.sh   # stress of the other models, 1e7 steps/regime
#   bash benchmarks/gpu_throughput_new_old.sh             # env throughput (this code vs _old/), native MuJoCo
#   bash benchmarks/gpu_suite.sh OUT_DIR                  # training throughput (below)
set -uo pipefail
out=${1:-bench_out}
mkdir -p "$out"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$out/gpu.txt"
python3 benchmarks/train_throughput.py --config configs/gpu_iterative_refined.yaml --envs 4096 --chunk-steps 20 --repeats 2 --out "$out/train_scaled.json"
python3 benchmarks/train_throughput.py --config configs/iterative.yaml --envs 4096 --chunk-steps 20 --repeats 2 --out "$out/train_paper_batch.json"
