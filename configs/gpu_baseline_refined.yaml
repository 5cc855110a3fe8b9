# The baseline schedule at GPU scale (see gpu_iterative_refined.yaml for the settings and
# issue 12's run of both; this one's command there, without cycle_every, with
# gpu_baseline_refined, runs/p_baseline and a 420-s budget).
name: gpu_baseline_refined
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
  - name: baseline
    episodes: 1000000000
    env_steps: 40000000
  - name: refine
    episodes: 1000000000
    env_steps: 10000000
    train: [coordinator]
    selection: reward
    init_from: best_median10
