#!/usr/bin/env bash
# GPU: SHAC, analytic policy gradients through the simulator (issue 11, item 2), on the
# paper's modular actor from a fresh initialisation (no clone), N seeds in one program;
# then the drop protocol (60 s) on the best and the last actor of every seed, same card.
# Repo root, cp312 wheels in .whl/, OUT set.
#   bash benchmarks/gpu_apg.sh RUN_DIR TRAIN_SECONDS [extra apg args, e.g. --seeds 3]
# e.g. bash benchmarks/gpu_apg.sh runs/apg_gpu 420 --seeds 3 --envs 1024 --horizon 32 --iterations 100000
# An existing RUN_DIR on the machine (a warm one keeps /tmp, not the repo) is resumed.
RUN=${1:-runs/apg_gpu}; BUDGET=${2:-300}; shift 2
. benchmarks/gpu_setup.sh || exit
RESUME=""; [ -d "$RUN/checkpoints/latest" ] && RESUME=--resume
python3 -m mjx_posture.apg --out "$RUN" --budget-s "$BUDGET" --checkpoint-every ${EVERY:-50} $RESUME "$@" \
  2>&1 | grep -v -i warp | tee $OUT/$(basename $RUN).log | awk 'NR % 10 == 1' | tail -30
for ck in apg_best apg; do
  python3 -m mjx_posture.evaluate --block 512 --no-figures --run "$RUN" --checkpoint $ck --protocol drop \
    --horizon 60 --per-condition ${EVAL_PER:-2} --out "$RUN/eval_drop60_$ck" 2>&1 | grep -v -i warp | tail -14
done
tar czf $OUT/$(basename $RUN).tgz --exclude="$RUN/checkpoints/latest" "$RUN"
ls -la $OUT
