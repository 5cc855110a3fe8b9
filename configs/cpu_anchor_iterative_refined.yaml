# The paper's iterative and iterative refined agents (issue 12) at the anchored recipe,
# sized for the 2-core CPU: configs/anchor_iterative_refined.yaml at the scale of the
# anchored CPU runs of issue 11 (docs/results/ws_cpu_anchor3: 64 envs, batch 256, 2
# updates per env step). The actor starts as the shipped clone, the critic first learns
# its values alone (target rate 0.05), then the iterative schedule (one sub-policy trains
# at a time, cycling every 750 gradient updates: each of the 8 gets one turn in the
# stage's 6,250 updates; observers, coordinator, PTanh and critic train throughout), held
# near the clone by ddpg.anchor_weight; then the paper's coordinator-only refinement,
# critic locked, from the stage's best-median-of-10 checkpoint. One run gives both agents:
# iterative_best_median10 and refine_best_reward. 400k env steps and 12.5k updates per
# seed. The 10-s episodes of the 64 envs end together about every 64k env steps, so each
# stage spans several such ends (the best-policy trackers need finished episodes).
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined --seeds 3 --out runs/c_iterative
name: cpu_anchor_iterative_refined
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
    cycle_every: 750
  - name: refine
    episodes: 1000000000
    env_steps: 100000
    train: [coordinator]
    selection: reward
    init_from: iterative_best_median10
