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
  # The balance-first curriculum of ppo.yml: every training episode of the first
  # 150k steps starts near the top (within target_spread), then 40 % there, 30 %
  # anywhere and 30 % hanging; a smooth bonus for holding still at the top.
  n_timesteps: 600000
  buffer_size: 600000
  balance_first: 150000
  target_starts: 0.4
  random_starts: 0.3
  target_spread: [0.3, 1.0]
  top_bonus: 1.0
  eval_freq: 25000
  checkpoint_freq: 25000
PendubotThrow-v0:
  env_kwargs: {release: agent}
# Residual runs (--residual): a smaller learning rate.
residual:
  learning_rate: 3.0e-4
PendubotSwingUp-v0 residual:
  balance_first: 0
  target_starts: 0.0
  random_starts: 0.0
  top_bonus: 0.0
