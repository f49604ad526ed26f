"""Typed, validated configuration (YAML in ``configs/``).

Configs are data: a YAML file is loaded into the pydantic models below. Every model forbids
unknown keys, so a misspelt key fails at load time with its dotted path and the keys that are
allowed; a bad value fails with its path and the constraint it broke.

Example::

    from lsrc_env.config import load_config
    cfg = load_config("configs/white_sands.yaml")
    cfg.rovers[0].type        # 'wheeled'
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

SCENARIO_NAMES = ("ames_lhs1", "ames_chrono", "white_sands", "procedural")
ROVER_TYPES = ("rhex_lab", "rhex", "wheeled")
GAIT_NAMES = ("crawl_n_sense", "trot_walk")
PLANNER_NAMES = ("naive", "potential_field", "grid")

XY = Annotated[list[float], Field(min_length=2, max_length=2)]
NonNeg = Annotated[float, Field(ge=0.0)]
Pos = Annotated[float, Field(gt=0.0)]


class ConfigError(ValueError):
    """A configuration that does not validate; the message lists each bad key and why."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class ProceduralConfig(_Strict):
    """Parameters of the procedural field generator (used when ``scenario.name: procedural``).

    ``kind: grf`` draws log α from the GP's RBF kernel family (median, sigma_log,
    length_scale_m); ``patchwork`` draws Ames-like prepared cells of ``cell_size_m``. Soft
    pockets, crust patches and relief are layered on top.
    """

    width_m: Pos = 10.0
    height_m: Pos = 10.0
    kind: Literal["grf", "patchwork"] = "grf"
    median_alpha_ncm3: Pos = 1.5
    sigma_log: NonNeg = 0.7
    length_scale_m: Pos = 0.5
    cell_size_m: Pos = 1.0
    soft_pockets: Annotated[int, Field(ge=0, le=50)] = 3
    soft_alpha_ncm3: Annotated[list[Pos], Field(min_length=2, max_length=2)] = [0.05, 0.3]
    soft_radius_m: Annotated[list[Pos], Field(min_length=2, max_length=2)] = [0.3, 0.8]
    crusts: Annotated[int, Field(ge=0, le=50)] = 2
    elevation: bool = True


class ScenarioConfig(_Strict):
    """Which regolith field the episode runs on."""

    name: Literal["ames_lhs1", "ames_chrono", "white_sands", "procedural"] = "white_sands"
    resolution_m: Pos | None = None
    procedural: ProceduralConfig = ProceduralConfig()


class MapConfig(_Strict):
    """Kriging map settings (SPEC §4); the defaults are the paper's GP hyperparameters."""

    resolution_m: Pos = 0.25
    length_scale_m: Pos = 0.5
    signal_var: Pos = 5.0
    noise_var: Pos = 0.2
    prior_mean: Literal["scenario", "running"] | float = "scenario"
    fitness: bool = True


class ScoutConfig(_Strict):
    """One legged scout."""

    gait: Literal["crawl_n_sense", "trot_walk"] = "trot_walk"
    start_xy: XY | None = None
    budget_m: Pos = 150.0


class RoverConfig(_Strict):
    """One rover; ``type`` picks the locomotion model of ``lsrc_env.risk``."""

    type: Literal["rhex_lab", "rhex", "wheeled"] = "wheeled"
    payload_kg: NonNeg = 0.0
    start_xy: XY | None = None


class RiskConfig(_Strict):
    """Traversal risk: a cell is an obstacle where P(stuck) exceeds ``threshold`` or where the
    (LiDAR-known) slope exceeds ``max_slope_deg``."""

    threshold: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.5
    max_slope_deg: Annotated[float, Field(gt=0.0, le=90.0)] = 15.0


class ScienceConfig(_Strict):
    """Science reward map and target selection (SPEC §6)."""

    n_targets: Annotated[int, Field(ge=1, le=20)] = 2
    min_spacing_m: Pos = 3.0
    w_discrepancy: NonNeg = 1.0
    w_fitness: NonNeg = 1.0
    w_information: NonNeg = 0.2
    goal_tolerance_m: Pos = 0.5
    clearance_m: NonNeg = 1.0
    targets_xy: list[XY] | None = None


class ScoutRewardConfig(_Strict):
    """Scout reward = w_info * (uncertainty removed, weighted toward rover routes) - effort."""

    w_info: NonNeg = 1.0
    w_route: NonNeg = 2.0
    w_effort: NonNeg = 0.01
    w_out_of_bounds: NonNeg = 0.1


class RoverRewardConfig(_Strict):
    """Rover reward = progress + science - risk - immobilisation."""

    w_progress: NonNeg = 1.0
    w_science: NonNeg = 10.0
    w_risk: NonNeg = 0.1
    w_stuck: NonNeg = 10.0


class RewardConfig(_Strict):
    scout: ScoutRewardConfig = ScoutRewardConfig()
    rover: RoverRewardConfig = RoverRewardConfig()


class LimitsConfig(_Strict):
    """Time step, episode length and the immobilisation detector."""

    dt_s: Pos = 0.5
    max_cycles: Annotated[int, Field(ge=1)] = 2000
    stuck_window_s: Pos = 10.0
    stuck_min_progress_m: NonNeg = 0.05


class ObservationConfig(_Strict):
    """Egocentric map windows in the observations."""

    window_cells: Annotated[int, Field(ge=3, le=63)] = 11

    @field_validator("window_cells")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError("must be odd so the window is centred on the agent")
        return v


class MissionConfig(_Strict):
    """The mission runner (``lsrc mission``): scout region, lanes and the planners compared."""

    scout_region: Annotated[list[float], Field(min_length=4, max_length=4)] | None = None
    lane_spacing_m: Pos = 1.0
    planners: list[Literal["naive", "potential_field", "grid"]] = ["naive", "potential_field"]
    rover_index: Annotated[int, Field(ge=0)] = 0

    @field_validator("scout_region")
    @classmethod
    def _ordered(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not (v[0] < v[1] and v[2] < v[3]):
            raise ValueError("must be [xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax")
        return v

    def region_within(self, extent: tuple[float, float, float, float],
                      margin_m: float = 0.25) -> tuple[float, float, float, float]:
        """The rectangle to scout: ``scout_region``, else ``extent`` (xmin, xmax, ymin, ymax,
        metres) inset by ``margin_m`` so the footsteps stay off the field edge."""
        if self.scout_region is not None:
            return tuple(self.scout_region)
        xmin, xmax, ymin, ymax = extent
        return (xmin + margin_m, xmax - margin_m, ymin + margin_m, ymax - margin_m)


class EnvConfig(_Strict):
    """Everything an episode needs: field, agents, mapping, risk, science, rewards, limits."""

    scenario: ScenarioConfig = ScenarioConfig()
    map: MapConfig = MapConfig()
    scouts: Annotated[list[ScoutConfig], Field(min_length=0, max_length=8)] = [ScoutConfig()]
    rovers: Annotated[list[RoverConfig], Field(min_length=0, max_length=8)] = [RoverConfig()]
    risk: RiskConfig = RiskConfig()
    science: ScienceConfig = ScienceConfig()
    rewards: RewardConfig = RewardConfig()
    limits: LimitsConfig = LimitsConfig()
    observation: ObservationConfig = ObservationConfig()
    mission: MissionConfig = MissionConfig()

    @model_validator(mode="after")
    def _some_agent(self) -> EnvConfig:
        if not self.scouts and not self.rovers:
            raise ValueError("at least one scout or one rover is needed")
        return self


def _format_errors(err: ValidationError, source: str) -> str:
    """One line per bad key: its dotted name, then why and what is allowed.

    pydantic reports a value that fails every member of a union once per member, with the
    member's tag in the location (``map.prior_mean.float``); those are merged into one line
    under the key's own name.
    """
    problems: dict[str, list[str]] = {}
    for e in err.errors():
        loc = _key_path(e["loc"], keep_last=e["type"] == "extra_forbidden")
        name = ".".join(str(p) for p in loc) or "(top level)"
        if e["type"] == "extra_forbidden":
            parent = _model_at(EnvConfig, loc[:-1])
            allowed = ", ".join(parent.model_fields) if parent else "?"
            problems.setdefault(name, []).append(f"unknown key; allowed keys here: {allowed}")
        else:
            got = repr(e.get("input"))
            got = got if len(got) <= 60 else got[:57] + "..."
            msg = e["msg"].removeprefix("Value error, ")
            problems.setdefault(name, []).append(f"{msg} (got {got})")
    lines = [f"invalid configuration {source}:"]
    lines += [f"  {name}: {' | '.join(msgs)}" for name, msgs in problems.items()]
    return "\n".join(lines)


def _key_path(loc: tuple, keep_last: bool) -> tuple:
    """``loc`` without pydantic's union-member tags: only config keys and list indices.

    ``keep_last`` keeps a final unknown key (an ``extra_forbidden`` error names it).
    """
    out: list = []
    for j, part in enumerate(loc):
        if isinstance(part, int) or (keep_last and j == len(loc) - 1):
            out.append(part)
            continue
        model = _model_at(EnvConfig, tuple(out))
        if model is not None and part in model.model_fields:
            out.append(part)
    return tuple(out)


def _model_at(model: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    """The pydantic model class found by following ``loc`` from ``model`` (list indices skipped)."""
    import typing

    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        field = current.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        # Unwrap list[...] / Optional[...] / Annotated[...] down to a model class.
        for _ in range(4):
            args = [a for a in typing.get_args(ann) if a is not type(None)]
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                break
            if not args:
                break
            ann = next((a for a in args if isinstance(a, type) and issubclass(a, BaseModel)),
                       args[0])
        current = ann
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def config_from_dict(data: dict[str, Any] | None, source: str = "<dict>") -> EnvConfig:
    """Validate a plain dict into an :class:`EnvConfig`.

    Raises:
        ConfigError: listing every unknown key (with the allowed ones) and every bad value.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"invalid configuration {source}: the top level must be a mapping")
    try:
        return EnvConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_errors(err, source)) from None


def load_config(path: str | os.PathLike) -> EnvConfig:
    """Load and validate a YAML config file.

    Raises:
        FileNotFoundError: no such file.
        ConfigError: YAML syntax error, unknown key or bad value (named with its path).
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        raise ConfigError(f"invalid configuration {path}: not valid YAML: {err}") from None
    return config_from_dict(data, source=str(path))


def merge_overrides(cfg: EnvConfig, overrides: dict[str, Any]) -> EnvConfig:
    """A copy of ``cfg`` with nested ``overrides`` applied and re-validated."""

    def deep(base: dict, upd: dict) -> dict:
        out = dict(base)
        for k, v in upd.items():
            out[k] = deep(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
        return out

    return config_from_dict(deep(cfg.model_dump(), overrides), source="<overrides>")


def resolve_config(config: EnvConfig | dict | str | os.PathLike | None,
                   overrides: dict | None = None) -> EnvConfig:
    """An :class:`EnvConfig` from a config object, a dict, a YAML path or None (defaults),
    with nested ``overrides`` applied."""
    if config is None:
        cfg = config_from_dict({})
    elif isinstance(config, EnvConfig):
        cfg = config
    elif isinstance(config, dict):
        cfg = config_from_dict(config)
    elif isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
        cfg = load_config(config)
    else:
        raise TypeError(f"config must be an EnvConfig, dict, YAML path or None, got "
                        f"{type(config).__name__}")
    return merge_overrides(cfg, overrides) if overrides else cfg
