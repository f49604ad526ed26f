# Cooperative scout training in the closed loop: PPO on the scout of scout_rover_v0 over
# the pockets task, the rover driving at the same time (it plans on the live estimated maps,
# publishes its plan into the scout's route channel, re-plans and holds before unknown
# ground). The scout is paid for information along the routes and for the rover's progress
# (w_team). The policy starts from an imitation of the route-leading scout (pretrain), and
# PPO trains on in the closed loop. `python train.py --config configs/train_closed_loop.yaml
# --set seed=1` trains one seed; models/README.md holds the shipped seeds' card.
algo: ppo
seed: 0
total_timesteps: 100000      # PPO steps after the warm start (~5 min a seed, two at once on 2 cores: 1M took 3,185 s, 2026-12-24)
n_envs: 2                 # fields of one team batch (env.vectorization: batched)
env:
  mode: cooperative
  config: pockets
  overrides: {}
  budget_m: 40.0          # 200 steps at full trot
  max_episode_steps: 300
  rewards:
    w_info: 0.5
    w_route: 4.0
    w_effort: 0.01
    w_out_of_bounds: 0.1
  cooperative:
    rover_planner: grid
    rover_agent: closed_loop
    unknown_std_fraction: 0.75
    w_team: 1.0
policy:
  net_arch: [64, 64]
  activation: tanh
ppo:
  learning_rate: 1.0e-4
  n_steps: 512            # per env: 1024 steps per update
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
eval:
  every_steps: 20000
  episodes: 4
checkpoint:
  every_steps: 20000
  save_replay_buffer: false
pretrain:
  expert: route_leader    # the route-leading scout (lsrc_env/baselines/route_leader.py)
  steps: 10000            # expert steps collected in the closed loop (before PPO's steps)
  epochs: 20
  learning_rate: 1.0e-3
  log_std: -1.0           # action std 0.37 after the warm start
out_dir: out/train_closed_loop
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
