# SAC from scratch on the RealAIGym protocol's arm, one decision per 100 ms: the
# action is the torque at the decision's end, reached in 50 equal 2 ms steps
# (TorqueRate command "ramp", each step at most max_rate * 2 ms), so the torque is
# piecewise linear with knots 100 ms apart: the family in which CMA-ES found the
# 0.6905 profile (12 knots 0.1 s apart), and a swing-up of about 12 decisions
# instead of 120. The LQR catches on its basin (BasinSwitch) as in
# realaigym_basin.yml; training episodes of 5 s end 1 s after a catch with
# catch_bonus. Every second before the catch costs 1 + energy_price times the
# energy's gap + height_price times the tip's height below the top (without the
# height price the arm was pumped to the top's energy with link 2 swinging below
# link 1, and never caught); a joint faster than 20 rad/s ends the episode with a
# penalty of 150. max_rate 20 N m/s: knots at most 2 N m apart (the CMA-ES
# profile's largest step is 1.3 N m) and 2 ms steps of at most 0.04 N m. The
# shipped agent's first stage: 0.604 on the protocol at 90k decisions (76.5 min),
# with 2 training catches in 4100 episodes; with max_rate 60 (the lineage before)
# 0.575 at 35k (28 min), with 15 none above 0.08 to 74k (62 min).
# gamma 0.99 per 100 ms decision (a horizon of about 10 s): the bonus's discount
# prices a second of delay at about 0.1 catch_bonus, 1 unit with the bonus of 10,
# as the score's swing-up time does.
default:
  policy: MlpPolicy
  n_timesteps: 400000
  learning_rate: 3.0e-4
  buffer_size: 400000
  batch_size: 256
  gamma: 0.99
  learning_starts: 2000
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 5000
  eval_episodes: 5
  checkpoint_freq: 5000
  select_by: realaigym
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 5.0}
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {command: ramp, max_rate: 20.0, repeat: 50, catch: true, catch_rule: basin, catch_horizon: 1.0,
       catch_bonus: 10.0, step_price: 1.0, height_price: 2.0, energy_price: 10.0,
       speed_limit: 20.0, speed_penalty: 150.0}
  energy_shaping: 10.0
