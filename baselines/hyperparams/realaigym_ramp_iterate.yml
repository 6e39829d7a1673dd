# Further stages after realaigym_ramp.yml (the shipped agent's lineage; the lineage
# before had realaigym_ramp_stage2.yml between), each from the best agent of the
# one before (--hp init_model=RUN/best_model.zip --seed K; two seeds a stage side
# by side, the better one's best goes on): a short policy iteration. The first 2000 steps act with the agent and update nothing; its actor
# is held to 8000 (critic_warmup) while the critic learns the agent's values on
# its own data; then 1000 steps of actor updates, evaluated on the protocol every
# 50 (select_by: realaigym keeps the best, which the next stage starts from).
# About 8 minutes a stage with one other run beside it. The reward and starts are
# the second stage's: the protocol's criteria, every episode from exactly hanging.
default:
  policy: MlpPolicy
  n_timesteps: 9000
  learning_rate: 1.0e-4
  buffer_size: 100000
  batch_size: 256
  gamma: 0.99
  learning_starts: 2000
  target_entropy: -3.0
  policy_kwargs: {net_arch: [256, 256]}
  eval_freq: 50
  eval_episodes: 2
  checkpoint_freq: 5000
  select_by: realaigym
  fixed_start: [-1.5707963267948966, 0.0, 0.0, 0.0]
  init_model: runs/train/stage2/best_model.zip
  critic_warmup: 8000
PendubotSwingUp-v0:
  env_kwargs:
    {params: realaigym, target: top, dt: 0.002, substeps: 1, torque_limit: 6.0, episode_time: 5.0}
  env_wrapper:
    pendubot_gym.realaigym.torque_rate:TorqueRate:
      {command: ramp, max_rate: 20.0, repeat: 50, catch: true, catch_rule: basin, catch_horizon: 1.0,
       catch_bonus: 10.0, step_price: 1.5, height_price: 0.0, energy_price: 0.0,
       speed_limit: 20.0, speed_penalty: 150.0}
  energy_shaping: 10.0
