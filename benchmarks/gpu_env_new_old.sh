#!/usr/bin/env bash
# GPU, one card, one call: the env at 4096 envs (issue 9's >= 1M env steps/s on one H100)
# for this code and for the previous code in _old/ (git archive <commit> mjx_posture
# benchmarks configs pyproject.toml | tar -x -C _old; carried, it is git-ignored), each in
# its own process, same card, same call; then this code with env.substep_unroll for each
# of UNROLLS (default "2"; "" for none). BATCHES: the envs (default 4096).
# Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
. benchmarks/gpu_throughput_commands.sh
echo "== this code"
timeout 150 python3 $E --batch ${BATCHES:-4096} --out $OUT/env_new.json 2>&1 | q 3
if [ -d _old ]; then
  echo "== _old"
  (cd _old && PYTHONPATH=/tmp/site:$PWD timeout 150 python3 $E --batch ${BATCHES:-4096} \
     --out $OUT/env_old.json 2>&1 | q 3)
fi
for u in ${UNROLLS-2}; do
  echo "== this code, substep_unroll $u"
  timeout 200 python3 $E --batch ${BATCHES:-4096} --substep-unroll $u --out $OUT/env_new_unroll_$u.json 2>&1 | q 3
done
ls $OUT
