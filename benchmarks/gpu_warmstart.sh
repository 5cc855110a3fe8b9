#!/usr/bin/env bash
# GPU: DDPG from a warm start (issue 11, item 2): configs/gpu_warmstart.yaml, the actor
# starting as the imitation clone of the ES controller, then the paper's drop protocol
# on the run's last and best-median actors of every seed. Repo root, cp312 wheels in .whl/, OUT set.
# The clone is the shipped one (pretrained:clone_es, runs/bc2:imitation bit for bit) unless
# CLONE names a run's checkpoint carried in (RUN_DIR:NAME); CLONE=none starts stage 0 as
# the config says (DDPG from scratch for the gpu_* configs: issue 12 at the paper's
# hyper-parameters).
#   [CONFIG=gpu_warmstart_sweep] bash benchmarks/gpu_warmstart.sh RUN_DIR TRAIN_SECONDS [train args, e.g. --seeds 3]
# EVAL_HORIZON (s, default 60), EVAL_PER (draws per condition, default 4), EVAL_ALSO (the
# checkpoints evaluated besides latest), EVAL_CKPTS (all the checkpoints evaluated, latest
# included or not; "" evaluates none, for a later call's benchmarks/gpu_evaluate.sh),
# EVAL_PROTOCOLS (default drop) and EVAL_TIMEOUT (s, none by default: it keeps a long
# evaluation inside the call, so that the files still come back) set the evaluation.
# TRAIN_TIMEOUT (s, none by default) kills the training, so that the call still tars
# what it has: the checkpoints written so far and the log (line-buffered, so a killed run
# leaves it whole). --budget-s counts from the end of the compile, so keep setup, compile,
# budget and the save of latest under it, or no latest is written for --resume.
# latest (with the replay of every seed: GBs) is written only at the end, and stays on
# the machine: an existing run there is resumed.
RUN=${1:-runs/ws_gpu}; BUDGET=${2:-300}; shift 2
CLONE=${CLONE:-pretrained:clone_es}
INIT=(--set "stages.0.init_from=$CLONE"); [ "$CLONE" = none ] && INIT=()
. benchmarks/gpu_setup.sh || exit
RESUME=""; [ -d "$RUN/checkpoints/latest" ] && RESUME=--resume
${TRAIN_TIMEOUT:+timeout $TRAIN_TIMEOUT} python3 -m mjx_posture.train --config ${CONFIG:-gpu_warmstart} --out "$RUN" --no-progress --budget-s "$BUDGET" \
  --checkpoint-every 100000 "${INIT[@]}" $RESUME "$@" 2>&1 | grep --line-buffered -v -i warp | tee $OUT/train.log | tail -8
python3 - "$RUN/metrics.csv" <<'P' | tee $OUT/curve.txt
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
for seed in sorted({r["seed"] for r in rows}, key=int):  # ~12 rows per agent, its last too
    mine = [r for r in rows if r["seed"] == seed]
    for r in mine[::max(1, len(mine) // 12)] + mine[-1:]:
        print(r["chunk"], r["seed"], r["variant"], r["stage"], r["env_steps"], r["episodes"], r["updates"],
              r["standing_time_mean"][:6], r["episode_return_mean"][:7], r["q_mean"][:7],
              r["mc_return_mean"][:7], r["q_start_mean"][:7], r["critic_loss"][:7], r["wall_s"])
P
P=${EVAL_PROTOCOLS:-drop}
for ck in ${EVAL_CKPTS-latest ${EVAL_ALSO-finetune_best_median10}}; do
  [ -d "$RUN/checkpoints/$ck" ] || continue
  ${EVAL_TIMEOUT:+timeout $EVAL_TIMEOUT} python3 -m mjx_posture.evaluate --run "$RUN" --checkpoint $ck --protocol $P --horizon ${EVAL_HORIZON:-60} \
    --per-condition ${EVAL_PER:-4} --block 512 --no-figures --out "$RUN/eval_${P//,/_}${EVAL_HORIZON:-60}_$ck" 2>&1 | grep -v -i warp | tail -8
done
# Files come back at most 16 MiB each, 8 in all: the run's record in one, each kept
# checkpoint in its own (latest, with the replay, stays on the machine). With CKPTS_BACK
# (names), only those come back, in one archive cut into 15 MiB parts (five seeds'
# actors are ~20 MB a checkpoint): cat ckpts.tgz.part_* | tar xz. CKPTS_BACK=none brings
# none back: they stay on the warm machine for a later call's gpu_evaluate.sh.
tar czf $OUT/$(basename $RUN).tgz --exclude="$RUN/checkpoints" "$RUN"
if [ "${CKPTS_BACK-}" = none ]; then
  :
elif [ -n "${CKPTS_BACK-}" ]; then
  tar cz $(for c in $CKPTS_BACK; do [ -d "$RUN/checkpoints/$c" ] && echo "$RUN/checkpoints/$c"; done) \
    | split -b 15M - "$OUT/ckpts.tgz.part_"
else
  for c in "$RUN"/checkpoints/*; do
    [ "$(basename "$c")" = latest ] || tar czf "$OUT/ckpt_$(basename "$c").tgz" "$c"
  done
fi
ls -la $OUT
