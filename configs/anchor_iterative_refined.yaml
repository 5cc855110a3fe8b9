# The paper's iterative and iterative refined agents (issue 12) at the best DDPG recipe of
# issue 11 (configs/gpu_warmstart_anchor.yaml: RESULTS.md, "DDPG from the cloned actor,
# anchored to it"): the actor starts as the shipped clone, the critic first learns its
# values alone, then the iterative schedule (one sub-policy trains at a time, cycling
# every 1,000 gradient updates: about 2.5 cycles of the 8 in the stage; observers,
# coordinator, PTanh and critic train throughout), held near the clone by
# ddpg.anchor_weight; then the paper's coordinator-only refinement, critic locked, from
# the stage's best-median-of-10 checkpoint. One run gives both agents:
# iterative_best_median10 and refine_best_reward. Budgets in env steps per seed, for five
# seeds (--seeds 5) at 512 envs each in one 10-minute GPU command: 2.12M env steps and
# 33,136 updates per seed in 316 s of training chunks on an H100, 570 s for the whole call
# (RESULTS.md, issue 12). The 10-s episodes of the 512 envs end together about every 512k
# env steps, so each stage after the first spans at least one such end (the best-policy
# trackers need finished episodes). The run resumes across commands (--resume).
#   python -m mjx_posture.train --config anchor_iterative_refined --seeds 5 --out runs/a_iterative
# On a GPU (the evaluation then runs on its own: benchmarks/gpu_evaluate.sh, or the CPU):
#   CONFIG=anchor_iterative_refined EVAL_CKPTS="" CKPTS_BACK="iterative_best_median10 refine_best_reward" \
#     bash benchmarks/gpu_warmstart.sh runs/a_iterative 340 --seeds 5
name: anchor_iterative_refined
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
  flat_updates: true    # the same updates, faster on a GPU (BENCHMARKS.md)
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 300000
    train: [critic]
    tau: 0.05
    init_from: pretrained:clone_es
  - name: iterative
    episodes: 1000000000
    env_steps: 1250000
    train: [observers, policies, coordinator, ptanh, critic]
    cycle_policies: true
    cycle_every: 1000
  - name: refine
    episodes: 1000000000
    env_steps: 550000
    train: [coordinator]
    selection: reward
    init_from: iterative_best_median10
