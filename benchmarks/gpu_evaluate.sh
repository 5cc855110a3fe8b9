#!/usr/bin/env bash
# GPU: the paper's evaluation of a training run's checkpoints (issue 12), every training
# seed of the run batched in one compiled call (--batch-seeds auto), each checkpoint in
# its own output folder, all of them tarred to $OUT/eval_<run>_<protocols><horizon>.tgz. Repo root, cp312
# wheels in .whl/, OUT set.
#   [EVAL_PROTOCOLS=drop,noise] [EVAL_HORIZON=60] [EVAL_PER=1] [EVAL_TIMEOUT=S] \
#     bash benchmarks/gpu_evaluate.sh RUN_DIR CHECKPOINT [CHECKPOINT ...]
# EVAL_TIMEOUT (s, none by default) bounds each checkpoint's evaluation, so that a call
# keeps time for what follows it; a cut evaluation leaves no results.json.
# SHIP=NAME:CHECKPOINT:PROTOCOL (one of the checkpoints above) also writes $OUT/NAME.npz,
# the shipped-agent file of that checkpoint's seed that stood longest on PROTOCOL here
# (python -m mjx_posture.pretrained --best-in); copy it to mjx_posture/assets/pretrained/.
RUN=$1; shift
. benchmarks/gpu_setup.sh || exit
P=${EVAL_PROTOCOLS:-drop}; H=${EVAL_HORIZON:-60}
out_of() { echo "$RUN/eval_${P//,/_}${H}_$1"; }  # a checkpoint's evaluation folder
DIRS=()
for ck in "$@"; do
  [ -d "$RUN/checkpoints/$ck" ] || { echo "no checkpoint $RUN/checkpoints/$ck"; continue; }
  D=$(out_of "$ck")
  T0=$SECONDS
  ${EVAL_TIMEOUT:+timeout $EVAL_TIMEOUT} python3 -m mjx_posture.evaluate --run "$RUN" --checkpoint $ck \
    --protocol $P --horizon $H --per-condition ${EVAL_PER:-1} --block 512 --no-figures --episode-seconds 0 --out "$D" 2>&1 \
    | grep -v -i warp | tail -16
  echo "evaluate $ck: $((SECONDS - T0)) s"
  DIRS+=("$D")
done
[ ${#DIRS[@]} -gt 0 ] && tar czf "$OUT/eval_$(basename "$RUN")_${P//,/_}${H}.tgz" "${DIRS[@]}"
if [ -n "${SHIP-}" ]; then
  IFS=: read -r NAME CK BY <<<"$SHIP"
  python3 -m mjx_posture.pretrained --from "$RUN:$CK" --name "$NAME" --dir "$OUT" \
    --best-in "$(out_of "$CK")/results.json" --by "$BY" \
    --note "${SHIP_NOTE:-$RUN:$CK, evaluated by benchmarks/gpu_evaluate.sh ($P, horizon $H s).}" 2>&1 | grep -v -i warp
fi
