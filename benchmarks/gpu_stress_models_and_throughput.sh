#!/usr/bin/env bash
# GPU: stress of the other tendon/contact models (1e7 env steps per regime), then env
# throughput of this code and of the previous one (in _old/, same card, same call),
# and native MuJoCo C on the host's cores. Repo root, cp312 wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
python3 benchmarks/stress.py --models rigid,mujoco,rigid_mujoco --envs 32768 --env-steps 1e7 --max-seconds 25 --out $OUT/stress_models.json --markdown $OUT/stress_models.md 2>&1 | grep -v warp | tail -14
python3 benchmarks/env_throughput.py --backend mjx --batch 1024 4096 16384 32768 --steps 50 --repeats 2 --out $OUT/env_mjx_new.json 2>&1 | grep -v warp | tail -6
[ -d _old ] && (cd _old && PYTHONPATH=/tmp/site:$PWD python3 benchmarks/env_throughput.py --backend mjx --batch 4096 16384 --steps 50 --repeats 2 --out $OUT/env_mjx_old.json 2>&1 | grep -v warp | tail -4)
timeout 80 python3 benchmarks/env_throughput.py --backend native --batch 1024 4096 16384 32768 --steps 20 --repeats 1 --out $OUT/env_native.json 2>&1 | grep -v warp | tail -6
