# PPO hyperparameters, a section per env over `default`.
default:
  policy: MlpPolicy
  n_timesteps: 1000000
  n_envs: 4
  n_steps: 1024
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 50000
  checkpoint_freq: 50000
PendubotSwingUp-v0:
  env_kwargs: {dt: 0.01}
PendubotThrow-v0:
  env_kwargs: {release: agent}
