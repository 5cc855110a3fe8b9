#!/usr/bin/env bash
# GPU, one card, one call: issue 10's training chunk (gpu_targets.sh step 1: the fast
# update variant, batch 4096, 512 envs, 32 updates per control step) for this code, for
# the previous code in _old/ (e.g. git archive <commit> mjx_posture benchmarks configs
# pyproject.toml | tar -x -C _old; carried, it is git-ignored), and for this code with
# XLA's CUDA-graph capture of loops, each in its own process, same card, same call.
# OLD_FAST: the old code's flags where it predates one of FAST's options (e.g. before
# network.saved_activations: OLD_FAST="--set ddpg.flat_updates=true --set network.precision=bfloat16").
# Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
echo "== this code"; timeout 170 python3 $T $FAST --out $OUT/train_new.json 2>&1 | q 2
if [ -d _old ]; then
  echo "== _old"
  (cd _old && PYTHONPATH=/tmp/site:$PWD timeout 170 python3 $T ${OLD_FAST:-$FAST} --out $OUT/train_old.json 2>&1 | q 2)
fi
echo "== this code, loops as CUDA graphs"
XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL timeout 170 python3 $T $FAST \
  --out $OUT/train_new_graph_loops.json 2>&1 | q 2
ls $OUT
