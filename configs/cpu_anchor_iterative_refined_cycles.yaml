# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) with more sub-policy cycles,
# one of issue 12's item-4 changes: the iterative stage hands training to the next
# sub-policy every 250 gradient updates instead of 750, so in the stage's 6,250 updates
# each of the 8 gets three turns (3.1 cycles) instead of one. Everything else is the
# paper-exact CPU config's, so the two compare one change at a time.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_cycles --seeds 3 --out runs/c_iterative_cycles
name: cpu_anchor_iterative_refined_cycles
seed: 107
num_envs: 64
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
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
    cycle_every: 250
  - name: refine
    episodes: 1000000000
    env_steps: 100000
    train: [coordinator]
    selection: reward
    init_from: iterative_best_median10
