# Residual SAC on the RealAIGym protocol's arm over a model-based base of our own
# (python -m train --residual --config this file): the optimised swing-up profile
# tracked by TVLQR, then the LQR at the top
# (pendubot_gym.realaigym.profile.profile_tvlqr, which scores 0.6905 on
# the protocol by itself). TorqueRate adds the agent's torque, asked (command
# "torque"), slewed at 20 N m/s and at most residual_scale of the limit, to the
# base's at every 2 ms step; from the base's hand-over to the LQR on the residual
# decays (catch), so it shapes the swing-up. Training episodes of 5 s from the
# env's perturbed starts, ended 1 s after the hand-over with catch_bonus; the
# actor held at zero for 10k steps while the critic learns the base's values.
# Rewards as realaigym_basin.yml's residual section. For --residual runs only
# (without it the file names no TorqueRate wrapper: a plain env).
default:
  policy: MlpPolicy
  n_timesteps: 300000
  learning_rate: 1.0e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.995
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0}
  ent_coef: 0.005
  residual_warmup: 10000
  eval_freq: 10000
  eval_episodes: 5
  checkpoint_freq: 10000
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 5.0}
  energy_shaping: 10.0
residual:
  select_by: realaigym
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {command: torque, max_rate: 20.0, repeat: 5, catch: true, catch_rule: switch, catch_horizon: 1.0,
       catch_bonus: 20.0, step_price: 1.0, height_price: 0.0, energy_price: 3.0,
       speed_limit: 20.0, speed_penalty: 150.0, residual_scale: 0.25, residual_base: tvlqr}
