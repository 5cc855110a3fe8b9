#!/usr/bin/env bash
# GPU: tune the LinearFeedback controller by OpenAI-ES (issue 11, item 1), then run the
# paper's drop protocol on it. Repo root, cp312 wheels in .whl/, OUT set.
#   [EVAL_PROTOCOLS=drop,noise] [EVAL_PER=10] bash benchmarks/gpu_es.sh RUN_DIR ES_SECONDS [extra es args...]
# RUN_DIR under runs/ can be carried in and out: an existing run is resumed. EVAL=0 skips
# the evaluation (a run the budget stopped, to be resumed by the next call on the machine).
RUN=${1:-runs/es_gpu}; BUDGET=${2:-420}; shift 2
. benchmarks/gpu_setup.sh || exit
RESUME=""; [ -d "$RUN/checkpoints" ] && RESUME=--resume
python3 -m mjx_posture.es --out "$RUN" --budget-s "$BUDGET" $RESUME "$@" 2>&1 \
  | grep -v -i warp | tee $OUT/$(basename $RUN).log | awk 'NR % 5 == 1' | tail -40
T=$OUT/$(basename $RUN).tgz; tar czf $T "$RUN"  # the trained run comes back if the call ends in its evaluation
P=${EVAL_PROTOCOLS:-drop}
[ "${EVAL:-1}" = 0 ] || python3 -m mjx_posture.evaluate --run "$RUN" --protocol $P --horizon 60 --per-condition ${EVAL_PER:-10} \
  --block 512 --no-figures --out "$RUN/eval_${P//,/_}60" 2>&1 | grep -v -i warp | tail -24
[ "${EVAL:-1}" = 0 ] || { tar czf $T.part "$RUN" && mv $T.part $T; }  # with its evaluation
