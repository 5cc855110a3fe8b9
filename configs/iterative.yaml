# The paper's iterative procedure: observers, coordinator, PTanh and critic always
# train; of the 8 sub-policies only one at a time, cycling every 5000 gradient updates
# (with one env and one update per step, 5000 simulation steps as in the paper).
name: iterative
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
