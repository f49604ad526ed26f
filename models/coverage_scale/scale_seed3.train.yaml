algo: ppo
seed: 3
total_timesteps: 5000000
n_envs: 64
env:
  mode: coverage
  vectorization: batched
  config: procedural
  overrides: {}
  budget_m: 40.0
  max_episode_steps: 400
  rewards:
    w_route: 2.0
    w_info: 1.0
    w_effort: 0.01
    w_out_of_bounds: 0.1
  cooperative:
    rover_planner: grid
    rover_agent: waiting
    rover_wait_steps: 100
    replan_every: 40
    unknown_std_fraction: 0.75
    w_team: 0.1
    w_outcome: 10.0
    rover_time_s: 120.0
    w_plan: 0.0
    plan_clearance_m: 0.3
policy:
  net_arch:
  - 128
  - 128
  activation: tanh
ppo:
  learning_rate: 0.0003
  n_steps: 128
  batch_size: 2048
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
sac:
  learning_rate: 0.0003
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
eval:
  every_steps: 200000
  episodes: 8
checkpoint:
  every_steps: 1000000
  save_replay_buffer: false
pretrain:
  expert: boustrophedon
  steps: 40000
  epochs: 60
  learning_rate: 0.001
  log_std: -1.0
  noise: 0.1
out_dir: out/train_scale_s3
smoke:
  total_timesteps: 4096
  n_envs: 8
  out_dir: out/train_scale_smoke
  env:
    budget_m: 10.0
    max_episode_steps: 100
  ppo:
    n_steps: 256
    batch_size: 512
    n_epochs: 2
  eval:
    every_steps: 2048
    episodes: 2
  checkpoint:
    every_steps: 2048
  pretrain:
    steps: 300
    epochs: 2
