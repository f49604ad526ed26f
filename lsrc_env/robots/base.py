"""A robot is one record: its hardware facts once, and the factories of its two physics.

A :class:`Robot` names a rover type (``rovers[i].type`` in a config) and builds, for a
payload,

- its **risk model** (:meth:`Robot.risk_model`): what the planners believe, a
  :class:`~lsrc_env.risk.maps.RoverModel` turning estimated strength into slip, speed and
  P(stuck) (:mod:`lsrc_env.risk`);
- its **truth vehicle** (:meth:`Robot.truth_vehicle`): how it really moves on the true
  ground under its contacts (:mod:`lsrc_env.terramechanics`).

The two are different physics and never import each other; what they share are the facts
of the hardware (mass, wheel or leg size, speed), written once in the robot's own module
(``lsrc_env/robots/<name>.py``) and handed to both. :func:`register_robot` makes a robot
known to configs, the env, the command line and the benchmarks.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

from lsrc_env.errors import check_payload_kg
from lsrc_env.registry import Registry

__all__ = ["ROBOTS", "Robot", "available_robots", "get_robot", "get_rover", "make_vehicle",
           "register_robot"]


@dataclass(frozen=True)
class Robot:
    """A registered rover type (module docstring).

    Attributes:
        name: the registry key (``rovers[i].type``).
        summary: one line for listings.
        risk_params: the risk model's parameters (a frozen dataclass, e.g.
            :class:`~lsrc_env.risk.rhex.RHexParams`), built from the hardware facts.
        risk_model_class: ``(params, payload_kg, name) ->`` a
            :class:`~lsrc_env.risk.maps.RoverModel`.
        hardware: the truth vehicle's hardware (a frozen dataclass, e.g.
            :class:`~lsrc_env.terramechanics.vehicles.RHexHardware`), from the same facts.
        vehicle_class: ``(hardware, payload_kg, soil=...) ->`` a terramechanics vehicle
            (``soil`` optional: a vehicle without it has its own soil)
            (``contact_offsets_m``, ``initial_state``, ``advance``, ``steady_state``,
            ``critical_alpha_ncm3``, ``crust_pressure_ncm2``).
    """

    name: str
    summary: str
    risk_params: Any
    risk_model_class: Callable[..., Any]
    hardware: Any
    vehicle_class: Callable[..., Any]

    def risk_model(self, payload_kg: float = 0.0, **overrides):
        """The planners' model of this robot carrying ``payload_kg`` [kg], with optional
        overrides of :attr:`risk_params` fields (``leg_width_m=0.03``).

        Raises:
            ValueError: a bad payload, or an unknown field (the allowed ones are named).
        """
        check_payload_kg(payload_kg)
        params = _replaced(self.risk_params, overrides, f"rover {self.name!r}", "parameter")
        return self.risk_model_class(params=params, payload_kg=payload_kg, name=self.name)

    def truth_vehicle(self, payload_kg: float = 0.0, soil: str = "bekker", **overrides):
        """The ground truth of this robot carrying ``payload_kg`` [kg] on the soil model
        ``soil`` (``truth.soil``: ``"bekker"`` or ``"chrono_twin"``), with optional
        overrides of :attr:`hardware` fields.

        Raises:
            ValueError: a bad payload or soil, or an unknown field (the allowed ones are
                named).
        """
        check_payload_kg(payload_kg)
        hardware = _replaced(self.hardware, overrides, repr(self.name), "hardware field")
        if _takes_soil(self.vehicle_class):
            return self.vehicle_class(hardware, payload_kg, soil=soil)
        # A plugin's vehicle may predate the soil models: it has its own soil.
        if soil != "bekker":
            raise ValueError(f"rover {self.name!r}: its truth vehicle "
                             f"{getattr(self.vehicle_class, '__name__', self.vehicle_class)!r} "
                             f"takes no soil model; truth.soil {soil!r} needs one")
        return self.vehicle_class(hardware, payload_kg)


def _takes_soil(factory) -> bool:
    """Whether a vehicle factory accepts a ``soil`` keyword."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "soil" or p.kind is p.VAR_KEYWORD for p in params)


def _replaced(params, overrides: dict, owner: str, what: str):
    if not overrides:
        return params
    allowed = [f.name for f in fields(params)]
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {what}(s) {unknown} for {owner}; allowed: "
                         f"{', '.join(allowed)}")
    return replace(params, **overrides)


#: Every registered robot by name, in registration order.
ROBOTS = Registry("robot")


def register_robot(robot: Robot) -> Robot:
    """Register ``robot`` under its name (configs then accept it as a rover ``type``).

    Raises:
        TypeError: not a :class:`Robot`. ValueError: the name is taken by another robot.
    """
    if not isinstance(robot, Robot):
        raise TypeError(f"register_robot takes a Robot, got {type(robot).__name__}")
    return ROBOTS.add(robot.name, robot, same=lambda a, b: a == b)


def available_robots() -> list[str]:
    """The registered robots' names."""
    return ROBOTS.names()


def get_robot(name: str) -> Robot:
    """The registered robot ``name``.

    Raises:
        ValueError: an unknown name (the message lists the registered ones).
    """
    return ROBOTS.lookup(name)


def get_rover(name: str, payload_kg: float = 0.0, **overrides):
    """The planners' risk model of robot ``name`` with a payload [kg] (and parameter
    overrides): ``get_robot(name).risk_model(payload_kg, **overrides)``."""
    return get_robot(name).risk_model(payload_kg, **overrides)


def make_vehicle(name: str, payload_kg: float = 0.0, soil: str = "bekker", **overrides):
    """The truth vehicle of robot ``name`` with a payload [kg] on a soil model (and hardware
    overrides): ``get_robot(name).truth_vehicle(payload_kg, soil, **overrides)``."""
    return get_robot(name).truth_vehicle(payload_kg, soil, **overrides)
