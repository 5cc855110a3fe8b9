# CPU-friendly end-to-end run (a few minutes on 2 cores): the iterative schedule with
# a short coordinator-only refinement, on 16 envs. Not enough to learn to stand; it
# exercises every part of the pipeline (stages, cycling, checkpoints, evaluation).
name: smoke
seed: 107
num_envs: 16
chunk_steps: 50
env:
  time_limit: 5.0
ddpg:
  batch_size: 64
  buffer_size: 50000
  warmup_steps: 800
  updates_per_step: 1
stages:
  - name: iterative
    episodes: 60
    cycle_policies: true
    cycle_every: 100
  - name: refine
    episodes: 30
    train: [coordinator]
    selection: reward
    init_from: best_median10
