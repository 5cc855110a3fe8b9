# Brax PPO on the paper's modular actor (mjx_posture.learn.ppo_actor), from the shipped
# clone, trained under perception and actuation noise after 0-10 cm drops: the learner
# that needs no action gradient, where DDPG's critic gives none (RESULTS.md). The actor
# keeps the clone's normaliser; the value is fitted first with the actor fixed.
#   python -m mjx_posture.ppo --config actor_from_clone --out runs/ppo_actor --seed 0
# The GPU recipe; the CPU pilot in RESULTS.md overrides num_envs, batch_size and the steps.
env:
  drop_height: {uniform: [0.0, 0.10]}
  obs_noise: {uniform: [0.0, 0.02]}
  act_noise: {uniform: [0.0, 0.08]}
network:
  value_hidden_layer_sizes: [256, 256, 256, 256, 256]
actor:
  init_from: pretrained:clone_es
  train: [observers, policies, coordinator, ptanh]
  init_std: 0.04            # DDPG's exploration noise, excitation units
  learn_std: true
  value_warmup_steps: 5000000
ppo:
  num_timesteps: 60000000
  num_envs: 2048
  episode_length: 1000      # 10 s
  unroll_length: 20
  batch_size: 256
  num_minibatches: 32
  num_updates_per_batch: 4
  learning_rate: 0.00003    # fine-tuning a policy that already stands
  entropy_cost: 0.0
  discounting: 0.99
  gae_lambda: 0.95
  reward_scaling: 1.0
  clipping_epsilon: 0.2
  max_grad_norm: 1.0
  normalize_observations: false
  num_evals: 8
  num_eval_envs: 256
  deterministic_eval: true
