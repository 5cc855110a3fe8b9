# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) trained the way issue 12's
# item 4 asks to go past the paper: under incline randomisation. Every training episode
# tilts the floor forward and sideways, each angle drawn from U[-7.5, 7.5] deg (the
# evaluation's incline protocol draws N(mu, 2.5 deg), mu in {-2.5, 0, 2.5}, one axis at a
# time; the oblique one U(-2.5, 2.5) on both), with the paper's sin(theta)/2 drop offset
# (env.incline_offset). Everything else is the paper-exact CPU config's, start and anchor
# (pretrained:clone_es) included, so the two compare one change at a time.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_incline --seeds 3 --out runs/c_iterative_incline
name: cpu_anchor_iterative_refined_incline
seed: 107
num_envs: 64
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
  incline_forward_deg: {uniform: [-7.5, 7.5]}
  incline_lateral_deg: {uniform: [-7.5, 7.5]}
ddpg:
  batch_size: 256
  buffer_size: 200000
  warmup_steps: 0
  updates_per_step: 2
  actor_lr: 0.0001
  critic_lr: 0.0003
  noise_sigma: 0.04
  anchor_weight: 10.0
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 100000
    train: [critic]
    tau: 0.05
    init_from: pretrained:clone_es
  - name: iterative
    episodes: 1000000000
    env_steps: 200000
    train: [observers, policies, coordinator, ptanh, critic]
    cycle_policies: true
    cycle_every: 750
  - name: refine
    episodes: 1000000000
    env_steps: 100000
    train: [coordinator]
    selection: reward
    init_from: iterative_best_median10
