#!/usr/bin/env bash
# GPU (issue 10, item 6): where a DDPG update's time goes (update_profile.py: batch fit,
# kernel trace, network precision and flat-optimizer probes), the training chunk at batch
# 4096 at network.precision float32 and bfloat16, then the env step with its physics
# traced at float32 against the previous code in _base/ (which took the caller's default
# precision), all on the same card in the same call. Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
python3 benchmarks/update_profile.py --batch 4096 1024 16384 --updates 50 --repeats 3 \
  --variant tf32 bfloat16 flat_opt --trace --out $OUT/update_profile.json 2>&1 | grep -v -i warp \
  | grep -E '^\{"(variant|fit)|_per_update|busy_fraction|"name"' | head -40
T="benchmarks/train_throughput.py --config configs/iterative.yaml --chunk-steps 10 --repeats 2 --envs 512"
T="$T --set ddpg.batch_size=4096 --set ddpg.updates_per_step=32"
python3 $T --out $OUT/train_b4096_float32.json 2>&1 | grep -v -i warp | tail -1
python3 $T --set network.precision=bfloat16 --out $OUT/train_b4096_bfloat16.json 2>&1 | grep -v -i warp | tail -1
E="benchmarks/env_throughput.py --backend mjx --batch 4096 16384 --steps 50 --repeats 2"
python3 $E --out $OUT/env_exact.json 2>&1 | grep -v -i warp | tail -3
[ -d _base ] && (cd _base && PYTHONPATH=/tmp/site:$PWD python3 $E --out $OUT/env_base.json 2>&1 | grep -v -i warp | tail -3)
ls $OUT
