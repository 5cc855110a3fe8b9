# The paper's baseline and baseline refined agents (issue 12) at the best DDPG recipe of
# issue 11 (configs/gpu_warmstart_anchor.yaml: RESULTS.md, "DDPG from the cloned actor,
# anchored to it"): the actor starts as the shipped clone, the critic first learns its
# values alone, then the baseline schedule (every part trains together), held near the
# clone by ddpg.anchor_weight; then the paper's coordinator-only refinement, critic
# locked, from the stage's best-median-of-10 checkpoint. One run gives both agents:
# baseline_best_median10 and refine_best_reward. Budgets in env steps per seed, for five
# seeds (--seeds 5) at 512 envs each in one 10-minute GPU command: 2.12M env steps and
# 33,136 updates per seed in 316 s of training chunks on an H100 (RESULTS.md, issue 12).
# The 10-s episodes of the 512 envs end together about every 512k env steps, so each
# stage after the first spans at least one such end (the best-policy trackers need
# finished episodes). The run resumes across commands (--resume).
#   python -m mjx_posture.train --config anchor_baseline_refined --seeds 5 --out runs/a_baseline
# On a GPU (the evaluation then runs on its own: benchmarks/gpu_evaluate.sh, or the CPU):
#   CONFIG=anchor_baseline_refined EVAL_CKPTS="" CKPTS_BACK="baseline_best_median10 refine_best_reward" \
#     bash benchmarks/gpu_warmstart.sh runs/a_baseline 340 --seeds 5
name: anchor_baseline_refined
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
  - name: baseline
    episodes: 1000000000
    env_steps: 1250000
    train: [observers, policies, coordinator, ptanh, critic]
  - name: refine
    episodes: 1000000000
    env_steps: 550000
    train: [coordinator]
    selection: reward
    init_from: baseline_best_median10
