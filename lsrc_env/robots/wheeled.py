"""The wheeled rover: fixed axles, four driven rigid wheels (paper: 100 × 60 cm, payload 0–60 kg).

The paper gives the chassis, not the wheels. A rover of that size and class is the Clearpath
Husky A200 (50 kg, 99 × 67 cm); its published robot description
(``husky/husky``, ``husky_description/urdf/husky.urdf.xacro``) gives the wheels and the
belly: wheel radius 0.1651 m, width 0.1143 m, the bottom plate (the frame origin, "the
centre of the robot's bottom plate") 0.1651 − 0.03282 = 0.1323 m above the ground, 0.9874 m
long; between the wheels (track 0.5708 m) it is 0.5708 − 0.1143 = 0.4565 m wide. The rim
speed (0.5 m/s, the Husky tops at 1 m/s) and the motor torque (30 N m per wheel: a ~400 W per
side drive at 1 m/s gives ~33 N m per wheel) are this package's choices.

- risk model: granular RFT steady state of one wheel carrying a quarter of the weight
  (:class:`~lsrc_env.risk.maps.WheeledRover`);
- truth: Bekker/Wong–Reece rigid wheels and the chassis belly on the true ground under each
  wheel (:class:`~lsrc_env.terramechanics.vehicles.WheeledVehicle`).
"""

from __future__ import annotations

from lsrc_env.risk.maps import WheeledRover
from lsrc_env.risk.rft import WheeledParams
from lsrc_env.robots.base import Robot, register_robot
from lsrc_env.terramechanics.vehicles import WheeledHardware, WheeledVehicle

__all__ = ["HARDWARE", "RISK_PARAMS", "ROBOT"]

#: Mass without payload [kg] (Husky A200).
CHASSIS_MASS_KG = 50.0
#: Driven wheels sharing the load equally.
N_WHEELS = 4
#: Rigid wheel radius [m] and width [m] (Husky A200 description).
WHEEL_RADIUS_M = 0.1651
WHEEL_WIDTH_M = 0.1143
#: Outer length (x) and width (y), wheels included [m] (paper: 100 × 60 cm).
CHASSIS_LENGTH_M = 1.0
CHASSIS_WIDTH_M = 0.6
#: The chassis' flat bottom [m]: length, width between the wheels, ground clearance (Husky
#: A200 description).
BELLY_LENGTH_M = 0.9874
BELLY_WIDTH_M = 0.5708 - WHEEL_WIDTH_M
BELLY_CLEARANCE_M = WHEEL_RADIUS_M - 0.03282
#: Rim speed ωR at full command [m/s].
NOMINAL_SPEED_MPS = 0.5
#: Motor torque limit per wheel [N m].
TORQUE_LIMIT_NM = 30.0

#: The planners' RFT model of the rover.
RISK_PARAMS = WheeledParams(chassis_mass_kg=CHASSIS_MASS_KG, n_wheels=N_WHEELS,
                            wheel_radius_m=WHEEL_RADIUS_M, wheel_width_m=WHEEL_WIDTH_M,
                            nominal_speed_mps=NOMINAL_SPEED_MPS,
                            torque_limit_nm=TORQUE_LIMIT_NM)
#: The truth's vehicle.
HARDWARE = WheeledHardware(chassis_mass_kg=CHASSIS_MASS_KG, wheel_radius_m=WHEEL_RADIUS_M,
                           wheel_width_m=WHEEL_WIDTH_M, chassis_length_m=CHASSIS_LENGTH_M,
                           chassis_width_m=CHASSIS_WIDTH_M,
                           nominal_speed_mps=NOMINAL_SPEED_MPS,
                           torque_limit_nm=TORQUE_LIMIT_NM, belly_length_m=BELLY_LENGTH_M,
                           belly_width_m=BELLY_WIDTH_M, belly_clearance_m=BELLY_CLEARANCE_M)

ROBOT = register_robot(Robot(
    name="wheeled", summary="fixed-axle four-wheel rover, 50 kg, 33 cm rigid wheels, 0.5 m/s",
    risk_params=RISK_PARAMS, risk_model_class=WheeledRover,
    hardware=HARDWARE, vehicle_class=WheeledVehicle))
