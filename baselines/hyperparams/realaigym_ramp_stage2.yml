# Second stage of realaigym_ramp.yml (SAC from scratch on the RealAIGym protocol's
# arm, a torque knot every 100 ms): it starts from that run's best agent
# (init_model: runs/train/stage1, the first stage run with --out runs/train/stage1;
# or --hp init_model=RUN/best_model.zip) and prices what the protocol scores.
# Every episode starts exactly hanging (fixed_start, the protocol's start); the
# height and energy prices of the first stage, which pay for a fast swing-up the
# score does not value, are gone; step_price 1.5 per N^2 m^2 is about
# the smoothness criterion's price near 0.01 N m (the first stage's 1.0 is less).
# The first 3000 steps act with the trained agent and update nothing, and its actor
# is held for the first 15000 (critic_warmup) while the critic learns this reward:
# without the hold the first updates lost the swing-up (score 0 within 1000 steps).
# The first evaluation after the hold, 15k steps (18 min), scored 0.5971 (its
# first-stage agent 0.5752); every later one was lower (0-0.32 at 100-step spacing,
# lr 1e-5). select_by: realaigym keeps that one. That was with max_rate 60 (the
# first stage's then); from the max_rate 20 first stage the evaluations after the
# hold scored 0 (seed 0) and 0.586, 0, 0, 0.401, 0 (seed 1), below its start's
# 0.604, and the shipped lineage went from it to realaigym_ramp_iterate.yml.
default:
  policy: MlpPolicy
  n_timesteps: 20000
  learning_rate: 1.0e-4
  buffer_size: 100000
  batch_size: 256
  gamma: 0.99
  learning_starts: 3000
  target_entropy: -3.0
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 1000
  eval_episodes: 2
  checkpoint_freq: 5000
  select_by: realaigym
  fixed_start: [-1.5707963267948966, 0.0, 0.0, 0.0]
  init_model: runs/train/stage1/best_model.zip
  critic_warmup: 15000
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 5.0}
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {command: ramp, max_rate: 20.0, repeat: 50, catch: true, catch_rule: basin, catch_horizon: 1.0,
       catch_bonus: 10.0, step_price: 1.5, height_price: 0.0, energy_price: 0.0,
       speed_limit: 20.0, speed_penalty: 150.0}
  energy_shaping: 10.0
