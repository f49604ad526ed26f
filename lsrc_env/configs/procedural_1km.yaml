# The procedural field at 1 km x 1 km ("big fields", docs/big_fields.md). Coarser grids, as the
# memory needs: the true field on 0.5 m cells (4 million; at 0.1 m it would be 100 million cells,
# ~25 GB by the field's estimate) and the map on 1 m cells (1 million; at 0.25 m, 16 million cells
# would need ~8 GB of layers). The GRF keeps the GP's length scale l = 0.5 m, so the true field
# varies from one 0.5 m cell to the next and the 1 m map samples it at two length scales: the
# map shows the kriged strength at its cell centres, the footsteps between them still inform it
# (correlation 0.6 at 0.5 m). Soft pockets and crusts at a tenth of the 10 m field's density
# (0.3 and 0.2 per 100 m^2). The local mapper (map.method: local): the exact one would rewrite
# all million map cells per footstep.
scenario:
  name: procedural
  resolution_m: 0.5
  procedural:
    width_m: 1000.0
    height_m: 1000.0
    kind: grf
    median_alpha_ncm3: 1.5
    sigma_log: 0.7
    length_scale_m: 0.5
    soft_pockets: 3000
    soft_alpha_ncm3: [0.05, 0.3]
    soft_radius_m: [0.3, 0.8]
    crusts: 2000
    elevation: true
map:
  method: local
  resolution_m: 1.0
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  prior_mean: running
scouts:
  # 2 km of walking (8,000 footsteps): a scout walks a corridor, not the field. The memory
  # estimate holds the local map's tiles for the whole budget walked at the densest (0.5 m
  # lanes): 1.6 GB at 2 km; at 5 km (4.1 GB) the episode would be refused.
  - gait: trot_walk
    budget_m: 2000.0
rovers:
  - type: rhex
    payload_kg: 40.0
risk:
  threshold: 0.5
science:
  n_targets: 2
  min_spacing_m: 100.0
  goal_tolerance_m: 0.5
limits:
  dt_s: 0.5
  # 2 km at the trot's 0.2 m per step is ~10,000 steps; then up to ~1.4 km of driving at
  # 0.5 m/s (~5,600 steps) and a margin.
  max_cycles: 20000
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
