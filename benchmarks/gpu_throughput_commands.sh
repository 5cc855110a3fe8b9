# Sourced by benchmarks/gpu_targets.sh and gpu_xla_flags.sh: the throughput benchmarks
# they time, defined once, so that their figures stay comparable. T: the training chunk
# at batch 4096 (512 envs, 32 updates per iteration); FAST: its fastest update variant
# (flat updates, bfloat16 products, bfloat16 saved activations since 2026-12-25's fourth
# session: +11.4 % on an H100, benchmarks/gpu_saved_activations.sh);
# E: the env (add --batch); q [N]: the last N lines of a command's output, warp lines cut.
T="benchmarks/train_throughput.py --config configs/iterative.yaml --chunk-steps 10 --repeats 2 --envs 512"
T="$T --set ddpg.batch_size=4096 --set ddpg.updates_per_step=32"
FAST="--set ddpg.flat_updates=true --set network.precision=bfloat16 --set network.saved_activations=bfloat16"
E="benchmarks/env_throughput.py --backend mjx --steps 50 --repeats 2"
q() { grep -v -i warp | tail -${1:-1}; }
