# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) with the per-muscle
# coordinator, one of issue 12's item-4 changes: a softmax over the 8 sub-policies for
# each of the 22 muscles (8 x 22 weights) instead of one shared weight per sub-policy, so
# the coordinator-only refinement can mix sub-policies muscle by muscle. The clone it
# starts from (pretrained:clone_es) has the shared coordinator; its last layer is
# repeated for every muscle (networks.per_muscle_coordinator), so training starts from
# the same actions. Everything else is the paper-exact CPU config's, so the two compare
# one change at a time.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_permuscle --seeds 3 --out runs/c_iterative_permuscle
name: cpu_anchor_iterative_refined_permuscle
seed: 107
num_envs: 64
chunk_steps: 50
env:
  time_limit: 10.0
  drop_height: {uniform: [0.0, 0.1]}
network:
  per_muscle_coordination: true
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
