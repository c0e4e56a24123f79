"""Flight-mode numbers as each autopilot puts them in HEARTBEAT.custom_mode.

ArduPilot Copter: custom_mode is the mode number (pymavlink ardupilotmega COPTER_MODE_*; reference
section 3.3). PX4: custom_mode is the union px4_custom_mode of PX4-Autopilot
src/modules/commander/px4_custom_mode.h: a uint32 whose two low bytes are reserved, byte 2 is the
main mode and byte 3 the sub mode (the sub mode only means something under AUTO), so
custom_mode = main << 16 | sub << 24 on the little-endian wire.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

COPTER_MODES: dict[int, str] = {
    getattr(mavlink, name): name.removeprefix("COPTER_MODE_")
    for name in dir(mavlink)
    if name.startswith("COPTER_MODE_") and name != "COPTER_MODE_ENUM_END"
}
COPTER_MODE_NUMBERS: dict[str, int] = {name: number for number, name in COPTER_MODES.items()}

# px4_custom_mode.h: PX4_CUSTOM_MAIN_MODE and PX4_CUSTOM_SUB_MODE_AUTO
PX4_MAIN_MODES: dict[str, int] = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5,
                                  "OFFBOARD": 6, "STABILIZED": 7, "RATTITUDE": 8}
PX4_AUTO_SUB_MODES: dict[str, int] = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5,
                                      "LAND": 6, "RTGS": 7, "FOLLOW_TARGET": 8}


def px4_custom_mode(name: str) -> int:
    """'POSCTL' or 'AUTO.LOITER' -> HEARTBEAT custom_mode."""
    main, _, sub = name.partition(".")
    if main not in PX4_MAIN_MODES or (main == "AUTO") != bool(sub) or (sub and sub not in PX4_AUTO_SUB_MODES):
        raise ValueError(f"{name!r} is not a PX4 mode (MANUAL, POSCTL, OFFBOARD, AUTO.LOITER, ...)")
    return PX4_MAIN_MODES[main] << 16 | (PX4_AUTO_SUB_MODES[sub] << 24 if sub else 0)


def px4_mode_name(main_mode: int, sub_mode: int = 0) -> str | None:
    """(main, sub) -> 'AUTO.LOITER', or None for numbers PX4 does not define."""
    main = next((k for k, v in PX4_MAIN_MODES.items() if v == main_mode), None)
    if main is None:
        return None
    if main != "AUTO":
        return main
    sub = next((k for k, v in PX4_AUTO_SUB_MODES.items() if v == sub_mode), None)
    return None if sub is None else f"AUTO.{sub}"


def px4_mode_from_custom(custom_mode: int) -> str | None:
    return px4_mode_name((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
