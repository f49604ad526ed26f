"""Typed, validated configuration: one strict loader for every config of the project.

Configs are data: a YAML file (or a dict) is validated into the pydantic models below. Every
model forbids unknown keys, so a misspelt key fails at load time with its dotted path and the
keys allowed there; a bad value fails with its path and the constraint it broke. Names
(scenarios, rover types, gaits, planners) are checked against their registries when the
config is validated, so a registered plugin planner is as valid as a built-in one.

The machinery (:class:`StrictModel`, :func:`validate`, :func:`merge`, :func:`read_yaml`)
lives in :mod:`lsrc_env.schema` and serves the environment (:class:`EnvConfig`,
:func:`load_config`), the scenarios' parameters, the mission runner
(``lsrc_env.missions.config.MissionConfig``) and training
(``lsrc_env.training.config.TrainConfig``); this module re-exports it.

Every YAML and JSON file the project reads goes through :func:`read_yaml` /
:func:`read_json` (YAML text from the command line through :func:`parse_yaml`): a file above
:data:`MAX_CONFIG_BYTES` is refused before it is read, a document nested deeper than
:data:`MAX_CONFIG_DEPTH` or with more than :data:`MAX_CONFIG_NODES` values (aliases
expanded) before it is composed, each a :class:`ConfigError` naming the file and the limit.

A config file may hold, besides the environment's sections, sections of the applications
that run it (:data:`APP_SECTIONS`: ``mission``); the environment ignores those, and the
application that owns a section validates it.

Example::

    from lsrc_env.config import load_config
    cfg = load_config("white_sands")
    cfg.rovers[0].type        # 'wheeled'
"""

from __future__ import annotations

import operator
import os
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    AfterValidator,
    ConfigDict,
    Field,
    StrictBool,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from lsrc_env.errors import MAX_PAYLOAD_KG, check_memory, format_bytes
from lsrc_env.planning.base import W_RISK
from lsrc_env.schema import (
    MAX_CONFIG_BYTES,
    MAX_CONFIG_DEPTH,
    MAX_CONFIG_NODES,
    XY,
    ConfigError,
    LengthScale,
    NonNeg,
    Pos,
    StrictModel,
    Weight,
    _registered,
    _short_repr,
    deep_merge,
    format_errors,
    merge,
    parse_yaml,
    read_json,
    read_yaml,
    validate,
    validate_section,
    validate_value,
)

__all__ = [
    "APP_SECTIONS", "BASE_KEY", "DEFAULT_CONFIG", "MAX_CONFIG_BYTES", "MAX_CONFIG_DEPTH",
    "MAX_CONFIG_NODES",
    "MAX_CYCLES", "MAX_PAYLOAD_KG", "MAX_TEAM", "ConfigError",
    "EnvConfig", "LimitsConfig", "MapConfig", "ObservationConfig", "RewardConfig",
    "RiskConfig", "RoverConfig", "ScenarioConfig", "ScienceConfig", "ScoutConfig",
    "StrictModel", "TruthConfig", "available_configs", "budget_footsteps", "config_dirs",
    "config_from_dict", "deep_merge", "episode_bytes", "episode_parts", "find_config",
    "format_errors", "keyword_overrides", "load_config", "local_tile_bytes",
    "load_sections", "merge", "merge_overrides", "parse_yaml", "read_json",
    "read_yaml", "resolve_config", "validate",
]

#: Top-level sections a config file may hold for the applications (not the environment).
APP_SECTIONS = ("mission",)











def _scenario_names() -> list[str]:
    from lsrc_env.scenarios import available_scenarios

    return available_scenarios()


def _rover_names() -> list[str]:
    from lsrc_env.robots import available_robots

    return available_robots()


def _gait_names() -> list[str]:
    from lsrc_env.sensing.footstep import GAITS

    return list(GAITS)


def _planner_names() -> list[str]:
    from lsrc_env.planning import available_planners

    return available_planners()


ScenarioName = Annotated[str, AfterValidator(_registered("scenario", _scenario_names))]
RoverType = Annotated[str, AfterValidator(_registered("rover type", _rover_names))]
GaitName = Annotated[str, AfterValidator(_registered("gait", _gait_names))]
PlannerName = Annotated[str, AfterValidator(_registered("planner", _planner_names))]


#: At most this many scouts and this many rovers.
MAX_TEAM = 8
#: The immobilisation detector's window holds at most this many steps (stuck_window_s / dt_s).
MAX_WINDOW_STEPS = 10_000_000
#: The most env steps an episode may have (``limits.max_cycles``): years of simulated time
#: at the shipped 0.5 s step, and int-safe everywhere.
MAX_CYCLES = 100_000_000


class ScenarioConfig(StrictModel):
    """Which regolith field the episode runs on: a registered scenario
    (:mod:`lsrc_env.scenarios`) by ``name``, its field's cell size ``resolution_m`` (None: the
    scenario's default) and, for a scenario with parameters, their section under its own name
    (``procedural: {width_m: 20.0, ...}``; missing: its defaults)."""

    model_config = ConfigDict(extra="allow", frozen=True, validate_default=True,
                              allow_inf_nan=False)

    name: ScenarioName = "white_sands"
    resolution_m: Pos | None = None

    @classmethod
    def section_model(cls, key: str):
        """The parameter model of the scenario named ``key`` (the section it may hold)."""
        from lsrc_env.scenarios import SCENARIOS

        scenario = SCENARIOS.get(key)
        return None if scenario is None else scenario.Params

    @model_validator(mode="after")
    def _own_section(self) -> ScenarioConfig:
        extra = self.__pydantic_extra__ if self.__pydantic_extra__ is not None else {}
        params = self.section_model(self.name)
        for key in extra:
            if key == self.name and params is not None:
                continue
            allowed = ", ".join(["name", "resolution_m"] + ([self.name] if params else []))
            why = (f"scenario {self.name!r} has no parameters" if params is None
                   else f"the parameters of scenario {self.name!r} go under {self.name!r}")
            raise ValidationError.from_exception_data("ScenarioConfig", [InitErrorDetails(
                type=PydanticCustomError("unknown_section", "unknown key ({why}); allowed keys "
                                         "here: {allowed}", {"why": why, "allowed": allowed}),
                loc=(key,), input=extra[key])])
        if params is not None:
            extra[self.name] = validate_section(params, self.name, extra.get(self.name))
        return self

    @property
    def params(self):
        """The scenario's parameters (an instance of its ``Params``), or None."""
        return (self.__pydantic_extra__ or {}).get(self.name)

    @property
    def scenario(self):
        """The registered :class:`~lsrc_env.scenarios.base.Scenario`."""
        from lsrc_env.scenarios import get_scenario

        return get_scenario(self.name)

    @property
    def field_resolution_m(self) -> float:
        """The field's cell size [m]: ``resolution_m``, else the scenario's default."""
        return self.resolution_m or self.scenario.default_resolution_m


class MapConfig(StrictModel):
    """Kriging map settings (SPEC §4); the defaults are the paper's GP hyperparameters.

    ``noise_from_r2``: each footstep's noise variance in the strength GP is
    ``noise_var / max(R², 0.1)`` (a poor fit is a less certain reading). ``fit_every``: every
    this many footsteps the strength GP's length scale, signal and noise variance are fitted
    to the footsteps so far by maximum marginal likelihood and the maps rebuilt with them
    (0: the configured values throughout). The std channel of the observations stays
    normalised by the configured ``signal_var``. ``method``: ``exact`` (the exact incremental
    GP) or ``local`` (each tile of the map exact on the footsteps within 14 length scales of
    it: a footstep's cost and storage do not grow with the field; ``docs/local_mapper.md``).
    ``gp``: the exact kriging's arithmetic, ``"incremental"``
    (:class:`~lsrc_env.mapping.gp.IncrementalGP` pairs) or ``"batched"``
    (:class:`~lsrc_env.mapping.batched.BatchedGP` of one field, the batched engine's: a
    single env then equals a field of :mod:`lsrc_env.batched` to the bit; the same maps to
    round-off; no ``fit_every``, ``method: exact`` only).
    """

    resolution_m: Pos = 0.25
    length_scale_m: LengthScale = 0.5
    signal_var: Annotated[float, Field(gt=0.0, le=1e6)] = 5.0
    noise_var: Annotated[float, Field(gt=0.0, le=1e6)] = 0.2
    prior_mean: Literal["scenario", "running"] | Annotated[float, Field(gt=0.0, le=1e4)] = \
        "scenario"
    fitness: bool = True
    noise_from_r2: bool = False
    fit_every: Annotated[int, Field(ge=0)] = 0
    method: Literal["exact", "local"] = "exact"
    gp: Literal["incremental", "batched"] = "incremental"

    @model_validator(mode="after")
    def _batched_keeps_the_kernel(self) -> MapConfig:
        if self.gp == "batched" and self.fit_every:
            raise ValueError("gp 'batched' keeps the configured kernel; fit_every > 0 needs "
                             "gp 'incremental'")
        if self.gp == "batched" and self.method != "exact":
            raise ValueError("gp 'batched' is the exact map's arithmetic; method 'local' "
                             "needs gp 'incremental'")
        return self


#: Footstep localisation presets: (σ [m], correlation time τ [s]) of the error between where
#: a scout steps and where it believes it stepped (the paper: "motion capture (or GPS when
#: outside) and the robot's kinematics"; it gives no accuracy). Motion capture: millimetres
#: for the body, about 1 cm to the toe through the leg kinematics, independent per step.
#: GPS: a differential fix whose error drifts over tens of seconds; 0.1 m keeps the 0.5 m
#: White Sands lanes apart, as the paper's scout map shows them.
LOCALISATION = {"exact": (0.0, 0.0), "motion_capture": (0.01, 0.0), "gps": (0.1, 30.0)}


class ScoutConfig(StrictModel):
    """One legged scout.

    ``localisation``: where it believes its footsteps are (:data:`LOCALISATION`); the maps
    are built at the believed positions, the ground is pressed at the true ones.
    ``position_noise_m`` overrides the preset's σ.
    """

    gait: GaitName = "trot_walk"
    start_xy: XY | None = None
    budget_m: Pos = 150.0
    localisation: Literal["exact", "motion_capture", "gps"] = "motion_capture"
    # At most 10 m: a hundred times the GPS preset's 0.1 m.
    position_noise_m: Annotated[float, Field(ge=0.0, le=10.0)] | None = None

    @property
    def position_noise(self) -> tuple[float, float]:
        """``(σ [m], τ [s])`` of the footstep localisation error."""
        sigma, tau = LOCALISATION[self.localisation]
        return (sigma if self.position_noise_m is None else self.position_noise_m), tau


class RoverConfig(StrictModel):
    """One rover; ``type`` names a registered robot (:mod:`lsrc_env.robots`): its planners'
    risk model and its truth vehicle."""

    type: RoverType = "wheeled"
    payload_kg: NonNeg = 0.0
    start_xy: XY | None = None

    @field_validator("payload_kg")
    @classmethod
    def _payload_at_most(cls, v: float) -> float:
        if v > MAX_PAYLOAD_KG:
            raise ValueError(f"must be at most {MAX_PAYLOAD_KG:g} kg")
        return v


class RiskConfig(StrictModel):
    """Traversal risk: a cell is an obstacle where P(stuck) exceeds ``threshold`` or where the
    (LiDAR-known) slope exceeds ``max_slope_deg``; the obstacles are grown by ``clearance_m``
    [m] (cells within that distance of one are obstacles too), so that a planner treating
    the rover as a point keeps its body, not only its centre, off them. 0 (the default):
    not grown. About half the rover's width plus a map cell is the usual choice (0.5 m for
    the RHex on 0.25 m cells: under the terramechanics truth, legs beside a soft pocket
    sink and strand it although its centre never enters one)."""

    threshold: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.5
    max_slope_deg: Annotated[float, Field(gt=0.0, le=90.0)] = 15.0
    clearance_m: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0


class ScienceConfig(StrictModel):
    """Science reward map and target selection (SPEC §6).

    ``goal_assignment``: which targets each rover is sent to. ``every`` (the default): every
    rover visits every target in order. ``allocated``: at each reset the targets are split
    among the rovers on their estimated maps of that moment (the prior, before any
    footstep) by sequential rounds of a minimum-cost assignment of risk-weighted path costs
    (:func:`~lsrc_env.planning.targets.split_goals`, each metre weighted ``1 +
    allocation_w_risk`` · P(stuck)), what the team mission does; every rover gets at least
    one target, so it needs at least as many targets as rovers. Virtual rovers
    (``simulate_rovers=False``) keep every target.
    """

    n_targets: Annotated[int, Field(ge=1, le=20)] = 2
    min_spacing_m: Pos = 3.0
    w_discrepancy: Weight = 1.0
    w_fitness: Weight = 1.0
    w_information: Weight = 0.2
    goal_tolerance_m: Pos = 0.5
    clearance_m: NonNeg = 1.0
    # At least one: an empty list would give the rovers nothing to do (None: generated).
    targets_xy: Annotated[list[XY], Field(min_length=1)] | None = None
    goal_assignment: Literal["every", "allocated"] = "every"
    allocation_w_risk: Weight = W_RISK


class _TermScales(StrictModel):
    """The scales of one role's reward terms: ``w_<term>`` for every registered term of
    :mod:`lsrc_env.env.reward` (a :data:`Weight`; unset: the term's default), beside the
    role's own parameters (the declared fields)."""

    model_config = ConfigDict(extra="allow", frozen=True, validate_default=True,
                              allow_inf_nan=False)
    ROLE: ClassVar[str] = ""

    @classmethod
    def extra_keys(cls) -> list[str]:
        """The scale keys of the role's registered terms."""
        from lsrc_env.env.reward import REWARD_TERMS

        return [t.key for t in REWARD_TERMS[cls.ROLE].values()]

    @model_validator(mode="after")
    def _scales(self):
        from lsrc_env.env.reward import REWARD_TERMS

        extra = self.__pydantic_extra__ if self.__pydantic_extra__ is not None else {}
        terms = REWARD_TERMS[self.ROLE].values()
        keys = {t.key for t in terms}
        unknown = [k for k in extra if k not in keys]
        if unknown:
            raise ValidationError.from_exception_data(type(self).__name__, [
                InitErrorDetails(type="extra_forbidden", loc=(k,), input=extra[k])
                for k in unknown])
        for t in terms:
            extra[t.key] = validate_value(Weight, t.key, extra.get(t.key, t.default_scale))
        return self

    def scale(self, term: str) -> float:
        """The scale of ``term`` (its default if it was registered after this config)."""
        from lsrc_env.env.reward import REWARD_TERMS

        extra = self.__pydantic_extra__ or {}
        return extra.get(f"w_{term}", REWARD_TERMS[self.ROLE][term].default_scale)


class ScoutRewardConfig(_TermScales):
    """The scouts' reward: ``w_<term>`` per scout term (``info``, ``effort``,
    ``out_of_bounds``, and any registered), and the route weighting of ``info``: cells near a
    rover's route count 1 + ``w_route`` times more."""

    ROLE: ClassVar[str] = "scout"
    w_route: Weight = 2.0


class RoverRewardConfig(_TermScales):
    """The rovers' reward: ``w_<term>`` per rover term (``progress``, ``risk``, ``science``,
    ``stuck``, and any registered)."""

    ROLE: ClassVar[str] = "rover"


class RewardConfig(StrictModel):
    """The reward terms' scales per role (:mod:`lsrc_env.env.reward`)."""

    scout: ScoutRewardConfig = ScoutRewardConfig()
    rover: RoverRewardConfig = RoverRewardConfig()

    def scale(self, role: str, term: str) -> float:
        """The scale of ``role``'s reward term ``term``."""
        return getattr(self, role).scale(term)


class LimitsConfig(StrictModel):
    """Time step, episode length and the immobilisation detector."""

    dt_s: Annotated[float, Field(gt=0.0, le=60.0)] = 0.5
    max_cycles: Annotated[int, Field(ge=1, le=MAX_CYCLES)] = 2000
    stuck_window_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 10.0
    stuck_min_progress_m: NonNeg = 0.05

    @model_validator(mode="after")
    def _window_steps(self) -> LimitsConfig:
        # The detector holds stuck_window_s / dt_s steps (a deque of that length).
        if self.stuck_window_s / self.dt_s > MAX_WINDOW_STEPS:
            raise ValueError(f"stuck_window_s / dt_s = {self.stuck_window_s / self.dt_s:.3g} "
                             f"steps in the immobilisation window; at most "
                             f"{MAX_WINDOW_STEPS:.0e} (a larger dt_s or a shorter window)")
        return self


class ObservationConfig(StrictModel):
    """The observations: egocentric map windows, and the layout of the header.

    ``layout``: ``per_role`` (default) gives scouts ``x, y, vx, vy, budget_left`` and rovers
    ``x, y, vx, vy, goal_dx, goal_dy, goals_left`` before the windows; ``shared`` gives every
    agent one header (a role flag ``is_scout, is_rover``, then the union of both, 0 where a
    role has no such value), so one policy can serve both roles
    (:mod:`lsrc_env.env.observer`).

    ``route_aware`` (default off: the observations above, bit for bit) adds to a scout's
    observation what the rovers will need: ``route_dx, route_dy`` (the offset to the nearest
    unmapped stretch of a rover route), the offsets to the nearest other scout and rover,
    and a route window ``map/route`` (the estimated std in a corridor of half-width
    ``route_corridor_m`` around each rover's current route, 0 elsewhere). A route cell is
    unmapped while its std / √C exceeds ``route_unmapped_std``.

    ``rover_guide`` (default off) adds to a rover's header ``guide_dx, guide_dy,
    guide_clear``: the offset to the point ``guide_lookahead_m`` [m] ahead on a grid plan to
    its current goal on its estimated maps, made again every ``guide_replan_s`` [s] and at
    each new goal, and whether that plan avoids its obstacles (:mod:`lsrc_env.env.guides`).

    ``rover_approach_m`` (default None: off) adds to a rover's header ``near_dx, near_dy``,
    its goal offset by max(distance, rover_approach_m) [m], and with the guide ``guide_ux,
    guide_uy``, the guide offset by max(its length, guide_lookahead_m): unit vectors far
    off, in proportion near, so a policy can read its last metres (:mod:`lsrc_env.env.observer`).
    """

    window_cells: Annotated[int, Field(ge=3, le=63)] = 11
    layout: Literal["per_role", "shared"] = "per_role"
    route_aware: StrictBool = False  # "yes" or 1 is a mistake, not True
    route_corridor_m: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0
    route_unmapped_std: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.5
    rover_guide: StrictBool = False
    guide_lookahead_m: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0
    guide_replan_s: Annotated[float, Field(gt=0.0, le=1e4)] = 5.0
    rover_approach_m: Annotated[float, Field(gt=0.0, le=100.0)] | None = None

    @field_validator("window_cells")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError("must be odd so the window is centred on the agent")
        return v


class TruthConfig(StrictModel):
    """What really moves the rovers: the environment's ground truth.

    ``model``: ``terramechanics`` (default): Bekker wheels and rotary-walking C-legs on the
    true ground under every contact (:mod:`lsrc_env.env.truth`), physics the planners' risk
    models only approximate. ``risk_model``: each rover moves at the slip its own risk model
    gives at the true strength under its centre (the truth is the model: only the map can be
    wrong).

    ``soil``: the terramechanics truth's soil (:data:`lsrc_env.terramechanics.SOILS`):
    ``bekker`` (default), the consistent reading of the paper's App. A.2 (k_c = 0);
    ``chrono_twin``, the lab's SCM twin verbatim (k_c = −100 kN/m², c = 1.6 kPa, a 3 cm node
    grid), a named sensitivity case. Ignored by ``model: risk_model``.
    """

    model: Literal["terramechanics", "risk_model"] = "terramechanics"
    soil: Literal["bekker", "chrono_twin"] = "bekker"


#: Memory of an episode per map cell [bytes], with a margin over the measured peak (reset
#: and steps, 1-8 rovers: 370 per map cell). The same for both mapping methods: the local
#: mapper holds the same grid maps and layers (180 per map cell measured, 1 rover, 2026-12-24).
_MAP_CELL_BYTES = 512
#: The densest walk the local mapper's tile estimate assumes [footsteps per m²]: 0.5 m lanes
#: with a footstep every 0.25 m (the densest the package ships; docs/local_mapper.md).
LOCAL_DENSEST_FOOTSTEPS_PER_M2 = 8.0
#: The most tiles of a local mapper one footstep updates (tiles of side 2R: a footstep is
#: within R of at most one neighbour per axis).
LOCAL_TILES_PER_FOOTSTEP = 4


def budget_footsteps(cfg: EnvConfig) -> float:
    """The footsteps the scouts' budgets allow: Σ budget_m / step_length_m of each gait."""
    from lsrc_env.sensing.footstep import GAITS

    return float(sum(s.budget_m / GAITS[s.gait].step_length_m for s in cfg.scouts))


def local_tile_bytes(cfg: EnvConfig) -> float:
    """Estimate of what the tiles of a local mapper's two GPs (strength and fitness) hold
    once the scouts have spent their budgets [bytes]; 0 for ``map.method: exact``.

    Each of the N footsteps (:func:`budget_footsteps`) is stored in at most
    :data:`LOCAL_TILES_PER_FOOTSTEP` tiles: a kernel-table row (the tile's cells across and
    down) and a factor row of up to n_t floats, where n_t, the footsteps within R of a tile,
    is at most N and at most :data:`LOCAL_DENSEST_FOOTSTEPS_PER_M2` times the area within R
    of the tile, (T + 2R)². A denser walk than that is refused by the tiles' own check as
    they grow (:class:`~lsrc_env.mapping.local.LocalGP`).
    """
    if cfg.map.method != "local":
        return 0.0
    from lsrc_env.mapping.local import default_radius_m, default_tile_m

    n = budget_footsteps(cfg)
    radius = default_radius_m(cfg.map.length_scale_m)
    tile = default_tile_m(radius)
    n_tile = min(n, LOCAL_DENSEST_FOOTSTEPS_PER_M2 * (tile + 2.0 * radius) ** 2)
    # A tile's cells across plus down (the last of a row takes up to 1.5 T).
    width = 2.0 * 1.5 * tile / cfg.map.resolution_m
    rows = LOCAL_TILES_PER_FOOTSTEP * n
    return 2.0 * 8.0 * rows * (4.0 + width + 0.5 * n_tile)


def episode_bytes(cfg: EnvConfig) -> float:
    """The memory estimate of one episode of ``cfg`` [bytes]: its true field and its map
    grid (the per-cell margins above the measured peaks) and, with ``map.method: local``,
    the tiles the scouts' footsteps fill (:func:`local_tile_bytes`), for a batch of many
    episodes (``lsrc_env.views.vector_loop``, ``lsrc_env.batched``) to check before it builds
    them; a config whose own estimate exceeds the limit is refused when it is validated."""
    return sum(episode_parts(cfg).values())


def episode_parts(cfg: EnvConfig) -> dict[str, float]:
    """:func:`episode_bytes` by part: ``field``, ``map`` and ``tiles`` [bytes]."""
    from lsrc_env.scenarios.base import FIELD_CELL_BYTES

    sc = cfg.scenario
    width, height = sc.scenario.size_m(sc.params)
    res = sc.field_resolution_m
    field = (width / res) * (height / res) * FIELD_CELL_BYTES
    grid = max(width / cfg.map.resolution_m, 1.0) * max(height / cfg.map.resolution_m, 1.0)
    return {"field": field, "map": grid * _MAP_CELL_BYTES, "tiles": local_tile_bytes(cfg)}


class EnvConfig(StrictModel):
    """Everything an episode needs: field, agents, mapping, risk, science, rewards, limits.

    ``plugins``: modules (names or ``.py`` paths) imported before the rest is validated, so
    that the robots, scenarios and reward terms they register are valid names here
    (:mod:`lsrc_env.plugins`).

    Validation also refuses a field or map grid whose memory estimate exceeds the limit of
    :func:`lsrc_env.errors.check_memory` (``map.resolution_m: 1e-4``, a 100 km procedural
    field), naming the size and the key to change.
    """

    # First: the plugins register the names the other sections may use.
    plugins: list[str] = []
    scenario: ScenarioConfig = ScenarioConfig()
    map: MapConfig = MapConfig()
    scouts: Annotated[list[ScoutConfig], Field(min_length=0, max_length=MAX_TEAM)] = [
        ScoutConfig()]
    rovers: Annotated[list[RoverConfig], Field(min_length=0, max_length=MAX_TEAM)] = [
        RoverConfig()]
    risk: RiskConfig = RiskConfig()
    science: ScienceConfig = ScienceConfig()
    rewards: RewardConfig = RewardConfig()
    limits: LimitsConfig = LimitsConfig()
    observation: ObservationConfig = ObservationConfig()
    truth: TruthConfig = TruthConfig()

    @classmethod
    def extra_keys(cls) -> list[str]:
        """Top-level keys a config file may hold besides the environment's: the
        applications' sections (:data:`APP_SECTIONS`; named in an unknown-key error)."""
        return list(APP_SECTIONS)

    @field_validator("plugins")
    @classmethod
    def _load_plugins(cls, v: list[str]) -> list[str]:
        from lsrc_env.plugins import load_plugins

        load_plugins(v)
        return v

    @model_validator(mode="after")
    def _some_agent(self) -> EnvConfig:
        if not self.scouts and not self.rovers:
            raise ValueError("at least one scout or one rover is needed")
        return self

    @model_validator(mode="after")
    def _a_target_per_rover(self) -> EnvConfig:
        sc = self.science
        n = len(sc.targets_xy) if sc.targets_xy is not None else sc.n_targets
        if sc.goal_assignment == "allocated" and n < len(self.rovers):
            raise ValueError(f"science.goal_assignment 'allocated' gives every rover its own "
                             f"targets: {len(self.rovers)} rovers need at least as many "
                             f"targets, got {n} (raise science.n_targets or use 'every')")
        return self

    @model_validator(mode="after")
    def _episode_fits_in_memory(self) -> EnvConfig:
        """The field and the map each fit (checked as they are read); with the local mapper,
        the whole episode with the tiles its scouts' budgets fill must fit too."""
        if self.map.method == "local":
            parts = episode_parts(self)
            sc = self.scenario
            width, height = sc.scenario.size_m(sc.params)
            check_memory(sum(parts.values()),
                         f"the episode on the {width:g} m x {height:g} m field with "
                         f"map.method local (field {format_bytes(parts['field'])}, map grid "
                         f"{format_bytes(parts['map'])}, and the local map's tiles for "
                         f"{budget_footsteps(self):,.0f} footsteps of the scouts' budgets "
                         f"{format_bytes(parts['tiles'])})",
                         "use a smaller scouts[].budget_m, a larger map.resolution_m or a "
                         "larger scenario.resolution_m")
        return self

    @field_validator("scenario")
    @classmethod
    def _field_fits_in_memory(cls, v: ScenarioConfig) -> ScenarioConfig:
        v.scenario.check_memory(v.params, v.field_resolution_m)
        return v

    @field_validator("map")
    @classmethod
    def _map_fits_in_memory(cls, v: MapConfig, info: ValidationInfo) -> MapConfig:
        scenario = info.data.get("scenario")  # absent when the scenario itself is invalid
        if scenario is not None:
            width, height = scenario.scenario.size_m(scenario.params)
            nx, ny = width / v.resolution_m, height / v.resolution_m
            check_memory(max(nx, 1.0) * max(ny, 1.0) * _MAP_CELL_BYTES,
                         f"the map grid of {nx:.3g} x {ny:.3g} cells ({width:g} m x "
                         f"{height:g} m at {v.resolution_m:g} m)",
                         "use a larger map.resolution_m")
        return v




















def config_dirs() -> list[Path]:
    """Where configs are found by name: the package's own ``configs`` (installed), then the
    ``configs/`` folder of a source checkout."""
    here = Path(__file__).resolve().parent
    return [d for d in (here / "configs", here.parent / "configs") if d.is_dir()]


def available_configs() -> list[str]:
    """The names of the shipped configs (``white_sands``, ``ames_lhs1``, ...)."""
    return sorted({p.stem for d in config_dirs() for p in d.glob("*.yaml")})


def environment_configs() -> list[str]:
    """The shipped environment configs (not the training ones, whose top level is a
    training run with an ``env:`` section)."""
    return [n for n in available_configs() if not n.startswith("train_")]


def find_config(name_or_path: str | os.PathLike) -> Path:
    """A config file from a path, or from the name of a shipped config (``"white_sands"``).

    Raises:
        FileNotFoundError: neither an existing file nor a shipped config's name (the message
            lists the names).
    """
    path = Path(name_or_path)
    if path.is_file() or path.is_dir():
        return path
    name = os.fspath(name_or_path)
    if os.sep not in name and "/" not in name:
        stem = name.removesuffix(".yaml").removesuffix(".yml")
        for d in config_dirs():
            if (d / f"{stem}.yaml").is_file():
                return d / f"{stem}.yaml"
    raise FileNotFoundError(f"no config file {name!r} (and no shipped config of that name; "
                            f"shipped: {', '.join(available_configs()) or 'none'})")


#: The top-level key naming the config a file extends (:func:`load_sections`).
BASE_KEY = "base"


def _read_config_data(path: Path, chain: tuple[Path, ...] = ()) -> dict:
    """A config file's top-level mapping with its ``base:`` chain resolved (module doc of
    :func:`load_sections`)."""
    data = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"invalid configuration {path}: the top level must be a mapping of "
                          f"keys to values, got {type(data).__name__}")
    if BASE_KEY not in data:
        return data
    base = data.pop(BASE_KEY)
    if not isinstance(base, str) or not base:
        raise ConfigError(f"invalid configuration {path}: {BASE_KEY}: must be the name of a "
                          f"shipped config or a path to a YAML file, got {base!r}")
    # A path is read relative to the file that names it; a bare name may be a shipped config.
    near = path.parent / base
    try:
        base_path = (near if near.is_file() else find_config(base)).resolve()
    except FileNotFoundError as e:
        raise ConfigError(f"invalid configuration {path}: {BASE_KEY}: {e}") from None
    seen = (*chain, path.resolve())
    if base_path in seen:
        loop = " -> ".join(p.name for p in (*seen, base_path))
        raise ConfigError(f"invalid configuration {path}: {BASE_KEY}: configs extend each "
                          f"other in a loop ({loop})")
    return deep_merge(_read_config_data(base_path, seen), data)


def load_sections(name_or_path: str | os.PathLike) -> tuple[dict, dict[str, Any], str]:
    """A config file split into ``(environment sections, application sections, source)``.

    Application sections are the top-level keys in :data:`APP_SECTIONS`; their owners
    validate them.

    A top-level ``base:`` (:data:`BASE_KEY`) names a config the file extends: a path
    (relative to the file) or a shipped config's name. The base is read first (its own
    ``base:`` too); then the file's sections are merged on top of it, mappings key by key and
    lists (``scouts``, ``rovers``) or values replaced whole.

    Raises:
        FileNotFoundError: no such file or shipped config.
        ConfigError: not a mapping, or a ``base:`` that is not found, not a string, or part of
            a loop (each named).
    """
    path = find_config(name_or_path)
    data = _read_config_data(path)
    if isinstance(data.get("env"), dict) and not set(data) & set(EnvConfig.model_fields):
        raise ConfigError(f"invalid configuration {path}: this is a training configuration "
                          f"(train.py --config {path.stem}); an environment config is needed "
                          f"here (shipped: {', '.join(environment_configs())}); its env: "
                          f"section holds one")
    env = {k: v for k, v in data.items() if k not in APP_SECTIONS}
    return env, {k: v for k, v in data.items() if k in APP_SECTIONS}, str(path)


def config_from_dict(data: dict[str, Any] | None, source: str = "<dict>") -> EnvConfig:
    """Validate a plain dict into an :class:`EnvConfig`; its application sections
    (:data:`APP_SECTIONS`) are left to their owners, as in a file.

    Raises:
        ConfigError: listing every unknown key (with the allowed ones) and every bad value.
    """
    if isinstance(data, dict):
        data = {k: v for k, v in data.items() if k not in APP_SECTIONS}
    return validate(EnvConfig, data, source)


def load_config(name_or_path: str | os.PathLike) -> EnvConfig:
    """Load and validate a YAML config file, by path or by a shipped config's name; its
    application sections (:data:`APP_SECTIONS`) are left to their owners.

    Raises:
        FileNotFoundError: no such file or shipped config.
        ConfigError: not UTF-8, YAML syntax error, duplicate key, unknown key or bad value
            (named with its path).
    """
    env, _, source = load_sections(name_or_path)
    return config_from_dict(env, source=source)


def merge_overrides(cfg: EnvConfig, overrides: dict[str, Any]) -> EnvConfig:
    """A copy of ``cfg`` with nested ``overrides`` applied and re-validated."""
    return merge(cfg, overrides)


#: The shipped config an environment built without one runs (``parallel_env()``).
DEFAULT_CONFIG = "white_sands"


def resolve_config(config: EnvConfig | dict | str | os.PathLike | None,
                   overrides: dict | None = None) -> EnvConfig:
    """An :class:`EnvConfig` from a config object, a dict, a YAML path or shipped config
    name, or None (the shipped :data:`DEFAULT_CONFIG`), with nested ``overrides`` applied."""
    if config is None:
        cfg = load_config(DEFAULT_CONFIG)
    elif isinstance(config, EnvConfig):
        cfg = config
    elif isinstance(config, dict):
        cfg = config_from_dict(config)
    elif isinstance(config, str) or hasattr(config, "__fspath__"):
        cfg = load_config(config)
    else:
        raise TypeError(f"config must be an EnvConfig, dict, YAML path, config name or None, "
                        f"got {type(config).__name__}")
    return merge_overrides(cfg, overrides) if overrides else cfg


def _count(name: str, value, most: int | None = None, least: int = 0) -> int:
    """``value`` as an int >= ``least`` (an int-like, not a float or a bool) and at most
    ``most``, naming ``name`` (checked before a list of that many is made)."""
    try:
        if isinstance(value, bool):
            raise TypeError
        value = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an int, got {type(value).__name__} "
                        f"{_short_repr(value)}") from None
    if value < least:
        raise ValueError(f"{name} must be >= {least}, got {_short_repr(value)}")
    if most is not None and value > most:
        raise ValueError(f"{name} must be at most {most}, got {_short_repr(value)}")
    return value


def keyword_overrides(cfg: EnvConfig, *, n_scouts: int | None = None,
                      n_rovers: int | None = None, rover: str | None = None,
                      payload_kg: float | None = None, width_m: float | None = None,
                      height_m: float | None = None, max_cycles: int | None = None,
                      route_aware: bool | None = None, rover_guide: bool | None = None,
                      rover_approach_m: float | None = None) -> dict:
    """Nested overrides of ``cfg`` from the environments' flat keyword arguments (MPE2 style).

    Args:
        cfg: the config they apply to.
        n_scouts, n_rovers: how many scouts / rovers; new ones copy the config's first (or
            the defaults), without its start position.
        rover: the locomotion model of every rover (a registered rover type).
        payload_kg: the payload of every rover [kg].
        width_m, height_m: the field's size [m] (the procedural scenario only: the paper's
            scenarios have their testbeds' size).
        max_cycles: the episode length in steps (``limits.max_cycles``).
        route_aware: route-aware scout observations (``observation.route_aware``).
        rover_guide: planner guides in the rovers' observations (``observation.rover_guide``).
        rover_approach_m: approach entries in the rovers' observations, with this approach
            distance [m] (``observation.rover_approach_m``).

    Returns:
        The nested overrides (validated when merged into ``cfg``).

    Raises:
        TypeError: a count that is not an int (``max_cycles=1.5``, ``n_rovers=True``).
        ValueError: a negative count, more than MAX_TEAM scouts or rovers, or a size for a
            scenario that cannot be resized.
    """
    ov: dict = {}
    if route_aware is not None:  # validated by the config: a bool
        ov["observation"] = {"route_aware": route_aware}
    if rover_guide is not None:  # validated by the config: a bool
        ov.setdefault("observation", {})["rover_guide"] = rover_guide
    if rover_approach_m is not None:  # validated by the config: a number > 0
        ov.setdefault("observation", {})["rover_approach_m"] = rover_approach_m
    if max_cycles is not None:
        ov["limits"] = {"max_cycles": _count("max_cycles", max_cycles, least=1)}
    if n_scouts is not None:
        n = _count("n_scouts", n_scouts, MAX_TEAM)
        first = (cfg.scouts[0] if cfg.scouts else ScoutConfig()).model_dump()
        ov["scouts"] = [first if i == 0 else {**first, "start_xy": None} for i in range(n)]
    rovers = None
    if n_rovers is not None:
        n = _count("n_rovers", n_rovers, MAX_TEAM)
        first = (cfg.rovers[0] if cfg.rovers else RoverConfig()).model_dump()
        rovers = [first if i == 0 else {**first, "start_xy": None} for i in range(n)]
    if rover is not None or payload_kg is not None:
        rovers = rovers if rovers is not None else [r.model_dump() for r in cfg.rovers]
        for r in rovers:
            if rover is not None:
                r["type"] = rover
            if payload_kg is not None:
                r["payload_kg"] = payload_kg
    if rovers is not None:
        ov["rovers"] = rovers
    if width_m is not None or height_m is not None:
        sc = cfg.scenario
        ov["scenario"] = {sc.name: sc.scenario.resized(sc.params, width_m, height_m)}
    return ov
