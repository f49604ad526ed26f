# The procedural field (procedural.yaml) grown to 100 m x 100 m ("big fields", docs/big_fields.md):
# the same GRF of log strength (the GP's own kernel, l = 0.5 m), soft pockets and crusts at
# the same density per m^2 as the 10 m field (3 and 2 per 100 m^2), relief. The true field keeps
# its 0.1 m cells (1 million) and the map its 0.25 m cells (160,000): at this size nothing needs
# a coarser grid. The local mapper (map.method: local) keeps a footstep's cost independent of
# the field (the exact one rewrites all 160,000 cells per footstep: ~20 ms after 650 footsteps).
scenario:
  name: procedural
  resolution_m: 0.1
  procedural:
    width_m: 100.0
    height_m: 100.0
    kind: grf
    median_alpha_ncm3: 1.5
    sigma_log: 0.7
    length_scale_m: 0.5
    soft_pockets: 300
    soft_alpha_ncm3: [0.05, 0.3]
    soft_radius_m: [0.3, 0.8]
    crusts: 200
    elevation: true
map:
  method: local
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  prior_mean: running
scouts:
  # 1 km of walking (~4,000 footsteps at 0.25 m): a tenth of the 1 m zig-zag over the field
  # (~10 km), so where the scout walks matters.
  - gait: trot_walk
    budget_m: 1000.0
rovers:
  - type: rhex
    payload_kg: 40.0
risk:
  threshold: 0.5
science:
  n_targets: 2
  min_spacing_m: 20.0
  goal_tolerance_m: 0.5
limits:
  dt_s: 0.5
  # 1 km at the trot's 0.2 m per step is ~5,000 steps; then up to ~140 m of driving at
  # 0.5 m/s (~560 steps) and a margin.
  max_cycles: 8000
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
