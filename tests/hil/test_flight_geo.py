"""The simulated vehicle's own WGS84 conversions agree with pymap3d; parameters and PX4 mode
numbers are checked where a mistake would go unnoticed."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from uwbswarm_hil.flight import VehicleParams, px4_custom_mode, px4_mode_from_custom
from uwbswarm_hil.flight.geo import FrameTransform, LocalFrame
from uwbswarm_hil.flight.modes import COPTER_MODE_NUMBERS


def test_enu_geodetic_round_trip_matches_pymap3d(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(20):
        lat0, lon0, h0 = rng.uniform(-70, 70), rng.uniform(-179, 179), rng.uniform(-50, 3000)
        frame = LocalFrame(lat0, lon0, h0)
        enu = rng.uniform(-3000, 3000, 3) * np.array([1, 1, 0.05])
        lat, lon, h = frame.to_geodetic(enu)
        ref = pymap3d.enu2geodetic(*enu, lat0, lon0, h0)
        assert abs(lat - ref[0]) < 1e-9 and abs(lon - ref[1]) < 1e-9 and abs(h - ref[2]) < 1e-4, seed
        np.testing.assert_allclose(frame.from_geodetic(lat, lon, h), enu, atol=1e-5, err_msg=f"seed {seed}")


def test_transform_between_frames_is_exact(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = LocalFrame(48.1, 11.5, 520.0)
    b = LocalFrame(48.1 + rng.uniform(-0.02, 0.02), 11.5 + rng.uniform(-0.02, 0.02),
                   500.0 + rng.uniform(-20, 20))
    tf = FrameTransform.between(a, b)
    for _ in range(10):
        p = rng.uniform(-2000, 2000, 3)
        via_geodetic = b.from_geodetic(*a.to_geodetic(p))
        np.testing.assert_allclose(tf.apply(p), via_geodetic, atol=1e-6, err_msg=f"seed {seed}")
        np.testing.assert_allclose(tf.inverse().apply(tf.apply(p)), p, atol=1e-9)


def test_px4_custom_mode_layout() -> None:
    # px4_custom_mode.h: main mode in byte 2, sub mode in byte 3 of the little-endian uint32
    assert px4_custom_mode("OFFBOARD") == 6 << 16
    assert px4_custom_mode("POSCTL") == 3 << 16
    assert px4_custom_mode("AUTO.LOITER") == (4 << 16) | (3 << 24)
    assert px4_custom_mode("AUTO.TAKEOFF").to_bytes(4, "little") == bytes([0, 0, 4, 2])
    assert px4_mode_from_custom((4 << 16) | (6 << 24)) == "AUTO.LAND"
    assert px4_mode_from_custom(99 << 16) is None
    with pytest.raises(ValueError, match="not a PX4 mode"):
        px4_custom_mode("AUTO")


def test_copter_mode_numbers_are_ardupilots() -> None:
    assert (COPTER_MODE_NUMBERS["STABILIZE"], COPTER_MODE_NUMBERS["GUIDED"], COPTER_MODE_NUMBERS["LOITER"],
            COPTER_MODE_NUMBERS["LAND"], COPTER_MODE_NUMBERS["BRAKE"]) == (0, 4, 5, 9, 17)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"personality": "inav"}, "personality must be"),
    ({"max_speed_mps": 0.0}, "max_speed_mps must be positive"),
    ({"gps_sigma_m": (0.5,)}, r"gps_sigma_m must be \(horizontal, vertical\)"),
    ({"wind_enu_mps": (1.0, float("nan"), 0.0)}, "wind_enu_mps must be a finite number"),
    ({"disarm_delay_s": -1.0}, "disarm_delay_s must not be negative"),
    ({"px4_offboard_loss_action": "rtl"}, "px4_offboard_loss_action must be"),
])
def test_bad_parameters_are_named(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        VehicleParams(**kwargs)
