"""The full-scale RHex rover: six C-legs in alternating tripods (paper: 8.2 kg body, 17.5 cm
C-legs, 54 × 39 × 12 cm; the simulation study's 27.4 kg plus 40–100 kg payload).

The paper does not give the legs' width. Its lab prototype's legs are measured, 8 cm in
diameter and 1.1 cm wide (Lab Validation): at the same proportions (geometric similarity,
the rule the risk model's hip height follows too) a 17.5 cm leg is 17.5 · 1.1 / 8 =
2.41 cm wide.

- risk model: rotary walking (Li et al. 2009, Qian et al. 2015;
  :class:`~lsrc_env.risk.maps.RHexRover`), its own constants carried over from the lab
  prototype (:mod:`lsrc_env.robots.rhex_lab`);
- truth: C-legs on the true ground under each leg, rotary walking in the geometry of the
  leg's circle (:class:`~lsrc_env.terramechanics.vehicles.RHexVehicle`).
"""

from __future__ import annotations

from lsrc_env.risk.maps import RHexRover
from lsrc_env.risk.rhex import RHexParams
from lsrc_env.robots import rhex_lab
from lsrc_env.robots.base import Robot, register_robot
from lsrc_env.terramechanics.vehicles import RHexHardware, RHexVehicle

__all__ = ["HARDWARE", "RISK_PARAMS", "ROBOT"]

#: Mass without payload [kg] (the paper's simulation study).
MASS_KG = 27.4
#: C-leg radius R [m] (17.5 cm diameter) and width [m] (the lab legs' width/diameter).
LEG_RADIUS_M = 0.0875
LEG_WIDTH_M = 2.0 * LEG_RADIUS_M * rhex_lab.LEG_WIDTH_M / (2.0 * rhex_lab.LEG_RADIUS_M)
#: Body length (x), width (y) and thickness [m] (paper: 54 × 39 × 12 cm).
BODY_LENGTH_M = 0.54
BODY_WIDTH_M = 0.39
BODY_THICKNESS_M = 0.12
#: Leg cycles per second at full command [Hz].
GAIT_FREQUENCY_HZ = 1.0

#: The planners' rotary-walking model. Its own constants come from the lab prototype's
#: calibration to the paper's lab numbers, nothing from the truth: an alternating tripod
#: (3 legs in stance), the hip height h/R and the elastic response time Δt of ``rhex_lab``.
RISK_PARAMS = RHexParams(
    mass_kg=MASS_KG, leg_radius_m=LEG_RADIUS_M, leg_width_m=LEG_WIDTH_M,
    gait_frequency_hz=GAIT_FREQUENCY_HZ, n_stance_legs=3,
    hip_height_m=LEG_RADIUS_M * rhex_lab.HIP_HEIGHT_M / rhex_lab.LEG_RADIUS_M,
    response_time_s=rhex_lab.RESPONSE_TIME_S)
#: The truth's vehicle.
HARDWARE = RHexHardware(mass_kg=MASS_KG, leg_radius_m=LEG_RADIUS_M, leg_width_m=LEG_WIDTH_M,
                        body_length_m=BODY_LENGTH_M, body_width_m=BODY_WIDTH_M,
                        body_thickness_m=BODY_THICKNESS_M,
                        gait_frequency_hz=GAIT_FREQUENCY_HZ)

ROBOT = register_robot(Robot(
    name="rhex", summary="RHex rover, 27.4 kg, six 17.5 cm C-legs in alternating tripods, 1 Hz",
    risk_params=RISK_PARAMS, risk_model_class=RHexRover,
    hardware=HARDWARE, vehicle_class=RHexVehicle))
