# SAC on the RealAIGym protocol's arm (python -m train --config this file):
# the protocol's env (realaigym arm, 6 N m, RK4 at 2 ms, 10 s) driven through
# TorqueRate, one decision per 10 ms, the reward the protocol's score linearised
# (pendubot_gym.realaigym.torque_rate). Scored by realaigym.score_agent.
default:
  policy: MlpPolicy
  n_timesteps: 600000
  learning_rate: 3.0e-4
  buffer_size: 600000
  batch_size: 256
  gamma: 0.995
  learning_starts: 5000
  policy_kwargs: {net_arch: [128, 128]}
  eval_freq: 25000
  checkpoint_freq: 25000
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 10.0}
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate: {max_rate: 20.0, repeat: 5}
  # Training starts: 30 % anywhere, 20 % near the top, the rest hanging (the
  # shipped run's first 73 000 steps had 50 % anywhere and none near the top).
  random_starts: 0.3
  target_starts: 0.2
# Residual SAC: the torque-rate correction on reference_policy(env, swingup="energy_fast").
residual:
  random_starts: 0.0
  target_starts: 0.0
  # The residual is a torque *rate*: exploration noise integrates, so keep it small.
  ent_coef: 0.005
  n_timesteps: 300000
  policy_kwargs: {net_arch: [128, 128], log_std_init: -3.0}
