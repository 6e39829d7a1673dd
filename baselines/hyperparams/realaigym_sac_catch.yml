# SAC on the RealAIGym protocol's arm with the LQR catch (python -m train --config
# this file): TorqueRate with catch, so the agent learns the swing-up and the
# reference's LQR holds the top once Block & Spong's switch catches (the division
# of the leaderboard's SAC + LQR entries). Training episodes of 5 s, ended 1 s
# after a catch the LQR holds, with catch_bonus. Neither recipe swung up within
# its budget (docs/lessons.md); kept so the attempt can be rerun and extended.
default:
  policy: MlpPolicy
  n_timesteps: 800000
  learning_rate: 3.0e-4
  buffer_size: 800000
  batch_size: 256
  gamma: 0.995
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 20000
  eval_episodes: 5
  checkpoint_freq: 20000
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 5.0}
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {max_rate: 30.0, repeat: 5, catch: true, catch_horizon: 1.0, catch_bonus: 80.0, step_price: 1.0}
  # Balance first: the first 60k steps start within 0.3 rad and 1 rad/s of the
  # top, then 40 % there, 20 % anywhere, 40 % hanging; energy shaping 10.
  balance_first: 60000
  target_starts: 0.4
  target_spread: [0.3, 1.0]
  random_starts: 0.2
  energy_shaping: 10.0
# Residual SAC (--residual): the rate added to reference_policy(env,
# swingup="energy_fast"), gated to its swing-up by its own switch; the actor held
# at zero for 20k steps while the critic learns.
residual:
  n_timesteps: 300000
  buffer_size: 300000
  learning_rate: 1.0e-4
  policy_kwargs: {net_arch: [128, 128], log_std_init: -3.0}
  ent_coef: 0.005
  residual_warmup: 20000
  eval_freq: 10000
  checkpoint_freq: 10000
  balance_first: 0
  target_starts: 0.0
  random_starts: 0.0
  energy_shaping: 0.0
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {max_rate: 10.0, repeat: 5, catch: true, catch_horizon: 1.0, catch_bonus: 80.0, step_price: 1.0}
