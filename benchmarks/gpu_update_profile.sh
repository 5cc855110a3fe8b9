#!/usr/bin/env bash
# GPU (issue 10, item 6), all on the same card in the same call, most wanted first:
#  1. the training chunk at batch 4096 (512 envs, 32 updates per iteration): per-leaf
#     updates (the default), ddpg.flat_updates (one vector per network during the
#     updates), and network.precision bfloat16 with flat updates;
#  2. where an update's time goes (update_profile.py: batch fit, kernel trace, precision
#     and flat probes);
#  3. the env step with its physics traced at float32 against the code before the pinning
#     (_base/, optional), which took the caller's default precision;
#  4. the env step's compile cost (benchmarks/compile_cost.py).
# QUICK=1 keeps steps 1 (per leaf and flat), 3 and 4 only (~5 min). Repo root, cp312 wheels
# in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
T="benchmarks/train_throughput.py --config configs/iterative.yaml --chunk-steps 10 --repeats 2 --envs 512"
T="$T --set ddpg.batch_size=4096 --set ddpg.updates_per_step=32"
python3 $T --out $OUT/train_b4096_tree.json 2>&1 | grep -v -i warp | tail -1
python3 $T --set ddpg.flat_updates=true --out $OUT/train_b4096_flat.json 2>&1 | grep -v -i warp | tail -1
[ -n "$QUICK" ] || python3 $T --set ddpg.flat_updates=true --set network.precision=bfloat16 \
  --out $OUT/train_b4096_flat_bfloat16.json 2>&1 | grep -v -i warp | tail -1
[ -n "$QUICK" ] || python3 benchmarks/update_profile.py --batch 4096 1024 16384 --updates 50 --repeats 3 \
  --variant flat tf32 bfloat16 --trace --out $OUT/update_profile.json 2>&1 | grep -v -i warp \
  | grep -E '^\{"(variant|fit)|_per_update|busy_fraction|"name"' | head -40
E="benchmarks/env_throughput.py --backend mjx --batch 4096 --steps 50 --repeats 2"
python3 $E --out $OUT/env_exact.json 2>&1 | grep -v -i warp | tail -2
[ -d _base ] && (cd _base && PYTHONPATH=/tmp/site:$PWD python3 $E --out $OUT/env_base.json 2>&1 | grep -v -i warp | tail -2)
# 4. the step's program size, trace and compile time on the card (BENCHMARKS: 88 % of it
#    is MJX's generic smooth pipeline; vmapped, 45 s to build on the 2-core CPU).
python3 benchmarks/compile_cost.py --vmaps 1 --batch 4096 --out $OUT/compile_cost.json 2>&1 | grep -v -i warp | tail -1
ls $OUT
