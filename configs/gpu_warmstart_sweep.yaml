# The warm start of gpu_warmstart.yaml as a sweep in one program (mjx_posture.sweep):
# what lets DDPG fine-tune the cloned actor without losing it? The target networks' rate
# tau against the actor's learning rate, with TD3's three changes on. On the CPU
# (RESULTS.md) the critic's Q grew in proportion to tau during the critic-only warm-up
# (after 996 updates: 8.6, 30 and 66 at tau 0.005, 0.02 and 0.05, against returns of
# ~100-170): that stage is limited by the target network, not by the data. But tau 0.05
# then ran Q away as soon as the actor trained, with one critic or with TD3's changes,
# and at tau 0.005 the actor fell before Q was fitted. This asks whether that holds at
# GPU scale (8x the envs, so far more distinct data per update). Half the envs and half
# the updates per step of gpu_warmstart (the same updates per env step), so that its
# four agents fit one 10-minute GPU command.
#   CONFIG=gpu_warmstart_sweep EVAL_ALSO= EVAL_PER=2 bash benchmarks/gpu_warmstart.sh runs/ws_sweep 280
name: gpu_warmstart_sweep
seed: 107
num_envs: 512
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
ddpg:
  batch_size: 4096
  buffer_size: 1000000
  warmup_steps: 0
  updates_per_step: 8
  actor_lr: 0.0001
  critic_lr: 0.0003
  noise_sigma: 0.04
  twin_critics: true
  target_noise: 0.1
  policy_delay: 2
sweep:
  ddpg.tau: [0.005, 0.05]
  ddpg.actor_lr: [1.0e-5, 1.0e-4]
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 500000       # ~7.8k critic updates: Q fits at tau 0.05 (CPU: ~3k)
    train: [critic]
    init_from: pretrained:clone_es
  - name: finetune
    episodes: 1000000000
    env_steps: 10000000
