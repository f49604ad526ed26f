"""sensing stage of the LSRC pipeline (see docs/DESIGN.md).

- :mod:`~lsrc_env.sensing.footstep`: simulated force–depth trace of one scout footstep (toe
  compliance, gaits, crusts, the calibrated between-press packing factor) and
  :func:`~lsrc_env.sensing.footstep.measure_footstep`.
- :mod:`~lsrc_env.sensing.estimator`: α̂_z and R² from a trace; the Traveler trace reader.
- :mod:`~lsrc_env.sensing.logs`: scout measurement logs.
"""

from lsrc_env.sensing.estimator import (
    ForceDepthTrace,
    PenetrationEstimate,
    TraceFormatError,
    estimate_penetration,
    read_traveler_trace,
)
from lsrc_env.sensing.footstep import (
    CALIBRATED_PRESS_STRENGTH_CV,
    GAITS,
    SPIRIT_TOE,
    TRAVELER_PRESS,
    TRAVELER_TOE,
    Gait,
    Toe,
    apparent_alpha_ncm3,
    measure_footstep,
    measure_footsteps,
    measure_ground,
    simulate_footstep,
)

__all__ = [
    "CALIBRATED_PRESS_STRENGTH_CV",
    "GAITS",
    "SPIRIT_TOE",
    "TRAVELER_PRESS",
    "TRAVELER_TOE",
    "ForceDepthTrace",
    "Gait",
    "PenetrationEstimate",
    "Toe",
    "TraceFormatError",
    "apparent_alpha_ncm3",
    "estimate_penetration",
    "measure_footstep",
    "measure_footsteps",
    "measure_ground",
    "read_traveler_trace",
    "simulate_footstep",
]
