"""Flight-mode names <-> HEARTBEAT custom_mode, for ArduPilot Copter and PX4.

ArduPilot puts the Copter mode number straight into HEARTBEAT.custom_mode; the numbers are the
ardupilotmega dialect's COPTER_MODE_* enum (STABILIZE 0, GUIDED 4, LAND 9, ...), which we read from
pymavlink rather than copying.

PX4 packs two bytes into custom_mode (PX4/PX4-Autopilot:src/modules/commander/px4_custom_mode.h,
`union px4_custom_mode { struct { uint16_t reserved; uint8_t main_mode; uint8_t sub_mode; }; uint32_t
data; }`, little-endian): main_mode = bits 16..23, sub_mode = bits 24..31. Main modes (enum
PX4_CUSTOM_MAIN_MODE): MANUAL 1, ALTCTL 2, POSCTL 3, AUTO 4, ACRO 5, OFFBOARD 6, STABILIZED 7,
RATTITUDE_LEGACY 8, SIMPLE 9, TERMINATION 10. AUTO sub-modes (enum PX4_CUSTOM_SUB_MODE_AUTO): READY 1,
TAKEOFF 2, LOITER 3, MISSION 4, RTL 5, LAND 6, (7 reserved, was RTGS), FOLLOW_TARGET 8, PRECLAND 9,
VTOL_TAKEOFF 10, EXTERNAL1..8 = 11..18. POSCTL sub-modes (PX4_CUSTOM_SUB_MODE_POSCTL): POSCTL 0,
ORBIT 1. Names follow QGroundControl/MAVROS usage ("AUTO.LAND", "OFFBOARD").

A mode is requested with MAV_CMD_DO_SET_MODE (176): param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1),
param2 = the ArduPilot mode number, or PX4's main mode with param3 = its sub-mode.
"""

from __future__ import annotations

from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

Autopilot = Literal["ardupilot", "px4"]

CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # 1
SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128

ARDUPILOT_COPTER_MODES: dict[str, int] = {
    entry.name.removeprefix("COPTER_MODE_"): number
    for number, entry in mavlink.enums["COPTER_MODE"].items()
    if not entry.name.endswith("_ENUM_END")
}
_ARDUPILOT_NAMES = {number: name for name, number in ARDUPILOT_COPTER_MODES.items()}

_PX4_MAIN = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
    9: "SIMPLE",
    10: "TERMINATION",
}
_PX4_AUTO_SUB = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
    10: "VTOL_TAKEOFF",
    **{10 + i: f"EXTERNAL{i}" for i in range(1, 9)},
}
_PX4_POSCTL_SUB = {0: "POSCTL", 1: "ORBIT"}

PX4_MODES: dict[str, tuple[int, int]] = {}
for _main, _name in _PX4_MAIN.items():
    if _name not in ("AUTO", "POSCTL"):
        PX4_MODES[_name] = (_main, 0)
for _sub, _name in _PX4_AUTO_SUB.items():
    PX4_MODES[f"AUTO.{_name}"] = (4, _sub)
PX4_MODES["POSCTL"] = (3, 0)
PX4_MODES["POSCTL.ORBIT"] = (3, 1)

# The mode in which each autopilot follows our position targets, and the one that lands.
CONTROL_MODE: dict[str, str] = {"ardupilot": "GUIDED", "px4": "OFFBOARD"}
LAND_MODE: dict[str, str] = {"ardupilot": "LAND", "px4": "AUTO.LAND"}
# Modes a flight controller enters by itself on a failsafe: an operation that sees one stops
# instead of fighting it.
FAILSAFE_MODES: dict[str, frozenset[str]] = {
    "ardupilot": frozenset({"LAND", "RTL", "SMART_RTL", "AUTO_RTL", "BRAKE"}),
    "px4": frozenset({"AUTO.LAND", "AUTO.RTL", "AUTO.PRECLAND", "TERMINATION"}),
}


def autopilot_of_heartbeat(autopilot_field: int) -> Autopilot | None:
    """Which mode encoding a HEARTBEAT.autopilot value implies (None: neither of ours)."""
    if autopilot_field == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return "ardupilot"
    if autopilot_field == mavlink.MAV_AUTOPILOT_PX4:
        return "px4"
    return None


def known_modes(autopilot: Autopilot) -> list[str]:
    return sorted(ARDUPILOT_COPTER_MODES if autopilot == "ardupilot" else PX4_MODES)


def normalize_mode(autopilot: Autopilot, name: str) -> str:
    """The canonical spelling of a mode name; ValueError naming the known modes when unknown."""
    key = name.strip().upper()
    table = ARDUPILOT_COPTER_MODES if autopilot == "ardupilot" else PX4_MODES
    if key not in table:
        raise ValueError(
            f"unknown {autopilot} flight mode {name!r}; known modes: {', '.join(known_modes(autopilot))}"
        )
    return key


def decode_mode(autopilot: Autopilot, base_mode: int, custom_mode: int) -> str:
    """The mode name a HEARTBEAT shows ("MODE_<n>" for a number we do not know)."""
    if not base_mode & CUSTOM_MODE_ENABLED:
        return f"BASE_MODE_{base_mode}"
    if autopilot == "ardupilot":
        return _ARDUPILOT_NAMES.get(custom_mode, f"MODE_{custom_mode}")
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    if main == 4:
        return f"AUTO.{_PX4_AUTO_SUB[sub]}" if sub in _PX4_AUTO_SUB else f"AUTO.MODE_{sub}"
    if main == 3:
        return "POSCTL" if sub == 0 else f"POSCTL.{_PX4_POSCTL_SUB.get(sub, f'MODE_{sub}')}"
    return _PX4_MAIN.get(main, f"MODE_{main}")


def encode_custom_mode(autopilot: Autopilot, name: str) -> int:
    """HEARTBEAT.custom_mode for a mode (what a vehicle in that mode reports)."""
    key = normalize_mode(autopilot, name)
    if autopilot == "ardupilot":
        return ARDUPILOT_COPTER_MODES[key]
    main, sub = PX4_MODES[key]
    return (main << 16) | (sub << 24)


def set_mode_params(autopilot: Autopilot, name: str) -> tuple[float, float, float]:
    """param1..param3 of MAV_CMD_DO_SET_MODE for a mode."""
    key = normalize_mode(autopilot, name)
    if autopilot == "ardupilot":
        return float(CUSTOM_MODE_ENABLED), float(ARDUPILOT_COPTER_MODES[key]), 0.0
    main, sub = PX4_MODES[key]
    return float(CUSTOM_MODE_ENABLED), float(main), float(sub)
