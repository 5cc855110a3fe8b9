#!/usr/bin/env bash
# GPU: OpenAI-ES on the paper's modular actor (issue 11, item 2, a learner without a
# critic), starting from the shipped clone, scored under perception and actuation noise;
# then the drop protocol (60 s) and the noise protocol (20 s) on the mean actor of every
# seed, and the noise protocol on the clone itself as the reference, on the same card.
# Repo root, cp312 wheels in .whl/, OUT set.
#   bash benchmarks/gpu_actor_es.sh RUN_DIR ES_SECONDS [extra es args, e.g. --seeds 3]
# e.g. EVAL_PER=1 bash benchmarks/gpu_actor_es.sh runs/es_actor 200 --seeds 3 --popsize 256 \
#   --envs-per-member 4 --seconds 20 --drop 0 0.10 --set 'obs_noise={uniform: [0.0, 0.02]}' \
#   --set 'act_noise={uniform: [0.0, 0.08]}' --generations 100000 --checkpoint-every 5
# (scored on the evaluation's 20 s: on 5-s episodes a CPU run lost the clone's standing
# without noise; RESULTS.md, "ES on the paper's actor").
# An existing RUN_DIR on the machine (a warm one keeps /tmp, not the repo) is resumed.
RUN=${1:-runs/es_actor}; BUDGET=${2:-300}; shift 2
. benchmarks/gpu_setup.sh || exit
RESUME=""; [ -d "$RUN/checkpoints/latest" ] && RESUME=--resume
python3 -m mjx_posture.es --actor ${ACTOR:-pretrained:clone_es} --out "$RUN" --budget-s "$BUDGET" \
  $RESUME "$@" 2>&1 | grep -v -i warp | tee $OUT/$(basename $RUN).log | awk 'NR % 4 == 1' | tail -30
E="python3 -m mjx_posture.evaluate --block 512 --no-figures"
$E --run "$RUN" --checkpoint es_mean --protocol drop --horizon 60 --per-condition ${EVAL_PER:-2} \
  --out "$RUN/eval_drop60" 2>&1 | grep -v -i warp | tail -14
$E --run "$RUN" --checkpoint es_mean --protocol noise --horizon 20 --per-condition ${EVAL_PER:-2} \
  --out "$RUN/eval_noise20" 2>&1 | grep -v -i warp | tail -20
[ -n "$NO_REFERENCE" ] || $E --pretrained --protocol noise --horizon 20 --per-condition ${EVAL_PER:-2} \
  --out "$RUN/eval_noise20_clone" 2>&1 | grep -v -i warp | tail -20
tar czf $OUT/$(basename $RUN).tgz "$RUN"
ls -la $OUT
