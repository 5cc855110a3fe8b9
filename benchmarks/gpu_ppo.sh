#!/usr/bin/env bash
# GPU: Brax PPO on the standing task (issue 11, item 3), then the paper's drop protocol on
# its deterministic policy. Repo root, cp312 wheels (plus brax, jaxopt, ml_collections,
# tensorboardX) in .whl/, OUT set.
#   bash benchmarks/gpu_ppo.sh RUN_DIR [--config NAME] [--set SECTION.KEY=VALUE ...]
# e.g. PPO_TIMEOUT=480 bash benchmarks/gpu_ppo.sh runs/ppo_actor --config actor_from_clone
# (the paper's actor from the clone, mjx_posture.learn.ppo_actor). EVAL_NOISE=1 adds the
# noise protocol (horizon 20 s, 2 per condition; ~45 s on an H200), as run for seed 0:
#   EVAL_NOISE=1 PPO_TIMEOUT=420 bash benchmarks/gpu_ppo.sh runs/ppo_actor_s1 --config actor_from_clone --seed 1
# The same command resumes a stopped run. NO_EVAL_IF_STOPPED=1 skips the evaluation of a run
# that PPO_TIMEOUT (or an error) stopped, for runs that take several calls; without it a
# stopped run is evaluated as it stands (seed 0's recorded command: its 420-s limit ended it).
# EVAL=0 skips the evaluation in any case (device time kept for training; evaluate on a CPU).
RUN=${1:-runs/ppo_gpu}; shift
. benchmarks/gpu_setup.sh || exit
RESUME=""; [ -f "$RUN/ppo_params.pkl" ] && RESUME=--resume
${PPO_TIMEOUT:+timeout $PPO_TIMEOUT} python3 -m mjx_posture.ppo --out "$RUN" $RESUME "$@" 2>&1 | grep -v -i warp \
  | tee $OUT/ppo.log | grep -E "^ppo:|Error|error" | tail -30
rc=${PIPESTATUS[0]}
T=$OUT/$(basename $RUN).tgz; tar czf $T "$RUN"  # the trained run comes back if the call ends in its evaluation
if [ "$rc" != 0 ] && [ -n "$NO_EVAL_IF_STOPPED" ]; then  # a run the next call resumes: no call spent evaluating it
  echo "ppo stopped with exit status $rc: no evaluation; the same command resumes from $RUN/ppo_params.pkl"
  exit $rc
fi
[ "${EVAL:-1}" = 0 ] && exit $rc
python3 -m mjx_posture.evaluate --run "$RUN" --protocol drop --horizon 60 --per-condition 10 \
  --block 512 --no-figures --out "$RUN/eval_drop60" 2>&1 | grep -v -i warp | tail -16
[ -n "$EVAL_NOISE" ] && python3 -m mjx_posture.evaluate --run "$RUN" --protocol noise --horizon 20 \
  --per-condition 2 --block 512 --no-figures --out "$RUN/eval_noise20" 2>&1 | grep -v -i warp | tail -20
tar czf $T.part "$RUN" && mv $T.part $T  # with its evaluations
