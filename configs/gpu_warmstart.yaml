# DDPG from a warm start, scaled for one GPU: the paper's actor starts as the clone of
# the ES-tuned controller (the shipped pretrained:clone_es; python -m mjx_posture.imitation makes one, see README),
# first with the actor frozen while the critic learns its values, then everything trains.
# The clone already stands, so episodes are long from the start: budgets in env steps.
# Why these sizes: with gamma 0.99 and tau 5e-3 the critic needs tens of thousands of
# updates before its Q matches the clone's returns (~100-180); an actor that trains on a
# critic that does not yet (1.6k updates in a CPU try: Q 13 against returns of 97) is
# thrown from standing to ~1 s within 20k env steps. Hence 1024 envs and 16 updates per
# step (each transition sampled ~64 times, as in the paper) and ~39k critic-only updates.
name: gpu_warmstart
seed: 107
num_envs: 1024
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
ddpg:
  batch_size: 4096
  buffer_size: 2000000
  warmup_steps: 0          # no uniform-random actions: they would throw the clone over
  updates_per_step: 16
  actor_lr: 0.0001
  critic_lr: 0.0003
  noise_sigma: 0.04        # the clone stands through actuation noise 0.04, falls at 0.08
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 2500000
    train: [critic]
    init_from: pretrained:clone_es
  - name: finetune
    episodes: 1000000000
    env_steps: 10000000
