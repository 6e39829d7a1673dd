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
  n_timesteps: 10000000
  n_envs: 16
  n_steps: 256
  batch_size: 1024
  policy_kwargs: {net_arch: [64, 64]}
  # The shipped run: 30 % of the training episodes start anywhere, 20 % near the
  # top, for 13.7M steps at learning_rate 3e-4 and batch 1024; then (its history in
  # config.yml) 30 % near the top at 1e-4 and batch 2048 to refine the balance.
  random_starts: 0.3
  target_starts: 0.3
  learning_rate: 1.0e-4
  batch_size: 2048
  # From 22M steps on: a smooth bonus for holding still at the top (train.core.TopBonus).
  top_bonus: 1.0
  eval_freq: 200000
  checkpoint_freq: 200000
PendubotThrow-v0:
  # A 10 ms control step: an episode of at most 300 decisions, the throw's reward
  # at its end (the reference throws 1.26 m at this step, 1.30 m at 1 ms).
  env_kwargs: {release: agent, dt: 0.01}
  n_timesteps: 1500000
  n_envs: 8
  n_steps: 256
  batch_size: 512
  gamma: 0.999
  policy_kwargs: {net_arch: [64, 64]}
# Residual runs (--residual): the action net starts at zero, a small fixed-start std.
residual:
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
PendubotSwingUp-v0 residual:
  # A quarter of the training envs nominal, the rest randomized (trained on
  # randomized alone, the residual lost the nominal swing-up).
  condition: [nominal, randomized, randomized, randomized]
  residual_scale: 0.3
  random_starts: 0.0
  # Half of the training episodes start near the top: balancing under the
  # randomized plant (elbow friction, encoders) is where the reference fails first.
  target_starts: 0.5
  n_timesteps: 10000000
  # Exploration of 2.5 % of the limit: balancing torques are a few % of it.
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.5}
