# The pockets task (pockets.yaml) on a field of four times the area: 20 m x 20 m of firm
# ground (median 2.5 N/cm^3) with 24 soft pockets and 8 crusts (the same density per m^2), an
# RHex with 40 kg visiting two firm targets. For generalisation: scouts trained on the 10 m
# task, evaluated where the routes are longer and the same 40 m budget covers a quarter as
# much of the field (docs/learning.md, Training on the rover's outcome).
scenario:
  name: procedural
  resolution_m: 0.1
  procedural:
    width_m: 20.0
    height_m: 20.0
    kind: grf
    median_alpha_ncm3: 2.5
    sigma_log: 0.4
    length_scale_m: 0.5
    soft_pockets: 24
    soft_alpha_ncm3: [0.05, 0.3]
    soft_radius_m: [0.3, 0.8]
    crusts: 8
    elevation: false
map:
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  prior_mean: running
scouts:
  - gait: trot_walk
    budget_m: 40.0
rovers:
  - type: rhex
    payload_kg: 40.0
risk:
  threshold: 0.5
  clearance_m: 0.5
observation:
  # The scout sees the rovers' routes (their plans, or start->goal lines before a plan).
  route_aware: true
science:
  n_targets: 2
  min_spacing_m: 3.0
  goal_tolerance_m: 0.5
limits:
  dt_s: 0.5
  max_cycles: 3000
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
mission:
  lane_spacing_m: 1.0
  planners: [naive, potential_field, grid]
  closed_loop:
    unknown_std_fraction: 0.75
