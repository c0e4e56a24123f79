"""Simulated flight controllers: one MAVLink 2 vehicle per drone on its own loopback UDP port,
on the same virtual clock as the emulated radio. ArduPilot Copter by default (the behaviour a
companion computer can observe, from reference section 3.3 and what SITL was seen to do), PX4 by
`VehicleParams(personality="px4")`. Each controls on its own estimate, never on the truth."""

from .copter import SimulatedCopter
from .fleet import Fleet
from .modes import COPTER_MODE_NUMBERS, COPTER_MODES, px4_custom_mode, px4_mode_from_custom
from .params import VehicleParams

__all__ = ["COPTER_MODES", "COPTER_MODE_NUMBERS", "Fleet", "SimulatedCopter", "VehicleParams",
           "px4_custom_mode", "px4_mode_from_custom"]
