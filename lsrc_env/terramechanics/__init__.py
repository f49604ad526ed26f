"""Terramechanics truth: how rovers really move on the true regolith field.

Independent of the planners' risk models (:mod:`lsrc_env.risk` is never imported here):
Bekker pressure–sinkage, Janosi–Hanamoto shear and Wong–Reece rim stresses on one soil law
for every contact (:data:`SOILS`: ``bekker``, the consistent reading of the paper's App. A.2,
and ``chrono_twin``, the lab's SCM twin verbatim), with the environment's vehicles on top.

- :mod:`~lsrc_env.terramechanics.soil`: :class:`SoilModel`, :data:`SOILS`,
  :class:`BekkerSoil`, :func:`soil_from_alpha`, the width term as SCM computes it.
- :mod:`~lsrc_env.terramechanics.wheel`: Wong–Reece rim forces, the chassis belly, Bekker's
  closed-form sinkage, the wheel steady state.
- :mod:`~lsrc_env.terramechanics.legs`: the rotary-walking C-leg (bearing, stride), tripod
  stance.
- :mod:`~lsrc_env.terramechanics.vehicles`: :class:`WheeledVehicle`, :class:`RHexVehicle`
  (``contact_offsets_m``, ``initial_state``, ``advance``, ``steady_state``),
  :func:`drive_straight`. The robots' numbers live with the robots (:mod:`lsrc_env.robots`).
"""

from lsrc_env.terramechanics.legs import (
    TripodStance,
    c_leg_bearing_n,
    c_leg_contact_length_m,
    c_leg_sinkage_m,
    stride_fraction,
    tripod_stance,
)
from lsrc_env.terramechanics.soil import (
    SOILS,
    BekkerSoil,
    SoilModel,
    bearing_limit_alpha_ncm3,
    bekker_width_m,
    get_soil_model,
    plate_modulus_npm3,
    soil_from_alpha,
)
from lsrc_env.terramechanics.vehicles import (
    AdvanceResult,
    RHexHardware,
    RHexVehicle,
    SteadyState,
    StraightRun,
    WheeledHardware,
    WheeledVehicle,
    drive_straight,
)
from lsrc_env.terramechanics.wheel import (
    MAX_SLIP,
    Belly,
    RimForces,
    WheelSteadyState,
    rim_forces,
    wheel_static_sinkage_m,
    wheel_steady_state,
)

__all__ = [
    "MAX_SLIP",
    "SOILS",
    "AdvanceResult",
    "BekkerSoil",
    "Belly",
    "RHexHardware",
    "RHexVehicle",
    "RimForces",
    "SoilModel",
    "SteadyState",
    "StraightRun",
    "TripodStance",
    "WheelSteadyState",
    "WheeledHardware",
    "WheeledVehicle",
    "bearing_limit_alpha_ncm3",
    "bekker_width_m",
    "c_leg_bearing_n",
    "c_leg_contact_length_m",
    "c_leg_sinkage_m",
    "drive_straight",
    "get_soil_model",
    "plate_modulus_npm3",
    "rim_forces",
    "soil_from_alpha",
    "stride_fraction",
    "tripod_stance",
    "wheel_static_sinkage_m",
    "wheel_steady_state",
]
