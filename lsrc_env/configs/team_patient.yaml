# The team of `team_approach.yaml` (planner-guided rovers with approach entries, allocated
# goals) with an immobilisation three times as costly to a rover (rewards.rover.w_stuck 30,
# default 10). Trained with --gamma 0.999 (docs/learning.md): under the default 0.99 a rover
# that waits 200 steps (100 s) for the scouts' map values its goal at 0.13 of one reached
# now, so a policy learns to drive into unmapped ground that the holding heuristic waits for.
base: team_approach
rewards:
  rover:
    w_stuck: 30.0
