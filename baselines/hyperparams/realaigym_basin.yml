# SAC from scratch on the RealAIGym protocol's arm with the LQR catching on its
# basin (python -m train --config this file): TorqueRate with catch_rule "basin",
# so the agent learns the swing-up and the reference's LQR takes the arm wherever
# it is predicted to hold it on the nominal model (BasinSwitch), a target about
# six times larger than Block & Spong's catch windows. Training episodes of 5 s,
# ended 1 s after the catch with catch_bonus. The action is the torque asked,
# which the torque follows at up to 60 N m/s (command "torque"). Before the catch every second
# costs 1 + 30 |E - E*| / (E* - E_0) (energy_price 30: the energy's gap to the
# top's, which the frictionless arm stops paying once pumped, torque or not):
# strong enough to outweigh the criteria's costs of pumping. (A height price
# instead, height_price 10, taught SAC and TD3 to hold a tilted arm still.)
# A joint faster than 20 rad/s (the reference's swing-up: 11) ends the episode
# with a penalty of 150, more than the discounted cost of hanging for ever (62),
# so that no whirl is cheaper than hanging.
default:
  policy: MlpPolicy
  n_timesteps: 600000
  learning_rate: 3.0e-4
  buffer_size: 600000
  batch_size: 256
  gamma: 0.995
  learning_starts: 5000
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 20000
  eval_episodes: 5
  checkpoint_freq: 20000
  # best_model.zip: the best protocol score of the evaluations (the shipped model
  # of the first run was picked so by hand, from checkpoints kept every 20k steps)
  select_by: realaigym
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 5.0}
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {command: torque, max_rate: 60.0, repeat: 5, catch: true, catch_rule: basin, catch_horizon: 1.0,
       catch_bonus: 80.0, step_price: 1.0, height_price: 0.0, energy_price: 30.0,
       speed_limit: 20.0, speed_penalty: 150.0}
  energy_shaping: 10.0
# Residual SAC (--residual): the agent's torque (at most a quarter of the limit,
# slewed at 20 N m/s) added to reference_policy(env, swingup="energy_fast"), which
# keeps its own catch (Block & Spong's windows: with the basin rule the reference
# scores 0.299, not 0.433); the actor held at zero for 10k steps while the critic
# learns the reference's values; a catch bonus of 20 (its discount, not the
# score, is what prices the time to the catch: 80 made it about 19 per second at
# gamma 0.995, against 1 in the score).
residual:
  n_timesteps: 300000
  buffer_size: 300000
  learning_rate: 1.0e-4
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0}
  ent_coef: 0.005
  residual_warmup: 10000
  eval_freq: 10000
  checkpoint_freq: 10000
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {command: torque, max_rate: 20.0, repeat: 5, catch: true, catch_rule: switch, catch_horizon: 1.0,
       catch_bonus: 20.0, step_price: 1.0, height_price: 0.0, energy_price: 3.0,
       speed_limit: 20.0, speed_penalty: 150.0, residual_scale: 0.25}
