# NASA Ames SSERVI LHS-1 testbed (paper, Analogue Mission 1; SPEC §8): 4 m x 6 m of tamped,
# raked and sifted 1 m cells. The Spirit scout senses with the Crawl N' Sense gait (0.05 m/s,
# a footstep every 0.12 m): the zig-zag of 5 lanes (at most 1 m apart) over the field is
# 31 m, ~260 footsteps (the paper's "more than 200") in ~620 s. The rover is the full-scale RHex with a 40 kg sensor payload
# (critical strength 0.82 N/cm^3 on the terramechanics truth, 1.03 in its risk model: it
# crosses raked ground and fails in the sifted cells).
scenario:
  name: ames_lhs1
map:
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  # The scout's toe compliance reads tamped ground (5.07 N/cm^3 by Traveler) as ~1.8, so the
  # Traveler-scale table mean (2.62) would be a prior on the wrong scale: use the running
  # mean of the scout's own readings.
  prior_mean: running
scouts:
  - gait: crawl_n_sense
    start_xy: [0.25, 0.25]
    budget_m: 40.0
rovers:
  - type: rhex
    payload_kg: 40.0
    # The tamped south-west corner (4.17 N/cm^3).
    start_xy: [0.5, 0.5]
risk:
  threshold: 0.5
science:
  n_targets: 2
  min_spacing_m: 2.0
  w_discrepancy: 1.0
  w_fitness: 1.0
  w_information: 0.2
  goal_tolerance_m: 0.3
limits:
  dt_s: 0.5
  # Scouting takes ~1240 steps at crawl speed; the rover then has ~180 s for its goals.
  max_cycles: 1600
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
mission:
  lane_spacing_m: 1.0
  planners: [naive, potential_field]
