"""One valid message for every topic of the log (message k differs from message k+1), with NaN
where the daemon would have "no value", and what its JSON must read back as."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from uwbswarm.record import foxglove


def sample(topic: str, k: int) -> dict[str, Any]:
    t = 0.1 * k
    nan = math.nan
    d = np.array([[0.0, 10.0 + k, nan], [10.0 + k, 0.0, 7.5], [nan, 7.5, 0.0]])
    positions = np.array([[0.0, 0.0, 0.0], [10.0 + k, 0.0, 20.0], [nan, nan, nan]])
    samples: dict[str, dict[str, Any]] = {
        "/board/rx": {"raw_hex": f"{k:04x}aa55", "message": "range_report",
                      "fields": {"peer": 2, "range_m": 10.0 + k}, "error": None},
        "/board/tx": {"raw_hex": f"{k:04x}", "message": None, "fields": None,
                      "error": "crc mismatch"},
        "/ranges": {"node_ids": [0, 1, 2], "distance_m": d, "sigma_m": np.where(np.isnan(d), nan, 0.1),
                    "age_s": np.where(np.isnan(d), nan, 0.05)},
        "/localization/input": {"node_ids": [0, 1, 2], "distance_m": d, "sigma_m": 0.1,
                                "altitudes_m": [0.0, 20.0, nan], "altitude_sigma_m": 0.5,
                                "anchors": {0: [0.0, 0.0, 0.0]}, "dim": 3, "cycle": k},
        "/localization/output": {"node_ids": [0, 1, 2], "positions_enu_m": positions,
                                 "frame": "relative: yaw", "cycle": k},
        "/estimate/swarm": foxglove.scene_update_spheres(t, [0, 1, 2], positions, own_id=1),
        "/estimate/self": foxglove.pose_in_frame(t, [10.0 + k, 0.0, 20.0], yaw_enu_rad=0.3),
        "/estimate/fix": foxglove.location_fix(t, 47.1 + 1e-6 * k, 8.2, 450.0,
                                               covariance_enu_m2=np.eye(3)),
        "/estimate/tracks": {"node_ids": [0, 1, 2], "positions_enu_m": positions,
                             "sigma_m": [0.0, 0.3, nan], "age_s": [0.0, 0.1, nan]},
        "/truth": {"node_ids": [0, 1, 2], "positions_enu_m": positions + 0.1},
        "/fc/telemetry": {"heard_s": t, "mode": "GUIDED", "armed": True, "alt_rel_m": 20.0 + k,
                          "lat_e7": 471000000 + k, "vel_ned_mps": np.array([0.5, nan, 0.0])},
        "/fc/rx": {"type": "HEARTBEAT", "system_id": 3, "component_id": 1,
                   "fields": {"custom_mode": 4, "base_mode": 217}},
        "/fc/tx": {"type": "HEARTBEAT", "system_id": 3, "component_id": 191,
                   "fields": {"type": 18, "autopilot": 8}},
        "/fc/setpoint": {"lat_e7": 471000000 + k, "lon_e7": 82000000, "alt_rel_m": 20.0,
                         "vel_ned_mps": [1.0, 0.0, 0.0], "type_mask": 3520, "reason": "plan"},
        "/plan": {"plan_id": f"hex-{k}", "start_swarm_s": 100.0 + k, "node_ids": [1, 2],
                  "targets_enu_m": [[5.0, 5.0, 20.0], [-5.0, 5.0, 20.0]], "duration_s": 30.0,
                  "shape": "hexagon"},
        "/formation/error": {"error_m": 0.5 + k, "target_enu_m": [5.0, 5.0, 20.0],
                             "estimate_enu_m": [5.5 + k, 5.0, 20.0]},
        "/commands": {"kind": "takeoff", "seq": k, "origin": "gsc", "fields": {"alt_rel_m": 20.0}},
        "/events": foxglove.log_entry(t, "warning", f"event {k}", "daemon"),
        "/status": {"state": "flying", "reasons": [f"cycle {k}"]},
    }
    return samples[topic]


def as_json(value: Any) -> Any:
    """What a value reads back as: NaN → None, arrays → lists, int keys → str."""
    if isinstance(value, np.ndarray):
        return as_json(value.tolist())
    if isinstance(value, dict):
        return {str(key): as_json(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [as_json(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


_TYPES = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}


def schema_errors(instance: Any, schema: dict[str, Any], where: str = "$") -> list[str]:
    """Where `instance` breaks `schema`, for the part of JSON Schema our schemas use (type,
    properties, required, additionalProperties, items, minItems/maxItems, enum, oneOf/const,
    minimum/maximum). Small on purpose: no validator library is a dependency of the project."""
    errors: list[str] = []
    types = schema.get("type")
    if types is not None:
        allowed = [types] if isinstance(types, str) else types
        if not any(_is_type(instance, t) for t in allowed):
            return [f"{where}: {type(instance).__name__} is not {allowed}"]
    if "enum" in schema and instance not in schema["enum"]:
        errors.append(f"{where}: {instance!r} not in {schema['enum']}")
    if "oneOf" in schema and sum(not schema_errors(instance, s, where) for s in schema["oneOf"]) != 1:
        errors.append(f"{where}: {instance!r} matches not exactly one of oneOf")
    if "const" in schema and instance != schema["const"]:
        errors.append(f"{where}: {instance!r} != {schema['const']!r}")
    if isinstance(instance, int | float) and not isinstance(instance, bool):
        if "minimum" in schema and instance < schema["minimum"]:
            errors.append(f"{where}: {instance} < {schema['minimum']}")
        if "maximum" in schema and instance > schema["maximum"]:
            errors.append(f"{where}: {instance} > {schema['maximum']}")
    if isinstance(instance, dict):
        errors += [f"{where}: missing {key!r}" for key in schema.get("required", ()) if key not in instance]
        properties = schema.get("properties", {})
        for key, value in instance.items():
            if key in properties:
                errors += schema_errors(value, properties[key], f"{where}.{key}")
            elif isinstance(schema.get("additionalProperties"), dict):
                errors += schema_errors(value, schema["additionalProperties"], f"{where}.{key}")
    if isinstance(instance, list):
        if len(instance) < schema.get("minItems", 0) or len(instance) > schema.get("maxItems", 1 << 60):
            errors.append(f"{where}: {len(instance)} items")
        if isinstance(schema.get("items"), dict):
            for k, item in enumerate(instance):
                errors += schema_errors(item, schema["items"], f"{where}[{k}]")
    return errors


def _is_type(value: Any, name: str) -> bool:
    if name == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if name == "number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, _TYPES[name])
