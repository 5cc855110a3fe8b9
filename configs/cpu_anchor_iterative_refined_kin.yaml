# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) trained the way issue 12's
# item 4 asks to go past the paper: under perception-noise randomisation, reading the
# fitted pose. The actor starts as (and is anchored to) the shipped clone_kin, the paper's
# actor cloned from the controller through the fitted pose under perception noise
# U[0, 0.04]; the env reads the pose the observation implies
# (mjx_posture.sim.estimation.KinematicEstimator, env.obs_estimator: kinematic) and every
# training episode draws its perception sigma from U[0, 0.04] (the paper's +-1.15 deg /
# +-2 cm is about 0.02). Everything else is the paper-exact CPU config's, so the two
# compare one change at a time: the noise, the estimator and the clone come together,
# because the clone was trained for that env.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_kin --seeds 3 --out runs/c_iterative_kin
name: cpu_anchor_iterative_refined_kin
base: cpu_anchor_iterative_refined
env:
  obs_estimator: kinematic
  obs_noise: {uniform: [0.0, 0.04]}
stages:
  0: {init_from: "pretrained:clone_kin"}
