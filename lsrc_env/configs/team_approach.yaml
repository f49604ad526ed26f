# The team of `team_guided.yaml` (planner-guided rovers, allocated goals) with approach
# entries: each rover's header also gains its goal offset by max(distance, 2 m) and the
# guide offset by max(its length, the 1 m look-ahead), unit vectors far off and in
# proportion near (observation.rover_approach_m, lsrc_env/env/observer.py). By the field
# diagonal alone, the last metre to a goal and the guide point are a few hundredths.
scenario:
  name: procedural
map:
  resolution_m: 0.25
  length_scale_m: 0.5
  signal_var: 5.0
  noise_var: 0.2
  prior_mean: running
scouts:
  - gait: trot_walk
    budget_m: 200.0
    localisation: gps
  - gait: trot_walk
    budget_m: 200.0
    localisation: gps
rovers:
  # The configured payloads are the one-rover default; a team mission replaces them with
  # its split of mission.team.payload_total_kg.
  - type: wheeled
    payload_kg: 20.0
  - type: rhex
    payload_kg: 20.0
risk:
  threshold: 0.5
observation:
  rover_guide: true
  guide_lookahead_m: 1.0
  guide_replan_s: 5.0
  rover_approach_m: 2.0
science:
  goal_assignment: allocated
  n_targets: 2
  min_spacing_m: 2.5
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
  planners: [naive, potential_field, grid]
  team:
    payload_total_kg: 40.0
    payload_step_kg: 5.0
    payload_bounds_kg: [[0.0, 40.0], [0.0, 40.0]]
    w_risk: 10.0
