# The paper's iterative and iterative refined agents (issue 12) at the best DDPG recipe of
# issue 11 (configs/gpu_warmstart_anchor.yaml: RESULTS.md, "DDPG from the cloned actor,
# anchored to it"): the actor starts as the shipped clone, the critic first learns its
# values alone, then the iterative schedule (one sub-policy trains at a time, cycling
# every 1,000 gradient updates: about 3 cycles of the 8 in the stage; observers,
# coordinator, PTanh and critic train throughout), held near the clone by
# ddpg.anchor_weight; then the paper's coordinator-only refinement, critic locked, from
# the stage's best-median-of-10 checkpoint. One run gives both agents:
# iterative_best_median10 and refine_best_reward. Budgets in env steps per seed, sized for
# five seeds (--seeds 5) at 512 envs each in about one 10-minute GPU command (the 3-seed
# anchored run: 2.4M env steps in 250 s on an H100); the run resumes across commands
# (--resume).
#   python -m mjx_posture.train --config anchor_iterative_refined --seeds 5 --out runs/a_iterative
# On a GPU, training then the drop protocol on both agents (and latest):
#   CONFIG=anchor_iterative_refined EVAL_ALSO="iterative_best_median10 refine_best_reward" \
#     bash benchmarks/gpu_warmstart.sh runs/a_iterative 420 --seeds 5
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
stages:
  - name: critic_warmup
    episodes: 1000000000
    env_steps: 500000
    train: [critic]
    tau: 0.05
    init_from: pretrained:clone_es
  - name: iterative
    episodes: 1000000000
    env_steps: 1500000
    train: [observers, policies, coordinator, ptanh, critic]
    cycle_policies: true
    cycle_every: 1000
  - name: refine
    episodes: 1000000000
    env_steps: 500000
    train: [coordinator]
    selection: reward
    init_from: iterative_best_median10
