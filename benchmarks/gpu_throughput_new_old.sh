#!/usr/bin/env bash
# GPU: env throughput of this code (its joint-tree pipeline, then rigid_body=mjx) and of
# the previous one (in _old/, same card, same call), then native MuJoCo C on the host's
# cores. Repo root, wheels in .whl/, OUT set.
. benchmarks/gpu_setup.sh || exit
python3 benchmarks/env_throughput.py --backend mjx --rigid-body tree --batch 1024 4096 16384 32768 --steps 50 --repeats 2 --out $OUT/env_mjx_new.json 2>&1 | grep -v warp | tail -6
python3 benchmarks/env_throughput.py --backend mjx --rigid-body mjx --batch 4096 16384 --steps 50 --repeats 2 --out $OUT/env_mjx_new_generic.json 2>&1 | grep -v warp | tail -4
(cd _old && PYTHONPATH=/tmp/site:$PWD python3 benchmarks/env_throughput.py --backend mjx --batch 4096 16384 --steps 50 --repeats 2 --out $OUT/env_mjx_old.json 2>&1 | grep -v warp | tail -4)
timeout 60 python3 benchmarks/env_throughput.py --backend native --batch 1024 4096 16384 --steps 20 --repeats 1 --out $OUT/env_native.json 2>&1 | grep -v warp | tail -5
