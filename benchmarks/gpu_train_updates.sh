#!/usr/bin/env bash
# GPU: gradient updates/s of the training chunk (issue 10, item 6), this code against the
# code before the batched actor (a worktree of the previous commit in _base/), same card,
# same call. Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
T="benchmarks/train_throughput.py --config configs/iterative.yaml --chunk-steps 10 --repeats 2"
B4K="--envs 512 --set ddpg.batch_size=4096 --set ddpg.updates_per_step=32"
B32K="--envs 4096 --set ddpg.batch_size=32768 --set ddpg.updates_per_step=8"
python3 $T $B4K --out $OUT/train_new_b4096.json 2>&1 | grep -v warp | tail -3
[ -d _base ] && (cd _base && PYTHONPATH=/tmp/site:$PWD python3 $T $B4K --out $OUT/train_base_b4096.json 2>&1 | grep -v warp | tail -3)
python3 $T $B32K --out $OUT/train_new_b32768.json 2>&1 | grep -v warp | tail -3
[ -d _base ] && (cd _base && PYTHONPATH=/tmp/site:$PWD python3 $T $B32K --out $OUT/train_base_b32768.json 2>&1 | grep -v warp | tail -3)
