# The team of `team_procedural.yaml` with planner-guided rovers, for teams trained on
# allocated goals: each rover's observation gains the offset to a point 1 m ahead on a grid
# plan to its current goal on its own estimated maps, re-planned every 5 s and at each new
# goal, and whether that plan avoids its obstacles (observation.rover_guide,
# lsrc_env/env/guides.py). The scouts' observations are those of `team_procedural.yaml`.
base: team_procedural
observation:
  rover_guide: true
science:
  goal_assignment: allocated
