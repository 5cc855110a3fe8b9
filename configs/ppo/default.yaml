# Brax PPO on the standing task (python -m mjx_posture.ppo): the GPU recipe.
# Sections: env (make_env overrides), network (Brax make_ppo_networks), ppo (ppo.train).
# Sizes follow MuJoCo Playground's humanoid PPO recipes; 10 s episodes (1000 steps).
env:
  drop_height: {uniform: [0.0, 0.10]}
network:
  policy_hidden_layer_sizes: [256, 256, 256]
  value_hidden_layer_sizes: [256, 256, 256, 256, 256]
ppo:
  num_timesteps: 100000000
  num_envs: 4096
  episode_length: 1000
  unroll_length: 20
  batch_size: 512
  num_minibatches: 32
  num_updates_per_batch: 4
  learning_rate: 0.0003
  entropy_cost: 0.01
  discounting: 0.97
  reward_scaling: 1.0
  clipping_epsilon: 0.3
  max_grad_norm: 1.0
  normalize_observations: true
  num_evals: 10
  num_eval_envs: 256
  deterministic_eval: true
