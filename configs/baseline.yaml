# The paper's baseline agent: all sub-networks train together for 3000 episodes.
# Paper hyper-parameters (Adam 1e-4 (0.9, 0.999), tau 5e-3, gamma 0.99, batch 64,
# buffer 1e6, train seed 107) and one environment, as with osim-rl.
name: baseline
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
