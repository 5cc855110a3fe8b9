# DDPG from the cloned actor, held near it: the warm start of gpu_warmstart.yaml with
# the two changes that kept the clone standing on the CPU (RESULTS.md, "DDPG from the
# cloned actor, anchored"): a fast target (tau 0.05) while only the critic trains, so
# that Q fits the clone's returns before the actor moves, then the paper's 5e-3; and the
# actor's loss pulled toward the clone it started from (ddpg.anchor_weight, Q scaled by
# its batch magnitude as in TD3+BC). A pull toward the replay's actions instead
# (ddpg.bc_weight, TD3+BC) lost the clone: the replay follows the drifting actor. The
# normaliser stays the clone's (finetune's train list leaves it out): under noisier data
# its statistics moved ~30-100 % and the anchored actor lost its standing (RESULTS.md).
#   CONFIG=gpu_warmstart_anchor EVAL_ALSO= EVAL_PER=4 bash benchmarks/gpu_warmstart.sh runs/ws_anchor 250 --seeds 3
# On an H100 (2026-12-21) that trained 250 s and its evaluation was cut at the call's
# 560 s; evaluated after, 300/300 drop tests stood 60 s (RESULTS.md). Train <= 200 s
# for the script's evaluation to fit one 600-s call.
name: gpu_warmstart_anchor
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
  anchor_weight: 10.0
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 500000       # ~7.8k critic updates at tau 0.05 (CPU: Q fits in ~3k)
    train: [critic]
    tau: 0.05
    init_from: pretrained:clone_es
  - name: finetune
    episodes: 1000000000
    env_steps: 20000000
    train: [observers, policies, coordinator, ptanh, critic]
