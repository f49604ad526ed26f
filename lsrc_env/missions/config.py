"""The mission runner's settings: the ``mission:`` section of a config file.

:class:`MissionConfig` (scouting region and lanes, the planners compared, the mission rover)
with its closed-loop (:class:`ClosedLoopConfig`) and team (:class:`TeamConfig`) parts;
:func:`load_mission` reads a config file's environment and mission sections together.
"""

from __future__ import annotations

import os
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator

from lsrc_env.agents.closed_loop_rover import HOLDS
from lsrc_env.config import (
    ConfigError,
    EnvConfig,
    NonNeg,
    PlannerName,
    Pos,
    StrictModel,
    config_from_dict,
    load_sections,
    validate,
)
from lsrc_env.errors import check_memory, format_extent
from lsrc_env.planning.base import W_RISK
from lsrc_env.planning.coverage import DEFAULT_LANE_SPACING_M, inset_region

#: When a closed-loop rover holds before unknown ground (:attr:`ClosedLoopConfig.hold`).
HOLD_MODES = HOLDS


class ClosedLoopConfig(StrictModel):
    """How a rover drives while the scouts are still mapping (``--mode closed-loop``).

    Attributes:
        replan_risk_change_m: re-plan when the estimated ∫P(stuck) ds along the rest of the
            route [m] differs from its value on the maps of the last plan by more than this.
        replan_period_s: re-plan at least this often while the maps change [s].
        lookahead_m: the stretch of the route ahead that must be known ground [m].
        unknown_std_fraction: ground is unknown where the estimated strength std exceeds
            this fraction of √map.signal_var (the prior std); the rover holds before it.
        hold: when the rover holds before unknown ground (:data:`HOLD_MODES`):
            ``unknown``, whenever it is ahead; ``deadline``, only while the rest of its plan
            still fits before the episode's end (``limits.max_cycles`` · ``dt_s``) with
            ``deadline_margin`` to spare, after which it drives on without holding again
            (re-planning on the live maps as before): the heuristic of a mission with a
            time limit; ``never``, it drives its plans from the first step.
        deadline_margin: with ``hold: deadline``, the rover stops holding once the time
            left is less than this many times its plan's remaining time [-].
    """

    replan_risk_change_m: NonNeg = 0.25
    replan_period_s: Pos = 30.0
    lookahead_m: Pos = 1.0
    unknown_std_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    hold: Literal["unknown", "deadline", "never"] = "unknown"
    deadline_margin: Annotated[float, Field(ge=1.0)] = 2.0


class TeamConfig(StrictModel):
    """A team mission: every configured rover drives, the targets and the payload are
    allocated among them on the scouted maps (:mod:`lsrc_env.missions.allocation`).

    Attributes:
        payload_total_kg: the science payload the team carries [kg], split among the rovers
            (their configured ``payload_kg`` is replaced).
        payload_step_kg: the split search's step [kg].
        payload_bounds_kg: per rover, [min, max] payload [kg]; None: [0, total] each.
        w_risk: weight of P(stuck) in the path cost (metres per metre at P(stuck) = 1).
    """

    payload_total_kg: NonNeg = 0.0
    payload_step_kg: Pos = 5.0
    payload_bounds_kg: list[Annotated[list[NonNeg], Field(min_length=2, max_length=2)]] | None \
        = None
    w_risk: NonNeg = W_RISK

    @field_validator("payload_bounds_kg")
    @classmethod
    def _bounds_ordered(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is not None and any(lo > hi for lo, hi in v):
            raise ValueError("each rover's bounds must be [min, max] with min <= max")
        return v

    def bounds(self, n_rovers: int) -> list[tuple[float, float]]:
        """Per rover (min, max) payload [kg]."""
        if self.payload_bounds_kg is None:
            return [(0.0, self.payload_total_kg)] * n_rovers
        return [(float(lo), float(hi)) for lo, hi in self.payload_bounds_kg]


class MissionConfig(StrictModel):
    """The mission runner's settings (the ``mission:`` section of a config file).

    Attributes:
        scout_region: [xmin, xmax, ymin, ymax] to scout [m]; None: the field inset by 0.25 m.
            Several scouts split it into strips of equal width across x, one each.
        lane_spacing_m: boustrophedon lane spacing [m].
        planners: registered planner names, run in this order from the same scouted state.
        rover_index: which configured rover the mission drives (the single-rover mission,
            the planner benchmark, and a team mission's one-rover comparison).
        closed_loop: the rover's settings in closed loop (:class:`ClosedLoopConfig`).
        team: a team mission's settings (:class:`TeamConfig`); None: one rover.
    """

    scout_region: Annotated[list[float], Field(min_length=4, max_length=4)] | None = None
    lane_spacing_m: Pos = DEFAULT_LANE_SPACING_M
    planners: Annotated[list[PlannerName], Field(min_length=1)] = ["naive", "potential_field"]
    rover_index: Annotated[int, Field(ge=0)] = 0
    closed_loop: ClosedLoopConfig = ClosedLoopConfig()
    team: TeamConfig | None = None

    @field_validator("scout_region")
    @classmethod
    def _ordered(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not (v[0] < v[1] and v[2] < v[3]):
            raise ValueError("must be [xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax")
        return v

    def check_against(self, env: EnvConfig, extent: tuple[float, float, float, float] | None
                      = None) -> None:
        """Raise ValueError if the settings do not fit ``env`` (its rovers; the field
        ``extent`` [m] if known: the scouting region must lie on the field, and its lanes
        must fit in the memory limit)."""
        if not env.scouts or not env.rovers:
            raise ValueError("a mission needs at least one scout and one rover in the config")
        if self.rover_index >= len(env.rovers):
            raise ValueError(f"mission.rover_index {self.rover_index} names no rover (the "
                             f"config has {len(env.rovers)}: 0..{len(env.rovers) - 1})")
        team = self.team
        if team is not None:
            if team.payload_bounds_kg is not None and len(team.payload_bounds_kg) != len(
                    env.rovers):
                raise ValueError(f"mission.team.payload_bounds_kg has "
                                 f"{len(team.payload_bounds_kg)} [min, max] pairs for "
                                 f"{len(env.rovers)} rovers (one pair per rover)")
            from lsrc_env.missions.allocation import payload_splits

            payload_splits(team.payload_total_kg, team.payload_step_kg,
                           team.bounds(len(env.rovers)))
        if extent is None:
            return
        field = format_extent(extent)
        if self.scout_region is not None:
            xmin, xmax, ymin, ymax = self.scout_region
            # The extent comes from cell arithmetic (10.000000000000002): a micrometre of slack.
            tol = 1e-6
            if (xmin < extent[0] - tol or xmax > extent[1] + tol or ymin < extent[2] - tol
                    or ymax > extent[3] + tol):
                raise ValueError(f"mission.scout_region {format_extent(self.scout_region)} "
                                 f"must lie on the field {field} (the scout measures only "
                                 "there)")
        region = inset_region(extent, self.scout_region)
        lanes = (region[1] - region[0]) / self.lane_spacing_m + 1
        check_memory(lanes * _LANE_BYTES, f"a boustrophedon of {lanes:.3g} lanes over "
                     f"{region[1] - region[0]:g} m", "use a larger mission.lane_spacing_m")


#: Memory of one boustrophedon lane while its waypoints are built [bytes] (two Python
#: tuples of floats, then two rows of an array).
_LANE_BYTES = 256


def mission_config_from_dict(data: dict | None, source: str = "<dict>") -> MissionConfig:
    """Validate a ``mission:`` section (raises ConfigError naming each bad key)."""
    return validate(MissionConfig, data, f"{source} (mission)")


def load_mission(config: EnvConfig | str | os.PathLike | dict | None,
                 mission: MissionConfig | dict | None = None
                 ) -> tuple[EnvConfig, MissionConfig]:
    """The environment and mission configs of a mission.

    Args:
        config: a YAML path or shipped config name (its ``mission:`` section is read too), an
            EnvConfig, a dict of env sections (a ``mission`` key in it is the mission
            section), or None (the defaults: White Sands).
        mission: mission settings that replace the file's section.
    """
    section: Any = None
    source = "<dict>"
    if config is None:
        env = config_from_dict({})
    elif isinstance(config, EnvConfig):
        env = config
    elif isinstance(config, dict):
        data = dict(config)
        section = data.pop("mission", None)
        env = config_from_dict(data)
    else:
        data, apps, source = load_sections(config)
        env = config_from_dict(data, source=source)
        section = apps.get("mission")
    if isinstance(mission, MissionConfig):
        cfg = mission
    elif mission is not None:
        cfg = mission_config_from_dict(mission)
    else:
        cfg = mission_config_from_dict(section, source=source if section is not None
                                       else "<dict>")
    try:
        cfg.check_against(env)
    except ValueError as err:
        raise ConfigError(f"invalid configuration {source}: {err}") from None
    return env, cfg
