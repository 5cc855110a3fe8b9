#!/usr/bin/env bash
# GPU: stress of contact: mujoco with both tendon models, at the solver defaults of
# EnvConfig (10 Newton / 10 line-search iterations), >= 1e7 env steps per regime
# (32768 envs x 77 steps x 4 chunks). Repo root, wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
python3 benchmarks/stress.py --models ${MODELS:-mujoco,rigid_mujoco} --envs 32768 --chunk 77 --env-steps 1e7 --max-seconds 60 --out $OUT/stress_mujoco.json --markdown $OUT/stress_mujoco.md 2>&1 | grep -v warp | tail -14
