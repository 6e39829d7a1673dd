# SAC hyperparameters, a section per env over `default` (rl-baselines3-zoo style).
# Run keys: n_timesteps, n_envs, env_kwargs, residual_scale, eval_freq,
# eval_episodes, checkpoint_freq, normalize; everything else goes to SAC(...).
default:
  policy: MlpPolicy
  n_timesteps: 300000
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 20000
  checkpoint_freq: 20000
PendubotSwingUp-v0:
  env_kwargs: {dt: 0.01}
  n_timesteps: 1000000
  buffer_size: 1000000
  policy_kwargs: {net_arch: [128, 128]}
  # Training starts: 30 % anywhere, 20 % near the top, the rest hanging (the
  # first 216 000 steps of the shipped run had 50 % anywhere and none near the top).
  random_starts: 0.3
  target_starts: 0.2
  eval_freq: 25000
PendubotThrow-v0:
  env_kwargs: {release: agent}
  n_timesteps: 200000
TwoLinkFlip-v0:
  n_timesteps: 100000
SpringAcrobotBalance-v0:
  n_timesteps: 100000
# Residual runs (--residual): small, fixed exploration around the reference.
residual:
  learning_rate: 3.0e-4
  ent_coef: 0.01
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0}
PendubotSwingUp-v0 residual:
  random_starts: 0.0
  # 40 % of the training episodes start near the top: balancing under the
  # randomized plant is where the reference fails first.
  target_starts: 0.4
  condition: randomized
  residual_scale: 0.5
  n_timesteps: 600000
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0}
TwoLinkFlip-v0 residual:
  # 1 ms control steps and a costly reference: one gradient step per 4 env steps.
  condition: randomized
  n_timesteps: 150000
  train_freq: 4
  eval_freq: 10000
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0}
ThreeLinkBalance-v0 residual:
  # 10 ms steps, a costly reference (the cyclic controller's jets): one gradient
  # step per 4 env steps.
  condition: randomized
  n_timesteps: 300000
  train_freq: 4
  eval_freq: 20000
  eval_episodes: 5
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0}
SpringAcrobotBalance-v0 residual:
  # 10 ms steps, a costly reference (3 ms a step): two envs, one nominal and one
  # randomized, and one gradient step per two env steps each; evaluated on randomized.
  condition: [nominal, randomized]
  n_envs: 2
  n_timesteps: 60000
  train_freq: 2
  eval_freq: 10000
  eval_episodes: 4
  # Success is within 0.01 rad of q^e at the end, and a constant torque of 0.2 %
  # of the limit already moves the equilibrium 0.012 rad: a small residual (2 %),
  # the critic trained for 10k steps before the actor moves (residual_warmup), and
  # a bonus for the successful steps (the reward is flat within the tolerance).
  residual_scale: 0.02
  residual_warmup: 10000
  success_bonus: 1.0
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0}
