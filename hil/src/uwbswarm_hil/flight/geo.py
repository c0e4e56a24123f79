"""Exact WGS84 conversions for the simulated vehicles, fast enough to run per telemetry message.

`uwbswarm.geodesy` (pymap3d) is the project's reference; it costs about 200 us a call, which a
fleet sending tens of positions a second each would spend mostly converting. This module does
the same ellipsoidal mathematics with plain floats: geodetic -> ECEF in closed form, ECEF ->
geodetic by the usual fixed-point iteration on the latitude (five rounds are below a micrometre
at any altitude a drone flies), and ENU as a rotation of ECEF about the frame's origin. Two ENU
frames therefore map onto each other exactly by an affine transform (`FrameTransform`), which is
how the vehicle moves between its simulation frame and the EKF origin its companion sets.
The tests check every function against pymap3d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

# WGS84 defining constants (NIMA TR8350.2): semi-major axis and flattening.
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

FloatArray = npt.NDArray[np.float64]


def geodetic_to_ecef(lat_deg: float, lon_deg: float, height_m: float) -> tuple[float, float, float]:
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    sin_lat = math.sin(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    r = (n + height_m) * math.cos(lat)
    return r * math.cos(lon), r * math.sin(lon), (n * (1.0 - WGS84_E2) + height_m) * sin_lat


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    p = math.hypot(x, y)
    lon = math.atan2(y, x)
    lat = math.atan2(z, p * (1.0 - WGS84_E2))
    height = 0.0
    for _ in range(5):
        sin_lat = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        cos_lat = math.cos(lat)
        # near the poles p / cos(lat) is ill-conditioned; use the z form there
        height = p / cos_lat - n if abs(cos_lat) > 1e-3 else z / sin_lat - n * (1.0 - WGS84_E2)
        lat = math.atan2(z, p * (1.0 - WGS84_E2 * n / (n + height)))
    return math.degrees(lat), math.degrees(lon), height


@dataclass(frozen=True)
class LocalFrame:
    """East-north-up metres about a geodetic origin (latitude, longitude in degrees, height in m)."""

    lat_deg: float
    lon_deg: float
    height_m: float

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0
                and math.isfinite(self.height_m)):
            raise ValueError(f"frame origin ({self.lat_deg}, {self.lon_deg}, {self.height_m}) is not a "
                             "valid latitude/longitude in degrees and height in metres")
        lat = math.radians(self.lat_deg)
        lon = math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        rot = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])
        object.__setattr__(self, "_rot", rot)
        object.__setattr__(self, "_ecef0", np.array(geodetic_to_ecef(self.lat_deg, self.lon_deg,
                                                                     self.height_m)))

    @property
    def rotation(self) -> FloatArray:
        """ECEF -> ENU rotation at the origin."""
        return self._rot  # type: ignore[attr-defined,no-any-return]

    @property
    def origin_ecef_m(self) -> FloatArray:
        return self._ecef0  # type: ignore[attr-defined,no-any-return]

    def to_geodetic(self, enu_m: npt.ArrayLike) -> tuple[float, float, float]:
        """One ENU point -> (latitude deg, longitude deg, height m)."""
        ecef = self.origin_ecef_m + self.rotation.T @ np.asarray(enu_m, dtype=float)
        return ecef_to_geodetic(float(ecef[0]), float(ecef[1]), float(ecef[2]))

    def from_geodetic(self, lat_deg: float, lon_deg: float, height_m: float) -> FloatArray:
        ecef = np.array(geodetic_to_ecef(lat_deg, lon_deg, height_m))
        return self.rotation @ (ecef - self.origin_ecef_m)


@dataclass(frozen=True)
class FrameTransform:
    """enu_dst = matrix @ enu_src + offset_m, exact for two ENU frames on the WGS84 ellipsoid."""

    matrix: FloatArray
    offset_m: FloatArray

    @classmethod
    def between(cls, src: LocalFrame, dst: LocalFrame) -> FrameTransform:
        matrix = dst.rotation @ src.rotation.T
        return cls(matrix, dst.rotation @ (src.origin_ecef_m - dst.origin_ecef_m))

    def apply(self, enu_m: npt.ArrayLike) -> FloatArray:
        return self.matrix @ np.asarray(enu_m, dtype=float) + self.offset_m

    def apply_vector(self, vec: npt.ArrayLike) -> FloatArray:
        """A velocity or other free vector: rotation only."""
        return self.matrix @ np.asarray(vec, dtype=float)

    def inverse(self) -> FrameTransform:
        inv = self.matrix.T
        return FrameTransform(inv, -inv @ self.offset_m)


def enu_to_ned(enu: npt.ArrayLike) -> FloatArray:
    e, n, u = np.asarray(enu, dtype=float)
    return np.array([n, e, -u])


def ned_to_enu(ned: npt.ArrayLike) -> FloatArray:
    n, e, d = np.asarray(ned, dtype=float)
    return np.array([e, n, -d])
