# DDPG from a warm start, scaled for one GPU: the paper's actor starts as the clone of
# the ES-tuned controller (python -m mjx_posture.imitation --out runs/bc, see README),
# first with the actor frozen while the critic learns its values, then everything trains.
# The clone already stands, so episodes are long from the start: budgets in env steps.
name: gpu_warmstart
seed: 107
num_envs: 4096
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
ddpg:
  batch_size: 4096
  buffer_size: 4000000
  warmup_steps: 0          # no uniform-random actions: they would throw the clone over
  updates_per_step: 4
  actor_lr: 0.0001
  critic_lr: 0.0003
  noise_sigma: 0.04         # the clone stands through actuation noise 0.04, falls at 0.08
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 5000000
    train: [critic]
    init_from: runs/bc:imitation
  - name: finetune
    episodes: 1000000000
    env_steps: 30000000
