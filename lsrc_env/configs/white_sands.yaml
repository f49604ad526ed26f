# White Sands dune field (paper, Analogue Mission 2): 10 m x 15 m barchan slip face and
# interdune with crusts. The default mission: a trot-walking scout maps the transect, the
# wheeled rover goes to the crust targets, naive versus potential-field plan. Payload 60 kg:
# the paper's wheeled case (Fig. 4B, the 63 % share). Critical strength 0.12 N/cm^3 on the
# terramechanics truth, 0.21 in its risk model (RFT); the loose sand of the slip face and its
# tongue reads 0.05-0.3 N/cm^3. At 20 kg (alpha* 0.07) the naive rover crosses the tongue on
# 12 of 13 seeds (benchmarks/mission_seeds.py, docs/physics/terramechanics.md).
scenario:
  name: white_sands
map:
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  # The scout reads firm gypsum far below the Traveler's 17 N/cm^3 (toe compliance), so the
  # prior is the running mean of the scout's own readings.
  prior_mean: running
scouts:
  - gait: trot_walk
    budget_m: 400.0
    localisation: gps     # outdoors: footsteps located by GPS (presets: lsrc_env.config.LOCALISATION)
rovers:
  - type: wheeled
    payload_kg: 60.0
risk:
  threshold: 0.5
science:
  n_targets: 2
  min_spacing_m: 3.0
  # Targets are crusts: low model fitness (as the paper's scientists picked them).
  w_discrepancy: 0.0
  w_fitness: 1.0
  w_information: 0.05
  goal_tolerance_m: 0.5
limits:
  dt_s: 0.5
  max_cycles: 3000
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.05
mission:
  lane_spacing_m: 0.5
  planners: [naive, potential_field]
