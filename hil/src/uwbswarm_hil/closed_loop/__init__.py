"""Closed loops on one virtual clock: emulated radio and firmware, daemons, simulated copters."""

from .harness import ClosedLoop, DroneRig, DroneSpec
from .live_positions import LivePositions

__all__ = ["ClosedLoop", "DroneRig", "DroneSpec", "LivePositions"]
