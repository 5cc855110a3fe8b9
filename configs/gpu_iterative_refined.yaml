# Scaled for one GPU: 4096 environments, large batches, several updates per step.
# Budgets are in env steps (all envs together): with 4096 envs the paper's 3000
# episodes pass within the first seconds of simulated time.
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
