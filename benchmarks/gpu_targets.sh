#!/usr/bin/env bash
# GPU, one card, one call: the throughput targets of issues 9 and 10, most wanted first,
# so that a call cut short (each step's own limit, or the call's) keeps what ran:
#  1. the training chunk at batch 4096 (512 envs, 32 updates per iteration) with flat
#     updates at bfloat16 and bfloat16 saved activations, the fastest variant (FAST):
#     issue 10's >= 1,500 updates/s on one H100;
#  2. the env on the default pipeline (auto: the joint tree, its products fused) at
#     1024-32768 envs, then MJX's pipeline at 4096 and 16384: issue 9's >= 1M env steps/s
#     at 4096 envs on one H100, and which pipeline is faster at which batch (H100,
#     2026-12-24: the tree +16 % at 4096, MJX's +38 % at 16384; BENCHMARKS.md);
#  3. the env at 4096 and 16384 with the float32 pin removed (--physics-precision
#     default): what the pin costs, same code, same card;
#  4. where the fast variant's update goes: the batch fit and the kernel trace;
#  5. the training chunk at the defaults (per-leaf updates, float32 networks).
# STEPS picks and orders them (default "1 2 3 4 5"; on an H100, steps 1-2 ran on
# 2026-12-24, steps 1 and 5 in one call and step 3 on 2026-12-25, so STEPS=4 runs what is
# still unmeasured there; steps 3-4 ran on an H200 on 2026-12-24, BENCHMARKS.md). Step 1
# after the chunk's kernel cut of e6967cf: 1,245 updates/s on an H100 against 1,174 for
# the code before it in the same call (benchmarks/gpu_chunk_new_old.sh). Each env batch
# compiles in 30-64 s on the lent hosts (the slower H100 host: 55-64 s), hence the
# limits. On 2026-12-25 (fourth session, H100) step 1 without the saved activations gave
# 1,238-1,243, with them 1,379, and 1,441 with XLA's loops as CUDA graphs
# (benchmarks/gpu_saved_activations.sh; BENCHMARKS.md, where the paired forward passes,
# timed beside it and slower, were since removed); in the fifth session 1,393-1,428 by
# default and 1,493-1,525 with the graphs (gpu_chunk_new_old.sh; what the loops' iterations
# cost: gpu_update_loop.sh). Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
step1() { timeout 170 python3 $T $FAST --out $OUT/train_b4096_flat_bf16.json 2>&1 | q; }
step2() {
  timeout 250 python3 $E --batch 1024 4096 16384 --out $OUT/env_tree.json 2>&1 | q 6
  timeout 110 python3 $E --batch 32768 --out $OUT/env_tree_32768.json 2>&1 | q 1
  timeout 150 python3 $E --rigid-body mjx --batch 4096 16384 --out $OUT/env_mjx.json 2>&1 | q 4
}
step3() { timeout 150 python3 $E --batch 4096 16384 --physics-precision default --out $OUT/env_unpinned.json 2>&1 | q 4; }
step4() {
  timeout 150 python3 benchmarks/update_profile.py $FAST --batch 4096 1024 16384 --updates 50 --repeats 3 \
    --trace --out $OUT/update_profile_flat_bf16.json 2>&1 | grep -v -i warp \
    | grep -E '^\{"(variant|fit)|_per_update|busy_fraction' | head -20
}
step5() { timeout 170 python3 $T --out $OUT/train_b4096_leaf.json 2>&1 | q; }
for s in ${STEPS:-1 2 3 4 5}; do
  case $s in 1|2|3|4|5) step$s ;; *) echo "STEPS: unknown step $s (allowed: 1 2 3 4 5)" >&2; exit 2 ;; esac
done
ls $OUT
