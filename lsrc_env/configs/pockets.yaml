# The closed-loop learning task: firm ground (median 2.5 N/cm^3) with soft pockets
# (0.05-0.3 N/cm^3) on a flat 10 m x 10 m field; every seed draws a new one. An RHex with a
# 40 kg payload (stranded below 0.82 N/cm^3 on the terramechanics truth) starts on firm
# ground in the southern third and visits two firm targets. Its planner keeps the body
# 0.5 m clear of estimated obstacles (risk.clearance_m): without it the legs beside a pocket
# sink and strand the rover even on the true map (planning on the true obstacles with the
# grid planner: 4 of 10 test fields without the clearance, 15 of 16 with it; 2026-12-23).
# With a 40 m scouting budget most of the field stays unmapped: where the scout walks
# decides whether the rover's route is known.
scenario:
  name: procedural
  resolution_m: 0.1
  procedural:
    width_m: 10.0
    height_m: 10.0
    kind: grf
    median_alpha_ncm3: 2.5
    sigma_log: 0.4
    length_scale_m: 0.5
    soft_pockets: 6
    soft_alpha_ncm3: [0.05, 0.3]
    soft_radius_m: [0.3, 0.8]
    crusts: 2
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
  max_cycles: 1500
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
mission:
  lane_spacing_m: 1.0
  planners: [naive, potential_field, grid]
  closed_loop:
    unknown_std_fraction: 0.75
