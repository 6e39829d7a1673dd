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
  gamma: 0.995
  policy_kwargs: {net_arch: [64, 64]}
  # Observations normalised (VecNormalize; the statistics ship with the model).
  normalize: true
  # A balance-first curriculum: for the first 3M steps every training episode
  # starts near the top (within target_spread), so the agent learns to hold it
  # before it can swing up; then 40 % near the top, 30 % anywhere, 30 % hanging.
  # (Without it, 35M steps of PPO swung up and passed through the top but never
  # learned its feedback: the policy's gain there had the wrong sign.) --seed 3's
  # best evaluation (2.4M steps) holds the top in 100 % of nominal episodes; seeds
  # 0 and 1 do not learn. The shipped agent is TD3's (td3.yml), which learns with
  # either seed tried.
  balance_first: 3000000
  target_starts: 0.4
  random_starts: 0.3
  target_spread: [0.3, 1.0]
  # A smooth bonus for holding still at the top (train.shaping.TopBonus).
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
  # Half the training envs nominal, half randomized, and every evaluation on both
  # (the best model: the best mean return over them). On randomized the reference
  # ends most episodes stalled (the elbow's friction stops link 2 below the top
  # while the shoulder holds link 1 up), and even from the top it holds in only
  # 2 of 50: the elbow's friction topples its LQR (docs/lessons.md).
  condition: [nominal, randomized]
  eval_conditions: [nominal, randomized]
  residual_scale: 0.5
  balance_first: 0
  random_starts: 0.0
  target_starts: 0.2
  n_timesteps: 10000000
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
