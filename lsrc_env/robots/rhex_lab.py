"""The paper's lab RHex prototype (Lab Validation): 0.4 kg, 20.5 × 10.5 cm body, C-legs 8 cm in
diameter and 1.1 cm wide, 1 Hz; about 0.16 m/s on compact sand, failing near
α* ≈ 0.05 N/cm³.

- risk model: rotary walking with h = 1 cm and Δt = 0.144 s, calibrated to the paper's lab
  numbers (no forward progress at α* = 0.050 N/cm³, v ≥ 0.1587 m/s for α ≥ 0.1 N/cm³;
  ``docs/physics/calibration.md``);
- truth: the RHex C-leg vehicle at this size; the body thickness (5 cm) is not in the paper.
"""

from __future__ import annotations

from lsrc_env.risk.maps import RHexRover
from lsrc_env.risk.rhex import RHexParams
from lsrc_env.robots.base import Robot, register_robot
from lsrc_env.terramechanics.vehicles import RHexHardware, RHexVehicle

__all__ = ["HARDWARE", "RISK_PARAMS", "ROBOT"]

MASS_KG = 0.4
LEG_RADIUS_M = 0.04
LEG_WIDTH_M = 0.011
BODY_LENGTH_M = 0.205
BODY_WIDTH_M = 0.105
BODY_THICKNESS_M = 0.05
GAIT_FREQUENCY_HZ = 1.0
#: The risk model's calibrated constants (fitted to the paper's lab numbers).
HIP_HEIGHT_M = 0.01
RESPONSE_TIME_S = 0.144

RISK_PARAMS = RHexParams(mass_kg=MASS_KG, leg_radius_m=LEG_RADIUS_M, leg_width_m=LEG_WIDTH_M,
                         gait_frequency_hz=GAIT_FREQUENCY_HZ, n_stance_legs=3,
                         hip_height_m=HIP_HEIGHT_M, response_time_s=RESPONSE_TIME_S)
HARDWARE = RHexHardware(mass_kg=MASS_KG, leg_radius_m=LEG_RADIUS_M, leg_width_m=LEG_WIDTH_M,
                        body_length_m=BODY_LENGTH_M, body_width_m=BODY_WIDTH_M,
                        body_thickness_m=BODY_THICKNESS_M,
                        gait_frequency_hz=GAIT_FREQUENCY_HZ)

ROBOT = register_robot(Robot(
    name="rhex_lab", summary="the paper's 0.4 kg lab RHex, 8 cm C-legs 1.1 cm wide, 1 Hz",
    risk_params=RISK_PARAMS, risk_model_class=RHexRover,
    hardware=HARDWARE, vehicle_class=RHexVehicle))
