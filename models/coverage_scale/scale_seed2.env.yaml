plugins: []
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
    cell_size_m: 1.0
    soft_pockets: 3
    soft_alpha_ncm3:
    - 0.05
    - 0.3
    soft_radius_m:
    - 0.3
    - 0.8
    crusts: 2
    elevation: true
map:
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  prior_mean: running
  fitness: true
  noise_from_r2: false
  fit_every: 0
  method: exact
  gp: incremental
scouts:
- gait: trot_walk
  start_xy: null
  budget_m: 40.0
  localisation: motion_capture
  position_noise_m: null
rovers:
- type: rhex
  payload_kg: 20.0
  start_xy: null
risk:
  threshold: 0.5
  max_slope_deg: 15.0
  clearance_m: 0.0
science:
  n_targets: 2
  min_spacing_m: 3.0
  w_discrepancy: 1.0
  w_fitness: 1.0
  w_information: 0.2
  goal_tolerance_m: 0.5
  clearance_m: 1.0
  targets_xy: null
  goal_assignment: every
  allocation_w_risk: 10.0
rewards:
  scout:
    w_route: 2.0
    w_effort: 0.01
    w_out_of_bounds: 0.1
    w_info: 1.0
  rover:
    w_progress: 1.0
    w_risk: 0.1
    w_science: 10.0
    w_stuck: 10.0
limits:
  dt_s: 0.5
  max_cycles: 400
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
observation:
  window_cells: 11
  layout: per_role
  route_aware: false
  route_corridor_m: 1.0
  route_unmapped_std: 0.5
truth:
  model: terramechanics
  soil: bekker
