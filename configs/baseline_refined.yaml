# Baseline (3000 episodes, everything trains), then 3000 episodes of coordinator-only
# refinement with the critic locked, starting from the best-median-of-10 checkpoint.
name: baseline_refined
seed: 107
num_envs: 1
chunk_steps: 1000
env:
  time_limit: 10.0
ddpg:
  batch_size: 64
  buffer_size: 1000000
  warmup_steps: 1000
  updates_per_step: 1
stages:
  - name: baseline
    episodes: 3000
  - name: refine
    episodes: 3000
    train: [coordinator]
    selection: reward
    init_from: best_median10
