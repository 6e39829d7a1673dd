# TD3 hyperparameters, a section per env over `default`.
default:
  policy: MlpPolicy
  n_timesteps: 300000
  learning_rate: 1.0e-3
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 20000
  checkpoint_freq: 20000
PendubotSwingUp-v0:
  env_kwargs: {dt: 0.01}
PendubotThrow-v0:
  env_kwargs: {release: agent}
# Residual runs (--residual): small exploration noise around the reference.
residual:
  learning_rate: 3.0e-4
