#!/usr/bin/env bash
# GPU: the stress benchmark on the default model (1e8 env steps per regime). On the
# device machine, from the repo root, with the cp312 wheels in .whl/ and OUT set.
. benchmarks/gpu_setup.sh || exit
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee $OUT/gpu.txt
python3 benchmarks/stress.py --models default --envs 32768 --env-steps 1e8 --chunk 100 --max-seconds 88 --out $OUT/stress_default.json --markdown $OUT/stress_default.md 2>&1 | grep -v warp | tee $OUT/stress_default.log
