# Scout training at scale (5M PPO steps a seed) on the batched engine, from an imitation of
# its teacher. The coverage task of configs/train_scout.yaml (ScoutCoverage-v0 on procedural
# fields, route-weighted information, 40 m budget) with 64 fields stepped as one batched
# engine in this process, PPO on 8,192-step rollouts, and the policy warm-started from the
# boustrophedon walk (pretrain). `python train.py --config configs/train_scale.yaml
# --set seed=1` trains one seed on one machine (~20-30 min on one core, 2026-12-25).
algo: ppo
seed: 0
total_timesteps: 5000000
n_envs: 64                # fields of one batched engine (env.vectorization: batched)
env:
  mode: coverage
  vectorization: batched
  config: procedural
  overrides: {}
  budget_m: 40.0          # 200 steps at full trot (0.2 m/step)
  max_episode_steps: 400
  rewards:
    w_info: 1.0
    w_route: 2.0
    w_effort: 0.01
    w_out_of_bounds: 0.1
policy:
  net_arch: [128, 128]
  activation: tanh
ppo:
  learning_rate: 3.0e-4
  n_steps: 128            # per env: 8,192 steps per update
  batch_size: 2048
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
eval:
  every_steps: 200000
  episodes: 8             # fixed validation-split seeds (the curve; dashed: the teacher)
checkpoint:
  every_steps: 1000000
  save_replay_buffer: false
pretrain:
  expert: boustrophedon   # the 1 m zig-zag (lsrc_env/agents/boustrophedon.py)
  steps: 40000            # expert steps, whole episodes on training fields
  epochs: 60
  learning_rate: 1.0e-3
  log_std: -1.0           # action std 0.37 after the warm start
  noise: 0.1              # DART: executed command + N(0, 0.1^2), the expert's own recorded
out_dir: out/train_scale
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
