# Iterative training (3000 episodes), then coordinator-only refinement (3000 episodes,
# critic locked) from the best-median-of-10 checkpoint: the paper's best agent.
name: iterative_refined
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
  - name: iterative
    episodes: 3000
    cycle_policies: true
    cycle_every: 5000
  - name: refine
    episodes: 3000
    train: [coordinator]
    selection: reward
    init_from: best_median10
