r"""Scout-rover cooperation on a regolith field (PettingZoo, version 0).

| Property | Value |
|---|---|
| Import | `from lsrc_env import scout_rover_v0` |
| API | Parallel (`parallel_env`) and AEC (`env`, `raw_env`) |
| Agents | `scout_0 … scout_{S-1}`, `rover_0 … rover_{R-1}` (S, R and each rover's type: the config) |
| Render modes | `rgb_array` (uint8 H×W×3), `human`; `render_fps` = 1 / `limits.dt_s` |

**Description.** A legged scout walks ahead of rovers and measures regolith strength α_z with
every footstep (a simulated force-depth trace at the true field, least-squares α̂_z and R²).
The footsteps update, exactly and incrementally, Gaussian-process kriging maps of strength
(mean, latent std) and model fitness (R²). Each rover's risk model (RHex rotary walking,
wheeled granular RFT) turns the *estimated* maps into slip, speed and P(stuck) maps, which
the agents observe and the planners plan on. Rovers move by a different physics, the
terramechanics truth of their robots (`truth.model: terramechanics`, the default;
`lsrc_env.env.truth`): each rover's wheels or legs sink and slip on the *true* strength
under each contact (Bekker/Wong–Reece wheels, C-legs, ruts carried over between steps,
crusts that hold a light contact), so a bad plan really strands a rover, and so can a
plan the rover's own model believed safe. `truth.model: risk_model` is the simpler world
where a rover moves at its own model's speed at the true strength under its centre (only
the map can be wrong).

**Spaces** (generated from the env's `ObservationLayout`s; `env.observation_layout(agent)`
and `env.state_layout()` name every block and its slice):

<!-- BEGIN generated: spaces -->
| space | shape (k = `observation.window_cells`; G = map cells) | blocks, in order |
|---|---|---|
| action, every agent | `Box(-1, 1, (2,), float32)` | normalised `(vx, vy)`; the norm clipped to 1, times the agent's top speed |
| scout observation | `Box(-1, 1, (5 + 4·k²,), float32)`: 489 at k = 11 | `x, y, vx, vy, budget_left`; windows `map/mean, map/std, map/fitness, map/p_stuck` |
| rover observation | `Box(-1, 1, (7 + 4·k²,), float32)`: 491 at k = 11 | `x, y, vx, vy, goal_dx, goal_dy, goals_left`; windows `map/mean, map/std, map/fitness, map/p_stuck` |
| every agent, `obs_layout="shared"` | `Box(-1, 1, (10 + 4·k²,), float32)`: 494 at k = 11 | `is_scout, is_rover, x, y, vx, vy, budget_left, goal_dx, goal_dy, goals_left`; windows `map/mean, map/std, map/fitness, map/p_stuck` |
| scout, `route_aware=True` | `Box(-1, 1, (11 + 5·k²,), float32)`: 616 at k = 11 | `x, y, vx, vy, budget_left, route_dx, route_dy, scout_dx, scout_dy, rover_dx, rover_dy`; windows `map/mean, map/std, map/fitness, map/p_stuck, map/route` |
| every agent, shared and route-aware | `Box(-1, 1, (16 + 5·k²,), float32)`: 621 at k = 11 | `is_scout, is_rover, x, y, vx, vy, budget_left, goal_dx, goal_dy, goals_left, route_dx, route_dy, scout_dx, scout_dy, rover_dx, rover_dy`; windows `map/mean, map/std, map/fitness, map/p_stuck, map/route` |
| rover, `rover_guide=True` | `Box(-1, 1, (10 + 4·k²,), float32)`: 494 at k = 11 | `x, y, vx, vy, goal_dx, goal_dy, goals_left, guide_dx, guide_dy, guide_clear`; windows `map/mean, map/std, map/fitness, map/p_stuck` |
| rover, guided, `rover_approach_m=2` | `Box(-1, 1, (14 + 4·k²,), float32)`: 498 at k = 11 | `x, y, vx, vy, goal_dx, goal_dy, goals_left, guide_dx, guide_dy, guide_clear, near_dx, near_dy, guide_ux, guide_uy`; windows `map/mean, map/std, map/fitness, map/p_stuck` |
| state, `env.state()` | `Box(-1, 1, (5·(S+R) + 4·G,), float32)` | per agent `x, y, vx, vy, alive`; maps `map/mean, map/std, map/fitness, map/p_stuck` |
| state, route-aware | `Box(-1, 1, (5·(S+R) + 5·G,), float32)` | per agent `x, y, vx, vy, alive`; maps `map/mean, map/std, map/fitness, map/p_stuck, map/route` |
<!-- END generated: spaces -->

Positions are normalised by the field half-extent, velocities by the agent's top speed, goal
vectors by the field diagonal. The k×k windows are egocentric crops of the maps at
`map.resolution_m`: strength mean (log10 α over [-2, 2] onto [-1, 1]), latent std / √C,
fitness R², and P(stuck) (a rover's own; a scout's, the worst rover's). Outside the field
they read the prior strength, full uncertainty, fitness 1 and P(stuck) 1. Every entry comes
from the scout-built maps and the agents' own kinematics; none from the true field. The
shared layout (`obs_layout="shared"`) gives every agent one header with a role flag, for
parameter-sharing policies; a role's missing entries are 0. The route-aware blocks
(`route_aware=True`) are the offsets to the nearest unmapped cell of a rover's route, the
nearest other scout and the nearest rover, and a fifth window, the std inside the rovers'
route corridor; a rover's route is the plan it follows (`env.core.set_plan`) or else the
straight line through its remaining goals. The guide entries (`rover_guide=True`) are the
offset to a point 1 m ahead on a grid route to the rover's current goal on its own estimated
maps, and whether that route avoids its obstacles (`lsrc_env.env.guides`). The approach
entries (`rover_approach_m=A`) are the goal offset by max(distance, A m), and with the guide
its offset by max(its length, the look-ahead): unit vectors far off, in proportion near.

**Actions.** `(vx, vy)` in [-1, 1]², the norm clipped to 1, times the agent's top speed
(scout: its gait's speed; rover: its model's zero-slip speed). A live agent without an
action, an action of another shape, or a NaN/inf action raises `ValueError`; a non-numeric
one `TypeError`.

**Rewards.** Each agent's reward is the sum of its role's registered terms, each times its
scale `rewards.<role>.w_<term>`, and every scaled term is in its info as `reward/<term>`
(`lsrc_env.env.reward`; a new term is one decorated function):

<!-- BEGIN generated: rewards -->
| role | term (`reward/<term>` in infos) | scale key | default scale | what it is |
|---|---|---|---|---|
| scout | `effort` | `rewards.scout.w_effort` | 0.01 | −\|a\|² of the scout's command. |
| scout | `out_of_bounds` | `rewards.scout.w_out_of_bounds` | 0.1 | −1 when the command points out of the field. |
| scout | `info` | `rewards.scout.w_info` | 1 | Percent of the route-weighted map variance removed this step, for every scout (a team reward; cells near the rovers' routes weigh 1 + ``w_route`` times more). |
| rover | `progress` | `rewards.rover.w_progress` | 1 | Metres gained toward the current goal. |
| rover | `risk` | `rewards.rover.w_risk` | 0.1 | −(the estimated P(stuck) under the rover) × dt [s]. |
| rover | `science` | `rewards.rover.w_science` | 10 | Science goals reached this step. |
| rover | `stuck` | `rewards.rover.w_stuck` | 10 | −1 once, when the rover is immobilised. |
<!-- END generated: rewards -->

**Termination.** A scout terminates when its walking budget is spent; a rover when it is
immobilised (drove less than `limits.stuck_min_progress_m` in total over the last
`limits.stuck_window_s` while commanded at ≥ half speed on average, counting only the part
of the command the field edge allows) or has reached all its goals. Every agent is truncated
at `max_cycles`.

**Arguments** of `env`, `parallel_env` and `raw_env`:

- `config` (also positional): an `EnvConfig`, a dict, a YAML path, or the name of a shipped
  config (`"white_sands"`, `"ames_lhs1"`, `"ames_chrono"`, `"procedural"`, `"pockets"`,
  `"team"`); None is the shipped `white_sands` config.
- `max_cycles`: episode length in steps (overrides `limits.max_cycles`; an int).
- Flat keywords (MPE2 style) for the common changes, validated like the config:
  `n_scouts`, `n_rovers` (new agents copy the first), `rover` (the type of every rover),
  `payload_kg` (of every rover), `width_m`, `height_m` (the procedural field), `obs_layout`
  (`"per_role"` or `"shared"`: `observation.layout`), `route_aware` (a bool:
  `observation.route_aware`), `rover_guide` (a bool: `observation.rover_guide`),
  `rover_approach_m` (metres: `observation.rover_approach_m`).
- `render_mode`: None, `"rgb_array"` or `"human"`.
- `overrides`: nested dict merged into the config, e.g.
  `{"scenario": {"name": "ames_lhs1"}, "rovers": [{"type": "rhex", "payload_kg": 40}]}`.
- `field_generator`: a callable `rng -> RegolithField` drawing each episode's true field
  (Jumanji style); None uses the configured scenario. Must be picklable for pickling.

Deterministic under `reset(seed=...)` over whole episodes; picklable (`EzPickle`). `reset`
takes no options (any given is ignored with a `UserWarning` naming it).
"""  # noqa: E501 (the generated tables are one row a line)

from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv, env, parallel_env, raw_env

__all__ = ["ScoutRoverParallelEnv", "env", "parallel_env", "raw_env"]
