# Scaled for one GPU: 4096 environments, large batches, several updates per step.
# Budgets are in env steps (all envs together): with 4096 envs the paper's 3000
# episodes pass within the first seconds of simulated time.
# Issue 12 ran it (and gpu_baseline_refined) with five seeds on one H100, 16M + 4M env
# steps per seed in one command each, ~58 s of training per agent-seed; none stands
# (1.08-1.30 s after drops), and the Baseline schedule beats this one (RESULTS.md, "At
# the paper's hyper-parameters"):
#   CLONE=none CONFIG=gpu_iterative_refined TRAIN_TIMEOUT=525 EVAL_CKPTS="" \
#     CKPTS_BACK="best_median10 refine_best_reward" bash benchmarks/gpu_warmstart.sh runs/p_iterative 330 \
#     --seeds 5 --set stages.0.env_steps=16000000 --set stages.1.env_steps=4000000 \
#     --set stages.0.cycle_every=500 --set ddpg.flat_updates=true --set ddpg.buffer_size=1000000
name: gpu_iterative_refined
seed: 107
num_envs: 4096
chunk_steps: 50
env:
  time_limit: 10.0
ddpg:
  batch_size: 4096
  buffer_size: 4000000
  warmup_steps: 200000
  updates_per_step: 4
  actor_lr: 0.0003
  critic_lr: 0.0003
  noise_sigma: 0.1
stages:
  - name: iterative
    episodes: 1000000000
    env_steps: 40000000
    cycle_policies: true
    cycle_every: 1250
  - name: refine
    episodes: 1000000000
    env_steps: 10000000
    train: [coordinator]
    selection: reward
    init_from: best_median10
