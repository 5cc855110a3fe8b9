#!/usr/bin/env bash
# The GPU figures of BENCHMARKS.md in one call: env and training throughput.
# Usage: bash benchmarks/gpu_suite.sh OUT_DIR
set -uo pipefail
out=${1:-bench_out}
mkdir -p "$out"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$out/gpu.txt"
python3 benchmarks/env_throughput.py --backend mjx --batch 4096 16384 --steps 50 --repeats 2 --out "$out/env_mjx.json"
python3 benchmarks/train_throughput.py --config configs/gpu_iterative_refined.yaml --envs 4096 --chunk-steps 20 --repeats 2 --out "$out/train_scaled.json"
python3 benchmarks/train_throughput.py --config configs/iterative.yaml --envs 4096 --chunk-steps 20 --repeats 2 --out "$out/train_paper_batch.json"
