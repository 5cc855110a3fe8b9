# configs/anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, five seeds in one 10-minute GPU command) trained the
# way issue 12's item 4 asks to go past the paper: under perception-noise randomisation,
# reading the fitted pose. The actor starts as (and is anchored to) the shipped
# clone_kin, the paper's actor cloned from the controller through the fitted pose under
# perception noise U[0, 0.04]; the env reads the pose the observation implies
# (env.obs_estimator: kinematic) and every training episode draws its perception sigma
# from U[0, 0.04]. configs/cpu_anchor_iterative_refined_kin.yaml is the same change at
# the 2-core CPU's scale (RESULTS.md, issue 12). Five seeds: 311 s of training chunks on
# one H200, 323 s on one H100 (2026-12-24, RESULTS.md). On a bare machine the setup and
# the compile take minutes, so give the first command a short budget (60 s: 265 s for the
# whole first command on the H100), then run it again with the rest: gpu_warmstart.sh
# resumes from latest on the warm machine. It starts stage 0 from $CLONE, so name the clone:
#   export MJX_POSTURE_CACHE=/tmp/mjxcache
#   TRAIN_TIMEOUT=570 CONFIG=anchor_iterative_refined_kin CLONE=pretrained:clone_kin EVAL_CKPTS="" \
#     CKPTS_BACK=none bash benchmarks/gpu_warmstart.sh runs/h100_kin 60 --seeds 5
#   TRAIN_TIMEOUT=560 CONFIG=anchor_iterative_refined_kin CLONE=pretrained:clone_kin EVAL_CKPTS="" \
#     CKPTS_BACK="iterative_best_median10 refine_best_reward" \
#     bash benchmarks/gpu_warmstart.sh runs/h100_kin 450 --seeds 5
name: anchor_iterative_refined_kin
base: anchor_iterative_refined
env:
  obs_estimator: kinematic
  obs_noise: {uniform: [0.0, 0.04]}
stages:
  0: {init_from: "pretrained:clone_kin"}
