#!/usr/bin/env bash
# GPU: Brax PPO on the standing task (issue 11, item 3), then the paper's drop protocol on
# its deterministic policy. Repo root, cp312 wheels (plus brax, jaxopt, ml_collections,
# tensorboardX) in .whl/, OUT set.
#   bash benchmarks/gpu_ppo.sh RUN_DIR [--config NAME] [--set SECTION.KEY=VALUE ...]
# e.g. PPO_TIMEOUT=480 bash benchmarks/gpu_ppo.sh runs/ppo_actor --config actor_from_clone
# (the paper's actor from the clone, mjx_posture.learn.ppo_actor).
RUN=${1:-runs/ppo_gpu}; shift
. benchmarks/gpu_setup.sh || exit
RESUME=""; [ -f "$RUN/ppo_params.pkl" ] && RESUME=--resume
${PPO_TIMEOUT:+timeout $PPO_TIMEOUT} python3 -m mjx_posture.ppo --out "$RUN" $RESUME "$@" 2>&1 | grep -v -i warp \
  | tee $OUT/ppo.log | grep -E "^ppo:|Error|error" | tail -30
python3 -m mjx_posture.evaluate --run "$RUN" --protocol drop --horizon 60 --per-condition 10 \
  --block 512 --no-figures --out "$RUN/eval_drop60" 2>&1 | grep -v -i warp | tail -16
tar czf $OUT/$(basename $RUN).tgz "$RUN"
