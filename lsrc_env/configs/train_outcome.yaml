# Scout training on the rover's outcome: the episode `lsrc evaluate` scores. While the scout
# walks, the rover stands at its start, plans on the live estimated maps and publishes every
# plan into the scout's route channel; when the scout's budget is spent it drives its plan on
# the final map (grid planner, 120 s), and the scout's last reward adds w_outcome x (goals
# reached / goals - immobilised); as the rover re-plans, potential-based shaping pays the
# change in the outcome its current plan would have on the true hazard (w_plan). The rest
# is the route-weighted information. The policy starts from an imitation of the
# route-leading scout (pretrain).
# `python train.py --config configs/train_outcome.yaml --set seed=1` trains one seed.
algo: ppo
seed: 0
total_timesteps: 500000      # PPO steps after the warm start (1,856-1,902 s a seed, three at once on 2 cores, 2026-12-24)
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
    rover_agent: drive_after
    unknown_std_fraction: 0.75
    w_team: 0.0             # the standing rover's step rewards are not the scout's
    w_outcome: 20.0         # +20 all goals, -20 immobilised at the start
    rover_time_s: 120.0     # lsrc evaluate's
    w_plan: 20.0            # plan shaping: the standing rover's plan scored on the true hazard
    plan_clearance_m: 0.3

policy:
  net_arch: [64, 64]
  activation: tanh
ppo:
  learning_rate: 1.0e-4
  n_steps: 512            # per env: 1024 steps per update
  batch_size: 256
  n_epochs: 10
  gamma: 0.995           # the outcome comes at the scout's last step (~200)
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
  expert: route_leader    # the route-leading scout (lsrc_env/agents/route_leader.py)
  steps: 10000            # expert steps collected in the closed loop (before PPO's steps)
  epochs: 20
  learning_rate: 1.0e-3
  log_std: -1.0           # action std 0.37 after the warm start
out_dir: out/train_outcome
smoke:
  total_timesteps: 1024
  out_dir: out/train_outcome_smoke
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
