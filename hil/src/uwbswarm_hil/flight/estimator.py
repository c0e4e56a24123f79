"""What the flight controller believes: its position and velocity estimate, never the truth.

The estimate is kept as an error against the true state (estimate = truth + error), which makes
the sources of error explicit:
- GPS: a Gauss-Markov error per axis (a random walk that stays bounded: sigma gps_sigma_m,
  correlation time gps_error_tau_s); while the EKF uses GPS the horizontal estimate follows it.
- Height: always the barometer (ArduPilot's EK3_SRC1_POSZ default), its own Gauss-Markov error.
- External navigation (ODOMETRY / VISION_POSITION_ESTIMATE from the companion): each message pulls
  the estimate towards what it says, wherever the companion's own error puts it. Accepted only
  once the EKF has an origin (SET_GPS_GLOBAL_ORIGIN, or the first GPS position), as ArduPilot
  needs (reference section 3.4).
- Without aiding in the air the estimate dead-reckons: the residual accelerometer bias and noise
  integrate twice, so the error grows with the square of the time without a fix. On the ground
  with no aiding at all the EKF sits in constant-position mode (no drift).
The fusion is a second-order complementary filter (position and velocity corrected from the
innovation), stiff enough to behave like an EKF that trusts its sensor: a time constant of about
half a second.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .params import VehicleParams

FloatArray = npt.NDArray[np.float64]

FUSE_POS_GAIN = 2.0      # 1/s: innovation -> position correction
FUSE_VEL_GAIN = 1.5      # 1/s^2: innovation -> velocity correction
FUSE_EXTVEL_GAIN = 2.0   # 1/s: velocity innovation -> velocity correction
MAX_FUSE_INTERVAL_S = 0.25
NOISE_DRAWS = 8          # normal draws per step, always the same number (reproducible streams)


class Estimator:
    def __init__(self, params: VehicleParams, rng: np.random.Generator) -> None:
        self.params = params
        self.err_p = np.zeros(3)
        self.err_v = np.zeros(3)
        sigma_h, sigma_v = params.gps_sigma_m
        self._gps_scale = np.array([sigma_h, sigma_h, sigma_v])
        self.gps_err = rng.standard_normal(3) * self._gps_scale
        self._phi_cache: tuple[float, float, float, float, float] | None = None
        self.baro_err = float(rng.standard_normal()) * params.baro_sigma_m
        self.err_p[2] = self.baro_err
        # the bias the EKF has not learnt; a new draw for every vehicle
        self.bias = np.append(rng.standard_normal(2) * params.imu_bias_mps2 / math.sqrt(2.0), 0.0)
        self.gps_used = False
        self.extnav_last_s: float | None = None
        self.extnav_reset_counter: int | None = None
        self.aided_ever = False
        self.unaided_since_s: float | None = None

    # --- per step
    def propagate(self, dt_s: float, noise: FloatArray, *, in_air: bool, gps_used: bool,
                  extnav_fresh: bool, now_s: float) -> None:
        """Advance the error state by dt. noise: NOISE_DRAWS standard normals."""
        prm = self.params
        cache = self._phi_cache
        if cache is None or cache[0] != dt_s:
            phi = math.exp(-dt_s / prm.gps_error_tau_s)
            phi_b = math.exp(-dt_s / prm.baro_error_tau_s)
            cache = self._phi_cache = (dt_s, phi, math.sqrt(max(0.0, 1.0 - phi * phi)), phi_b,
                                       math.sqrt(max(0.0, 1 - phi_b * phi_b)))
        _, phi, shaping, phi_b, shaping_b = cache
        self.gps_err = self.gps_err * phi + (shaping * noise[0:3]) * self._gps_scale
        self.baro_err = self.baro_err * phi_b + shaping_b * float(noise[3]) * prm.baro_sigma_m
        self.gps_used = gps_used
        aided = gps_used or extnav_fresh
        if aided:
            self.aided_ever = True
            self.unaided_since_s = None
        elif self.unaided_since_s is None:
            self.unaided_since_s = now_s
        # horizontal inertial propagation
        accel_err = noise[4:6] * prm.imu_noise_mps2 / math.sqrt(dt_s) * (1.0 if in_air else 0.0)
        if not aided and in_air:
            accel_err = accel_err + self.bias[:2]
        if not aided and not in_air:
            self.err_v[:2] = 0.0  # constant-position / zero-velocity mode on the ground
        else:
            self.err_v[:2] += accel_err * dt_s
            self.err_p[:2] += self.err_v[:2] * dt_s
        if gps_used:
            self._fuse_horizontal(self.gps_err[:2] - self.err_p[:2], dt_s)
        # height: the barometer, always
        innov_z = self.baro_err - self.err_p[2]
        self.err_v[2] += (noise[6] * prm.imu_noise_mps2 / math.sqrt(dt_s) * (1.0 if in_air else 0.0)
                          + FUSE_VEL_GAIN * innov_z) * dt_s
        self.err_v[2] *= math.exp(-dt_s / 0.5)
        self.err_p[2] += (self.err_v[2] + FUSE_POS_GAIN * innov_z) * dt_s

    def _fuse_horizontal(self, innovation: FloatArray, dt_s: float) -> None:
        self.err_p[:2] += FUSE_POS_GAIN * innovation * dt_s
        self.err_v[:2] += FUSE_VEL_GAIN * innovation * dt_s

    def fuse_extnav(self, *, now_s: float, meas_err_p: FloatArray, meas_err_v: FloatArray | None,
                    reset_counter: int | None) -> None:
        """One external-navigation fix. meas_err_*: what it says minus the truth at arrival."""
        interval = MAX_FUSE_INTERVAL_S if self.extnav_last_s is None else \
            min(max(now_s - self.extnav_last_s, 0.0), MAX_FUSE_INTERVAL_S)
        reset = reset_counter is not None and self.extnav_reset_counter is not None \
            and reset_counter != self.extnav_reset_counter
        if reset or (not self.gps_used and not self.extnav_fresh(now_s)):
            # an estimator reset on the companion's side, or the first fix after none or after
            # a timeout: the EKF resets its position to it rather than converging slowly
            self.err_p[:2] = meas_err_p[:2]
            self.err_v[:2] = 0.0 if meas_err_v is None else meas_err_v[:2]
        elif not self.gps_used:
            self._fuse_horizontal(meas_err_p[:2] - self.err_p[:2], interval)
            if meas_err_v is not None:
                self.err_v[:2] += FUSE_EXTVEL_GAIN * (meas_err_v[:2] - self.err_v[:2]) * interval
        self.extnav_last_s = now_s
        self.extnav_reset_counter = reset_counter
        self.aided_ever = True
        self.unaided_since_s = None

    def extnav_fresh(self, now_s: float) -> bool:
        return self.extnav_last_s is not None and now_s - self.extnav_last_s <= self.params.extnav_timeout_s
