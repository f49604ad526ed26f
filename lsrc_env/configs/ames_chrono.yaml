# The paper's Project Chrono twin of the Ames testbed (SPEC §8): every 1 m cell scaled to a
# uniform 3 m x 3 m cell, a 12 m x 18 m field. The rover is the RHex (27.4 kg) with an 80 kg
# payload (critical strength 1.30 N/cm^3 on the terramechanics truth, 1.65 in its risk model):
# it is immobilised in
# the medium-strength (raked) cells, as in the paper's Fig. 4C, and must keep to tamped ground
# (Fig. 4E).
scenario:
  name: ames_chrono
map:
  # Cells are 3 m and uniform: a 0.5 m map resolves them with 1/4 of the 0.25 m grid's cells.
  resolution_m: 0.5
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  # The scout's toe compliance reads tamped ground far below Traveler's scale: running prior.
  prior_mean: running
scouts:
  # The twin is a simulation; the trot-walk gait scouts the 216 m^2 in ~10 minutes (13 lanes,
  # 239 m, ~950 footsteps).
  - gait: trot_walk
    start_xy: [0.25, 0.25]
    budget_m: 300.0
rovers:
  - type: rhex
    payload_kg: 80.0
    # Tamped cell (x 0-3 m, y 0-3 m: 4.17 N/cm^3).
    start_xy: [1.5, 1.5]
risk:
  threshold: 0.5
science:
  # Two tamped cells (5.75 and 8.38 N/cm^3). The straight line to the first crosses the raked
  # 1.04 N/cm^3 cell (x 3-6 m, y 3-6 m), where the 80 kg RHex is immobilised; a safe route
  # keeps to the tamped column x < 3 m. From there the second is reachable in a straight line
  # over tamped ground.
  targets_xy: [[4.5, 7.5], [7.5, 16.5]]
  goal_tolerance_m: 0.5
limits:
  dt_s: 0.5
  # ~1200 scouting steps, then ~21 m of driving at 0.35 m/s (~120 steps).
  max_cycles: 2500
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
mission:
  lane_spacing_m: 1.0
  planners: [naive, potential_field]
