# A procedural field (SPEC §8): a 10 m x 10 m Gaussian random field of log strength from the
# GP's own kernel family (so map error measures the estimator, not kernel mismatch), with
# soft pockets, crust patches and relief. Every seed draws a new field. A trot-walking scout
# and an RHex with a 20 kg payload (critical strength 0.57 N/cm^3 on the terramechanics truth,
# 0.73 in its risk model: the soft pockets, 0.05-0.3 N/cm^3, trap it).
scenario:
  name: procedural
  resolution_m: 0.1
  procedural:
    width_m: 10.0
    height_m: 10.0
    kind: grf
    median_alpha_ncm3: 1.5
    sigma_log: 0.7
    length_scale_m: 0.5
    soft_pockets: 3
    soft_alpha_ncm3: [0.05, 0.3]
    soft_radius_m: [0.3, 0.8]
    crusts: 2
    elevation: true
map:
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  # The prior on the scout's own scale (its readings compress strong ground).
  prior_mean: running
scouts:
  - gait: trot_walk
    budget_m: 150.0
rovers:
  # An RHex with 20 kg: its truth is stranded below ~0.57 N/cm^3 (the soft pockets); with
  # 40 kg its risk model (alpha* 1.03) would call much of a field of median 1.5 N/cm^3
  # uncertain. A wheeled rover's truth is stranded below 0.07-0.18 N/cm^3 (0-100 kg), in the
  # softest pockets only.
  - type: rhex
    payload_kg: 20.0
risk:
  threshold: 0.5
science:
  # Random goals on firm ground (at least twice the rover's critical strength).
  n_targets: 2
  min_spacing_m: 3.0
  goal_tolerance_m: 0.5
limits:
  dt_s: 0.5
  # The 1 m zig-zag is ~115 m (~580 steps); then ~10 m of driving at 0.5 m/s.
  max_cycles: 1500
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
mission:
  lane_spacing_m: 1.0
  planners: [naive, potential_field, grid]
  closed_loop:
    # Midway between 1 m lanes the std of a 0.5 m length scale stays above half the prior
    # std: at the default 0.5 the closed-loop rover would wait for the whole walk (seeds 0-2,
    # 2026-12-23); at 0.75 it reaches what the scout-first rover reaches, sooner.
    unknown_std_fraction: 0.75
