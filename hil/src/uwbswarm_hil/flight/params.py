"""Everything that makes one simulated flight controller differ from another.

Defaults come from three places, said at each field: the behaviour observed on ArduPilot Copter
SITL (../shared/reference/formation-mavlink-mcap-can.md, "Observed on ArduPilot Copter SITL"),
ArduPilot and PX4 parameter defaults (named in capitals, as the flight controllers call them),
and our own choices where neither says (marked "ours"). Times are seconds after the vehicle boots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

Personality = Literal["ardupilot", "px4"]
OffboardLossAction = Literal["hold", "land", "position"]


@dataclass(frozen=True)
class VehicleParams:
    personality: Personality = "ardupilot"

    # --- kinematic limits
    max_speed_mps: float = 12.0         # ours: hard horizontal limit of the velocity demand
    max_climb_mps: float = 3.0          # ours: vertical limits of the position controller
    max_descent_mps: float = 2.0
    max_accel_mps2: float = 4.0         # ours: horizontal acceleration (tilt) limit
    max_accel_z_mps2: float = 2.5       # PILOT_ACCEL_Z 250 cm/s/s
    wpnav_speed_mps: float = 10.0       # WPNAV_SPEED 1000 cm/s: position-only targets fly at this
    wpnav_accel_mps2: float = 2.5       # WPNAV_ACCEL 250 cm/s/s
    wpnav_speed_up_mps: float = 2.5     # WPNAV_SPEED_UP 250 cm/s (also the GUIDED takeoff climb)
    wpnav_speed_dn_mps: float = 1.5     # WPNAV_SPEED_DN 150 cm/s (LAND above LAND_ALT_LOW)
    land_speed_mps: float = 0.5         # LAND_SPEED 50 cm/s, the last LAND_ALT_LOW metres
    land_alt_low_m: float = 10.0        # LAND_ALT_LOW 1000 cm
    rtl_alt_m: float = 15.0             # RTL_ALT 1500 cm

    # --- start-up timing (observed on SITL unless marked)
    heartbeat_start_s: float = 0.9      # first HEARTBEAT
    telemetry_start_s: float = 2.5      # GLOBAL_POSITION_INT and the other streams start
    arming_ready_s: float = 23.0        # arming accepted from here (STABILIZE)
    ekf_ready_s: float = 41.0           # EKF uses GPS: position estimate, GUIDED takeoff accepted
    gps_fix_s: float = 10.0             # ours: GPS_RAW_INT reports the fix from here
    rc_mode_revert: bool = True         # the RC mode channel selects STABILIZE once RC appears
    rc_input_s: float = 5.0             # ours: when RC input appears (SITL: "right after boot")

    # --- sensors and estimation
    gps_sigma_m: tuple[float, float] = (0.5, 1.0)   # ours: GPS error per horizontal axis, vertical
    gps_error_tau_s: float = 60.0       # ours: correlation time of the GPS error (a bounded walk)
    gps_fix_type: int = 6               # observed: fix type 6 with 10 satellites
    gps_satellites: int = 10
    baro_sigma_m: float = 0.3           # ours: height error (the EKF's height source is the baro)
    baro_error_tau_s: float = 120.0     # ours
    gps_denied: bool = False            # start without GPS (set_gps_denied switches it later)
    gps_relock_s: float = 5.0           # ours: GPS used again this long after it comes back
    extnav_timeout_s: float = 1.0       # ours: external nav older than this no longer aids
    imu_bias_mps2: float = 0.05         # ours: residual accelerometer bias, drives unaided drift
    imu_noise_mps2: float = 0.02        # ours: accelerometer white noise (per sqrt(Hz))
    ekf_failsafe_s: float = 1.0         # EKF failsafe after 1 s without a position (FS_EKF_ACTION 1: LAND)

    # --- environment
    wind_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)   # mean wind
    gust_sigma_mps: float = 0.5         # ours: gusts, Gauss-Markov per horizontal axis
    gust_tau_s: float = 4.0             # ours
    drag_per_s: float = 0.2             # ours: linear drag, a = drag * (wind - velocity)

    # --- timeouts and failsafes
    guid_timeout_s: float = 3.0         # GUID_TIMEOUT: velocity (and pos+vel) targets stop after this
    disarm_delay_s: float = 10.0        # DISARM_DELAY: auto-disarm on the ground
    land_detect_s: float = 1.0          # LAND_DETECTOR_TRIGGER_SEC

    # --- battery (ours: a 6S 10 Ah pack)
    battery_capacity_mah: float = 10000.0
    battery_cells: int = 6
    hover_current_a: float = 30.0
    idle_current_a: float = 0.8

    # --- PX4 personality
    px4_offboard_loss_timeout_s: float = 1.0     # COM_OF_LOSS_T 1.0 s
    px4_offboard_loss_action: OffboardLossAction = "hold"   # COM_OBL_RC_ACT (5 Hold, 4 Land, 0 Position)
    px4_offboard_stream_s: float = 1.0           # stream needed for > ~1 s before Offboard (docs v1.14)
    px4_proof_of_life_hz: float = 2.0            # the stream must keep at least this rate
    px4_disarm_land_s: float = 2.0               # COM_DISARM_LAND 2 s
    px4_takeoff_alt_m: float = 2.5               # MIS_TAKEOFF_ALT 2.5 m when NAV_TAKEOFF gives none
    px4_takeoff_speed_mps: float = 1.5           # MPC_TKO_SPEED 1.5 m/s
    px4_land_speed_mps: float = 0.7              # MPC_LAND_SPEED 0.7 m/s
    px4_boot_mode: str = "AUTO.LOITER"           # ours: the mode after boot

    # --- simulation
    physics_dt_s: float = 0.02          # ours: longest integration step

    def __post_init__(self) -> None:
        if self.personality not in ("ardupilot", "px4"):
            raise ValueError(f"personality must be 'ardupilot' or 'px4', not {self.personality!r}")
        if self.px4_offboard_loss_action not in ("hold", "land", "position"):
            raise ValueError("px4_offboard_loss_action must be 'hold', 'land' or 'position', "
                             f"not {self.px4_offboard_loss_action!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or f.name in ("personality", "px4_offboard_loss_action",
                                                     "px4_boot_mode"):
                continue
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if f.name == "wind_enu_mps":
                if len(values) != 3:
                    raise ValueError(f"wind_enu_mps must be (east, north, up), got {value!r}")
                continue
            if f.name == "gps_sigma_m" and len(values) != 2:
                raise ValueError(f"gps_sigma_m must be (horizontal, vertical), got {value!r}")
            if any(v < 0 for v in values):
                raise ValueError(f"{f.name} must not be negative, got {value!r}")
        positive = ("max_speed_mps", "max_climb_mps", "max_descent_mps", "max_accel_mps2",
                    "max_accel_z_mps2", "wpnav_speed_mps", "wpnav_accel_mps2", "wpnav_speed_up_mps",
                    "wpnav_speed_dn_mps", "land_speed_mps", "physics_dt_s", "gps_error_tau_s",
                    "baro_error_tau_s", "gust_tau_s", "extnav_timeout_s", "battery_capacity_mah",
                    "px4_offboard_loss_timeout_s", "px4_proof_of_life_hz", "px4_takeoff_speed_mps",
                    "px4_land_speed_mps", "guid_timeout_s")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.battery_cells < 1:
            raise ValueError(f"battery_cells must be at least 1, got {self.battery_cells}")
