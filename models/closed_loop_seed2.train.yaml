algo: ppo
seed: 2
total_timesteps: 100000
n_envs: 2
env:
  mode: cooperative
  config: pockets
  overrides: {}
  budget_m: 40.0
  max_episode_steps: 300
  rewards:
    w_info: 0.5
    w_route: 4.0
    w_effort: 0.01
    w_out_of_bounds: 0.1
  cooperative:
    rover_planner: grid
    rover_agent: closed_loop
    rover_wait_steps: 100
    replan_every: 40
    unknown_std_fraction: 0.75
    w_team: 1.0
policy:
  net_arch:
  - 64
  - 64
  activation: tanh
ppo:
  learning_rate: 0.0001
  n_steps: 512
  batch_size: 256
  n_epochs: 10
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
  every_steps: 20000
  episodes: 4
checkpoint:
  every_steps: 20000
  save_replay_buffer: false
pretrain:
  expert: route_leader
  steps: 10000
  epochs: 20
  learning_rate: 0.001
  log_std: -1.0
out_dir: out/closed_loop_seed2
smoke:
  total_timesteps: 1024
  out_dir: out/train_closed_loop_smoke
  env:
    budget_m: 10.0
    max_episode_steps: 80
  ppo:
    n_steps: 256
    batch_size: 128
    n_epochs: 2
  eval:
    every_steps: 512
    episodes: 1
  checkpoint:
    every_steps: 512
  pretrain:
    steps: 256
    epochs: 2
