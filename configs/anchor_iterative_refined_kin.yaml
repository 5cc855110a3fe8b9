# configs/anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, five seeds in one 10-minute GPU command) trained the
# way issue 12's item 4 asks to go past the paper: under perception-noise randomisation,
# reading the fitted pose. The actor starts as (and is anchored to) the shipped
# clone_kin, the paper's actor cloned from the controller through the fitted pose under
# perception noise U[0, 0.04]; the env reads the pose the observation implies
# (env.obs_estimator: kinematic) and every training episode draws its perception sigma
# from U[0, 0.04]. configs/cpu_anchor_iterative_refined_kin.yaml is the same change at
# the 2-core CPU's scale (RESULTS.md, issue 12). Five seeds: 311 s of training chunks on
# one H200 (2026-12-24, RESULTS.md), but on a bare machine the setup and compile took over
# 5 minutes, so give the first command a short budget and run it again: gpu_warmstart.sh
# resumes from latest on the warm machine. (On a slower-compiling H100 host the first
# command did not finish the compile in 570 s; the pose fit has traced as XLA dots since,
# which cuts the chunk's start 2.8x for an H100 target: BENCHMARKS.md. Not yet on a
# card.) It starts stage 0 from $CLONE, so name the clone:
#   TRAIN_TIMEOUT=560 CONFIG=anchor_iterative_refined_kin CLONE=pretrained:clone_kin EVAL_CKPTS="" \
#     CKPTS_BACK="iterative_best_median10 refine_best_reward" \
#     bash benchmarks/gpu_warmstart.sh runs/a_iterative_kin 150 --seeds 5    # twice
name: anchor_iterative_refined_kin
seed: 107
num_envs: 512
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
  obs_estimator: kinematic
  obs_noise: {uniform: [0.0, 0.04]}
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
    init_from: pretrained:clone_kin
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
