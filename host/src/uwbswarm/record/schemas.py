"""The topics of a drone's log and the JSON Schema of each (ours: uwbswarm.*; Foxglove's: foxglove.*).

Every message is one JSON object. Conventions: positions are ENU metres (east, north, up) from
the ground station's datum; times are seconds on the daemon's monotonic clock unless a name
says otherwise (`start_swarm_s`: swarm time); NaN is written as null ("no value": a pair without
a range, a node without a position). The recorder adds `t_s` (the daemon clock when recorded,
also the MCAP log time) to every message.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from uwbswarm.record import foxglove

JsonObject = dict[str, Any]

# --- schema pieces ----------------------------------------------------------------------------


def _num(description: str) -> JsonObject:
    return {"type": "number", "description": description}


def _num_or_null(description: str) -> JsonObject:
    return {"type": ["number", "null"], "description": description}


def _int(description: str, **bounds: int) -> JsonObject:
    return {"type": "integer", "description": description, **bounds}


def _str(description: str) -> JsonObject:
    return {"type": "string", "description": description}


def _str_or_null(description: str) -> JsonObject:
    return {"type": ["string", "null"], "description": description}


def _bool(description: str) -> JsonObject:
    return {"type": "boolean", "description": description}


def _array(items: JsonObject, description: str, **size: int) -> JsonObject:
    return {"type": "array", "items": items, "description": description, **size}


def _any_object(description: str) -> JsonObject:
    return {"type": ["object", "null"], "description": description}


def _node_ids() -> JsonObject:
    return _array(_int("node id (the board's id; 0 is the ground station)", minimum=0),
                  "the nodes, in the order of every per-node array of this message")


def _matrix(description: str) -> JsonObject:
    return _array(_array({"type": ["number", "null"]}, "one row"), description)


def _enu(description: str) -> JsonObject:
    return _array({"type": "number"}, f"{description} [east, north, up] in metres",
                  minItems=3, maxItems=3)


def _enu_or_null(description: str) -> JsonObject:
    return {"type": ["array", "null"], "items": {"type": ["number", "null"]}, "minItems": 3,
            "maxItems": 3, "description": f"{description} [east, north, up] in metres, null if none"}


def _positions(description: str) -> JsonObject:
    return _array(_enu_or_null("one node's position"), f"{description}, one per node_ids entry")


T_S = _num("daemon clock when recorded, seconds (monotonic; the MCAP log time too)")


def _schema(title: str, description: str, properties: JsonObject,
            required: Sequence[str]) -> JsonObject:
    return {"title": title, "description": description, "type": "object",
            "properties": {"t_s": T_S, **properties}, "required": ["t_s", *required]}


# --- our message types ------------------------------------------------------------------------

BOARD_FRAME = _schema("uwbswarm.BoardFrame", "one frame on the host link to or from the UWB board", {
    "raw_hex": _str("the frame's bytes as on the wire, hexadecimal"),
    "message": _str_or_null("name of the decoded protocol message, null if it did not decode"),
    "fields": _any_object("the decoded message's fields (protocol units), null if it did not decode"),
    "error": _str_or_null("why the frame did not decode, null when it did"),
}, ["raw_hex", "message", "fields", "error"])

RANGE_MATRIX = _schema("uwbswarm.RangeMatrix", "the distance matrix the daemon holds (own, relayed "
                       "and peer ranges)", {
    "node_ids": _node_ids(),
    "distance_m": _matrix("NxN measured distances in metres, null where the pair has no range"),
    "sigma_m": _matrix("NxN standard deviations of the distances in metres, null where none"),
    "age_s": _matrix("NxN age of each range at t_s in seconds, null where none"),
}, ["node_ids", "distance_m", "sigma_m", "age_s"])

_SIGMA_VECTOR = {"type": ["number", "array", "null"], "items": {"type": ["number", "null"]}}

LOCALIZE_INPUT = _schema("uwbswarm.LocalizeInput", "the arguments of one call of "
                         "uwbswarm.localization.localize (uwbswarm replay repeats the call)", {
    "node_ids": _node_ids(),
    "distance_m": _matrix("NxN distances in metres (localize's `distances`), null = no range"),
    "sigma_m": {"type": ["array", "number", "null"], "items": {"type": "array"},
                "description": "localize's `sigma`: NxN range standard deviations in metres "
                               "(null entries: none), one number for all, or null (default)"},
    "altitudes_m": _array({"type": ["number", "null"]}, "localize's `altitudes`: (N,) heights on "
                          "the ground station's datum in metres, null = unknown"),
    "altitude_sigma_m": {**_SIGMA_VECTOR, "description": "altimeter standard deviation in metres, "
                         "one number or (N,)"},
    "anchors": {"type": "object", "additionalProperties": _enu("surveyed position"),
                "description": "node index (as a string, index into node_ids) -> surveyed [e, n, u] "
                               "in metres"},
    "dim": {"type": "integer", "enum": [2, 3], "description": "2 or 3 dimensions"},
    "gps_enu_m": {"type": ["array", "null"], "items": _enu_or_null("GPS fix"),
                  "description": "localize's `gps`: (N, 3) fixes in ENU metres, null rows = none"},
    "gps_sigma_m": {"type": ["number", "array", "null"], "description": "GPS standard deviation in "
                    "metres: one number, (N,) or (N, 3)"},
    "motion": {"type": ["object", "null"], "description": "localize's `motion` (MotionCue): an "
               "earlier snapshot and the travel commanded since", "properties": {
                   "distances_m": _matrix("NxN earlier distances in metres"),
                   "commanded_m": _array(_array({"type": ["number", "null"]}, "ENU"),
                                         "(N, dim) commanded travel in metres"),
                   "sigma_m": {"type": ["array", "number", "null"]},
                   "altitudes_m": {"type": ["array", "null"]}}},
    "base": {"type": "string", "enum": ["area", "perimeter"], "description": "2D base triangle"},
    "robust": _bool("NLOS handling on (localize's default true)"),
    "outlier_sigmas": _num("outlier threshold in sigmas (localize's default 3)"),
    "cycle": _int("control cycle number; pairs this input with its output", minimum=0),
}, ["node_ids", "distance_m", "sigma_m", "altitudes_m", "altitude_sigma_m", "anchors", "dim"])

LOCALIZE_OUTPUT = _schema("uwbswarm.LocalizeOutput", "what localize returned for the preceding "
                          "/localization/input", {
    "node_ids": _node_ids(),
    "positions_enu_m": _positions("positions (Solution.enu_m()); null for unplaced nodes"),
    "frame": _str("\"enu\" when the frame is absolute, else \"relative: \" and what is free"),
    "sigma_m": _array({"type": ["number", "null"]}, "per node position standard deviation in metres "
                      "(root of the covariance trace)"),
    "residual_rms_m": _num("RMS range residual in metres"),
    "unplaced": _array({"type": "integer"}, "node ids given no position"),
    "rejected_pairs": _array(_array({"type": "integer"}, "pair", minItems=2, maxItems=2),
                             "pairs of node ids dropped as outliers"),
    "error": _str_or_null("why localize refused the input (then positions are all null)"),
    "cycle": _int("control cycle number of the input", minimum=0),
}, ["node_ids", "positions_enu_m", "frame"])

SWARM_ESTIMATE = _schema("uwbswarm.SwarmEstimate", "the tracker's estimate of every node", {
    "node_ids": _node_ids(),
    "positions_enu_m": _positions("tracked positions"),
    "sigma_m": _array({"type": ["number", "null"]}, "position standard deviation in metres per node"),
    "age_s": _array({"type": ["number", "null"]}, "age of each node's last update at t_s, seconds"),
    "velocities_enu_mps": {"type": "array", "items": _enu_or_null("velocity (m/s)"),
                           "description": "tracked velocities in m/s, per node"},
}, ["node_ids", "positions_enu_m", "sigma_m", "age_s"])

SWARM_TRUTH = _schema("uwbswarm.SwarmTruth", "true positions (emulation only)", {
    "node_ids": _node_ids(),
    "positions_enu_m": _positions("true positions"),
}, ["node_ids", "positions_enu_m"])

TELEMETRY = _schema("uwbswarm.Telemetry", "what the flight controller reported (the link's Telemetry)", {
    "heard_s": _num_or_null("daemon clock of the last message heard, seconds"),
    "mode": _str_or_null("flight mode name (GUIDED, LOITER, OFFBOARD, ...)"),
    "armed": {"type": ["boolean", "null"], "description": "motors armed"},
    "landed_state": _str_or_null("on ground, taking off, in air, landing"),
    "ekf_ready": {"type": ["boolean", "null"], "description": "EKF ready for takeoff"},
    "lat_e7": {"type": ["integer", "null"], "description": "latitude, degrees * 1e7"},
    "lon_e7": {"type": ["integer", "null"], "description": "longitude, degrees * 1e7"},
    "alt_amsl_m": _num_or_null("altitude above mean sea level, metres"),
    "alt_rel_m": _num_or_null("altitude above home, metres"),
    "vel_ned_mps": {"type": ["array", "null"], "items": {"type": ["number", "null"]},
                    "description": "velocity [north, east, down] in m/s"},
    "heading_deg": _num_or_null("heading, degrees clockwise from north"),
    "roll_rad": _num_or_null("roll, radians"),
    "pitch_rad": _num_or_null("pitch, radians"),
    "yaw_rad": _num_or_null("yaw, radians"),
    "gps_fix": {"type": ["integer", "null"], "description": "GPS fix type (GPS_RAW_INT.fix_type)"},
    "satellites": {"type": ["integer", "null"], "description": "satellites visible"},
    "gps_hacc_m": _num_or_null("GPS horizontal accuracy, metres"),
    "battery_pct": _num_or_null("battery remaining, percent"),
    "battery_v": _num_or_null("battery voltage, volts"),
}, [])

MAVLINK_MESSAGE = _schema("uwbswarm.MavlinkMessage", "one MAVLink message sent or received", {
    "type": _str("message name (HEARTBEAT, SET_POSITION_TARGET_GLOBAL_INT, ...)"),
    "system_id": _int("sender's system id", minimum=0, maximum=255),
    "component_id": _int("sender's component id", minimum=0, maximum=255),
    "fields": {"type": "object", "description": "the message's fields in MAVLink units"},
}, ["type", "system_id", "component_id", "fields"])

SETPOINT = _schema("uwbswarm.Setpoint", "one SET_POSITION_TARGET_GLOBAL_INT sent, and why", {
    "lat_e7": _int("target latitude, degrees * 1e7"),
    "lon_e7": _int("target longitude, degrees * 1e7"),
    "alt_rel_m": _num("target altitude above home, metres"),
    "vel_ned_mps": {"type": ["array", "null"], "items": {"type": "number"},
                    "description": "feed-forward velocity [north, east, down] in m/s, null if none"},
    "type_mask": _int("POSITION_TARGET_TYPEMASK bits (3520 position+velocity, 3576 position)"),
    "reason": _str("why this setpoint (following the plan, holding: stale data, ...)"),
    "yaw_rad": _num_or_null("target yaw, radians"),
    "target_enu_m": _enu_or_null("the same target in the ENU frame"),
}, ["lat_e7", "lon_e7", "alt_rel_m", "vel_ned_mps", "type_mask", "reason"])

PLAN = _schema("uwbswarm.Plan", "a formation plan the drone follows", {
    "plan_id": {"type": ["string", "integer"], "description": "the plan's identifier"},
    "start_swarm_s": _num("swarm time when the plan starts, seconds"),
    "node_ids": _node_ids(),
    "targets_enu_m": _positions("target position of each node"),
    "duration_s": _num_or_null("time to reach the targets, seconds"),
    "shape": _str_or_null("formation shape name"),
}, ["plan_id", "start_swarm_s", "node_ids", "targets_enu_m"])

FORMATION_ERROR = _schema("uwbswarm.FormationError", "this drone's distance from its place", {
    "error_m": _num_or_null("distance from the estimate to the target, metres"),
    "target_enu_m": _enu_or_null("where the plan wants this drone now"),
    "estimate_enu_m": _enu_or_null("where the drone is estimated"),
    "node_id": _int("this drone's node id", minimum=0),
}, ["error_m", "target_enu_m", "estimate_enu_m"])

COMMAND = _schema("uwbswarm.Command", "a command received (operator, ground station, peer)", {
    "kind": _str("command kind (takeoff, land, plan, hold, ...)"),
    "seq": _int("sender's sequence number", minimum=0),
    "origin": {"type": ["string", "integer"], "description": "who sent it"},
    "fields": {"type": ["object", "null"], "description": "the command's parameters"},
}, ["kind", "seq", "origin", "fields"])

STATUS = _schema("uwbswarm.Status", "the daemon's state, as the status line shows it", {
    "state": _str("overall state (starting, ready, flying, holding, landing, ...)"),
    "reasons": _array({"type": "string"}, "why it is in that state, plain words"),
}, ["state", "reasons"])


# --- the topics -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Topic:
    name: str
    schema: JsonObject

    @property
    def schema_name(self) -> str:
        return str(self.schema["title"])

    @property
    def required(self) -> tuple[str, ...]:
        """Keys a message must have (t_s excepted: the recorder adds it)."""
        return tuple(k for k in self.schema["required"] if k != "t_s")


def _topics(*pairs: tuple[str, JsonObject]) -> dict[str, Topic]:
    return {name: Topic(name, schema) for name, schema in pairs}


TOPICS: dict[str, Topic] = _topics(
    ("/board/rx", BOARD_FRAME),
    ("/board/tx", BOARD_FRAME),
    ("/ranges", RANGE_MATRIX),
    ("/localization/input", LOCALIZE_INPUT),
    ("/localization/output", LOCALIZE_OUTPUT),
    ("/estimate/swarm", foxglove.SCENE_UPDATE),
    ("/estimate/self", foxglove.POSE_IN_FRAME),
    ("/estimate/fix", foxglove.LOCATION_FIX),
    ("/estimate/tracks", SWARM_ESTIMATE),
    ("/truth", SWARM_TRUTH),
    ("/fc/telemetry", TELEMETRY),
    ("/fc/rx", MAVLINK_MESSAGE),
    ("/fc/tx", MAVLINK_MESSAGE),
    ("/fc/setpoint", SETPOINT),
    ("/plan", PLAN),
    ("/formation/error", FORMATION_ERROR),
    ("/commands", COMMAND),
    ("/events", foxglove.LOG),
    ("/status", STATUS),
)
