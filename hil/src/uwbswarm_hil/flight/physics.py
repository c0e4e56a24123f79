"""The true motion: a point mass pushed by its thrust and the wind, stopped by the ground.

With motors running the attitude controller is assumed perfect: the commanded acceleration is
delivered (gravity already compensated), and the air adds linear drag towards the wind velocity
(mean wind plus Gauss-Markov gusts). With motors stopped (disarmed in the air, or a dead flight
controller) it falls under gravity and drag. The ground is a plane at the vehicle's starting
height: it cannot go below it, and touching it stops it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .control import GRAVITY_MPS2
from .params import VehicleParams

FloatArray = npt.NDArray[np.float64]
VERTICAL_GUST_SCALE = 0.3   # ours: vertical gusts are weaker than horizontal ones


class Airframe:
    def __init__(self, start_enu_m: FloatArray, params: VehicleParams) -> None:
        self.params = params
        self.p = np.array(start_enu_m, dtype=float)
        self.v = np.zeros(3)
        self.ground_up_m = float(self.p[2])
        self.gust = np.zeros(3)
        self.wind_mean = np.array(params.wind_enu_mps, dtype=float)
        self.last_accel = np.zeros(3)
        self.last_impact_mps = 0.0

    @property
    def on_ground(self) -> bool:
        return self.p[2] <= self.ground_up_m + 1e-6

    @property
    def height_m(self) -> float:
        return float(self.p[2] - self.ground_up_m)

    def wind(self) -> FloatArray:
        return self.wind_mean + self.gust

    def step(self, dt_s: float, accel_cmd: FloatArray | None, noise: FloatArray) -> None:
        """accel_cmd None: no thrust. noise: 3 standard normals for the gusts."""
        prm = self.params
        phi = math.exp(-dt_s / prm.gust_tau_s)
        scale = np.array([1.0, 1.0, VERTICAL_GUST_SCALE]) * prm.gust_sigma_mps
        self.gust = self.gust * phi + math.sqrt(max(0.0, 1.0 - phi * phi)) * noise * scale
        resting = self.on_ground and (accel_cmd is None or accel_cmd[2] <= 0.0)
        if resting:
            self.v[:] = 0.0
            self.p[2] = self.ground_up_m
            self.last_accel = np.zeros(3)
            return
        drag = prm.drag_per_s * (self.wind() - self.v)
        accel = drag + (np.array([0.0, 0.0, -GRAVITY_MPS2]) if accel_cmd is None else accel_cmd)
        self.v = self.v + accel * dt_s
        self.p = self.p + self.v * dt_s
        self.last_accel = accel
        if self.p[2] < self.ground_up_m:
            self.last_impact_mps = float(-self.v[2])
            self.p[2] = self.ground_up_m
            self.v[:] = 0.0
