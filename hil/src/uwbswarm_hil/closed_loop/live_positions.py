"""The radio's node positions in a closed loop: surveyed nodes where the scenario puts them,
drones where their simulated vehicles truly are.

The air model asks for positions at the instant a frame leaves the antenna, anywhere inside
the lockstep tick; a vehicle's state is known at the tick's start, so it is carried forward at
its true velocity (a drone at 12 m/s moves 12 cm in a 10 ms tick: without this the ranges
would lag the truth by that much).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..air.clock import PS_PER_S
from ..air.positions import Positions


class Vehicle(Protocol):
    @property
    def true_position_enu_m(self) -> NDArray[np.float64]: ...

    @property
    def true_velocity_enu_mps(self) -> NDArray[np.float64]: ...


class LivePositions:
    def __init__(self, scenario_positions: Positions, vehicles: Mapping[int, Vehicle]) -> None:
        self.static = scenario_positions
        self.vehicles = dict(vehicles)   # node index -> vehicle
        self.state_time_s = 0.0          # when the vehicles' states were last taken

    def __call__(self, true_ps: int) -> NDArray[np.float64]:
        positions = np.array(self.static.at(true_ps), dtype=np.float64)
        dt_s = max(0.0, true_ps / PS_PER_S - self.state_time_s)
        for index, vehicle in self.vehicles.items():
            positions[index] = vehicle.true_position_enu_m + dt_s * vehicle.true_velocity_enu_mps
        return positions
