# The team of `team_guided.yaml` (planner-guided rovers, allocated goals) with approach
# entries: each rover's header also gains its goal offset by max(distance, 2 m) and the
# guide offset by max(its length, the 1 m look-ahead), unit vectors far off and in
# proportion near (observation.rover_approach_m, lsrc_env/env/observer.py). By the field
# diagonal alone, the last metre to a goal and the guide point are a few hundredths.
base: team_guided
observation:
  rover_approach_m: 2.0
