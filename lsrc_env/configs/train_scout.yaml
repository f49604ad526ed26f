# Learned scouting (issue 5): PPO on lsrc/ScoutCoverage-v0 over procedural fields.
# `python train.py` trains; `python train.py --smoke` is the few-thousand-step version the
# tests run. Every key is validated (lsrc_env/training/config.py): a misspelt key is an error.
algo: ppo                 # ppo | sac
seed: 0                   # model init, and the run key of the train-split field seeds
total_timesteps: 600000
n_envs: 2                 # fields of the batched engine (or env subprocesses: env.vectorization)
env:
  mode: coverage          # coverage: ScoutCoverage-v0 (virtual rovers);
                          # cooperative: scout_rover_v0 with scripted planning rovers
  vectorization: batched  # coverage: batched (n_envs fields in one engine, this process) |
                          # subprocess (n_envs ScoutCoverage-v0 copies in subprocesses) |
                          # copies (in this process); cooperative: batched (one team
                          # batch of n_envs fields) | copies (n_envs PettingZoo envs)
  config: procedural       # a shipped config name or a YAML path
  overrides: {}
  budget_m: 40.0          # the scout's walking budget: 200 steps at full trot (0.2 m/step)
  max_episode_steps: 400  # truncation (a scout that dawdles)
  rewards:                # scout reward weights, passed into the env config
    w_info: 1.0
    w_route: 2.0
    w_effort: 0.01
    w_out_of_bounds: 0.1
  cooperative:
    rover_planner: grid
    rover_wait_steps: 100
    replan_every: 40
    w_team: 0.1
policy:
  net_arch: [128, 128]
  activation: tanh
ppo:
  learning_rate: 3.0e-4
  n_steps: 1024           # per env: 2048 steps per update
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
sac:
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
eval:
  every_steps: 20000
  episodes: 8             # fixed validation-split seeds
checkpoint:
  every_steps: 50000
  save_replay_buffer: true
out_dir: out/train_scout
smoke:                    # train.py --smoke: ~2000 steps, short episodes
  total_timesteps: 2048
  out_dir: out/train_scout_smoke
  env:
    budget_m: 10.0
    max_episode_steps: 100
  ppo:
    n_steps: 256
    batch_size: 128
    n_epochs: 2
  sac:
    learning_starts: 256
    buffer_size: 10000
    batch_size: 64
  eval:
    every_steps: 1024
    episodes: 2
  checkpoint:
    every_steps: 1024
