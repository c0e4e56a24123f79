"""Foxglove's well-known message types, as JSON Schema, and builders of their messages.

Foxglove recognises a channel by its schema name ("foxglove.PoseInFrame", ...) and draws it in
its 3D, Map and Log panels. The schema documents below are written here, field for field with
the structure Foxglove publishes in foxglove/foxglove-sdk, schemas/jsonschema/{SceneUpdate,
PoseInFrame,LocationFix,Log}.json (checked against commit ca8a1ced73b2, August 2026): the same
property names, nesting, types, enumerations and `required` lists. Timestamps are objects
{"sec", "nsec"}; enumerations are integers.

The builders take the daemon's clock `now_s` (seconds) for the timestamps, so a message and its
MCAP log time agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

# --- schema pieces (foxglove-sdk composes its schemas from these same named types) ----------

JsonObject = dict[str, Any]


def _number(description: str) -> JsonObject:
    return {"type": "number", "description": description}


def _object(title: str, description: str, properties: JsonObject) -> JsonObject:
    return {"title": title, "description": description, "type": "object",
            "properties": properties, "required": list(properties)}


def _time(description: str) -> JsonObject:
    return {"type": "object", "title": "time",
            "properties": {"sec": {"type": "integer", "minimum": 0},
                           "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
            "description": description}


def _duration(description: str) -> JsonObject:
    return {"type": "object", "title": "duration",
            "properties": {"sec": {"type": "integer"},
                           "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
            "description": description}


def _vector3(description: str) -> JsonObject:
    return _object("foxglove.Vector3", description,
                   {axis: _number(f"{axis} component") for axis in "xyz"})


def _point3(description: str) -> JsonObject:
    return _object("foxglove.Point3", description,
                   {axis: _number(f"{axis} coordinate position") for axis in "xyz"})


def _quaternion(description: str) -> JsonObject:
    return _object("foxglove.Quaternion", description,
                   {axis: _number(f"{axis} value") for axis in "xyzw"})


def _pose(description: str) -> JsonObject:
    return _object("foxglove.Pose", description, {
        "position": _vector3("Point denoting position in 3D space"),
        "orientation": _quaternion("Quaternion denoting orientation in 3D space")})


def _color(description: str) -> JsonObject:
    names = {"r": "Red", "g": "Green", "b": "Blue", "a": "Alpha"}
    return _object("foxglove.Color", description,
                   {c: _number(f"{names[c]} value between 0 and 1") for c in "rgba"})


def _enum(title: str, description: str, values: Sequence[tuple[str, str]]) -> JsonObject:
    return {"title": title, "description": description,
            "oneOf": [{"title": name, "const": k, "description": text}
                      for k, (name, text) in enumerate(values)]}


def _array(items: JsonObject, description: str) -> JsonObject:
    return {"type": "array", "items": items, "description": description}


def _key_values(description: str) -> JsonObject:
    pair = _object("foxglove.KeyValuePair", "A key with its associated value",
                   {"key": {"type": "string", "description": "Key"},
                    "value": {"type": "string", "description": "Value"}})
    return _array(pair, description)


def _indices() -> JsonObject:
    return _array({"type": "integer", "minimum": 0},
                  "Indices into the `points` and `colors` attribute arrays, which can be used to "
                  "avoid duplicating attribute data.")


def _root(title: str, description: str, properties: JsonObject,
          required: Sequence[str]) -> JsonObject:
    return {"title": title, "description": description, "type": "object",
            "properties": properties, "required": list(required)}


def _primitive(title: str, description: str, properties: JsonObject) -> JsonObject:
    return _object(title, description, properties)


def _scene_entity() -> JsonObject:
    sphere = _primitive("foxglove.SpherePrimitive", "A primitive representing a sphere or ellipsoid", {
        "pose": _pose("Position of the center of the sphere and orientation of the sphere"),
        "size": _vector3("Size (diameter) of the sphere along each axis"),
        "color": _color("Color of the sphere")})
    cube = _primitive("foxglove.CubePrimitive", "A primitive representing a cube or rectangular prism", {
        "pose": _pose("Position of the center of the cube and orientation of the cube"),
        "size": _vector3("Size of the cube along each axis"),
        "color": _color("Color of the cube")})
    arrow = _primitive("foxglove.ArrowPrimitive", "A primitive representing an arrow", {
        "pose": _pose("Position of the arrow's tail and orientation of the arrow"),
        "shaft_length": _number("Length of the arrow shaft"),
        "shaft_diameter": _number("Diameter of the arrow shaft"),
        "head_length": _number("Length of the arrow head"),
        "head_diameter": _number("Diameter of the arrow head"),
        "color": _color("Color of the arrow")})
    cylinder = _primitive(
        "foxglove.CylinderPrimitive", "A primitive representing a cylinder, elliptic cylinder, or "
        "truncated cone", {
            "pose": _pose("Position of the center of the cylinder and orientation of the cylinder"),
            "size": _vector3("Size of the cylinder's bounding box"),
            "bottom_scale": _number("0-1, ratio of the diameter of the cylinder's bottom face"),
            "top_scale": _number("0-1, ratio of the diameter of the cylinder's top face"),
            "color": _color("Color of the cylinder")})
    line = _primitive("foxglove.LinePrimitive", "A primitive representing a series of points "
                      "connected by lines", {
        "type": _enum("foxglove.LineType", "Drawing primitive to use for lines", [
            ("LINE_STRIP", "Connected line segments: 0-1, 1-2, ..., (n-1)-n"),
            ("LINE_LOOP", "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0"),
            ("LINE_LIST", "Individual line segments: 0-1, 2-3, 4-5, ...")]),
        "pose": _pose("Origin of lines relative to reference frame"),
        "thickness": _number("Line thickness"),
        "scale_invariant": {"type": "boolean", "description": "Whether `thickness` is in screen "
                            "pixels (true) or world coordinates (false)"},
        "points": _array(_point3("A point representing a position in 3D space"),
                         "Points along the line"),
        "color": _color("Solid color to use for the whole line. Ignored if `colors` is non-empty."),
        "colors": _array(_color("A color in RGBA format"), "Per-point colors"),
        "indices": _indices()})
    triangles = _primitive("foxglove.TriangleListPrimitive", "A primitive representing a set of "
                           "triangles or a surface tiled by triangles", {
        "pose": _pose("Origin of triangles relative to reference frame"),
        "points": _array(_point3("A point representing a position in 3D space"),
                         "Vertices to use for triangles, interpreted as a list of triples"),
        "color": _color("Solid color to use for the whole shape. Ignored if `colors` is non-empty."),
        "colors": _array(_color("A color in RGBA format"), "Per-vertex colors"),
        "indices": _indices()})
    text = _primitive("foxglove.TextPrimitive", "A primitive representing a text label", {
        "pose": _pose("Position of the center of the text box and orientation of the text"),
        "billboard": {"type": "boolean", "description": "Whether the text should respect "
                      "`pose.orientation` (false) or always face the camera (true)"},
        "font_size": _number("Font size (height of one line of text)"),
        "scale_invariant": {"type": "boolean", "description": "Whether `font_size` is in screen "
                            "pixels (true) or world coordinates (false)"},
        "color": _color("Color of the text"),
        "text": {"type": "string", "description": "Text"}})
    model = _primitive("foxglove.ModelPrimitive", "A primitive representing a 3D model file loaded "
                       "from an external URL or embedded data", {
        "pose": _pose("Origin of model relative to reference frame"),
        "scale": _vector3("Scale factor to apply to the model along each axis"),
        "color": _color("Solid color to use for the whole model if `override_color` is true."),
        "override_color": {"type": "boolean", "description": "Whether to use the color specified "
                           "in `color` instead of any materials embedded in the original model."},
        "url": {"type": "string", "description": "URL pointing to model file."},
        "media_type": {"type": "string", "description": "Media type of embedded model"},
        "data": {"type": "string", "contentEncoding": "base64", "description": "Embedded model"}})
    return _object("foxglove.SceneEntity", "A visual element in a 3D scene. An entity may be "
                   "composed of multiple primitives which all share the same frame of reference.", {
        "timestamp": _time("Timestamp of the entity"),
        "frame_id": {"type": "string", "description": "Frame of reference"},
        "id": {"type": "string", "description": "Identifier for the entity. A entity will replace "
               "any prior entity on the same topic with the same `id`."},
        "lifetime": _duration("Length of time (relative to `timestamp`) after which the entity "
                              "should be automatically removed. Zero: until replaced or deleted."),
        "frame_locked": {"type": "boolean", "description": "False: the entity keeps its location "
                         "in the fixed frame; true: it follows the frame `frame_id`."},
        "metadata": _key_values("Additional user-provided metadata associated with the entity."),
        "arrows": _array(arrow, "Arrow primitives"),
        "cubes": _array(cube, "Cube primitives"),
        "spheres": _array(sphere, "Sphere primitives"),
        "cylinders": _array(cylinder, "Cylinder primitives"),
        "lines": _array(line, "Line primitives"),
        "triangles": _array(triangles, "Triangle list primitives"),
        "texts": _array(text, "Text primitives"),
        "models": _array(model, "Model primitives")})


SCENE_UPDATE: JsonObject = _root(
    "foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene", {
        "deletions": _array(_object(
            "foxglove.SceneEntityDeletion", "Command to remove previously published entities", {
                "timestamp": _time("Timestamp of the deletion. Only matching entities earlier than "
                                   "this timestamp will be deleted."),
                "type": _enum("foxglove.SceneEntityDeletionType", "Type of deletion action to "
                              "perform", [
                                  ("MATCHING_ID", "Delete the existing entity on the same topic "
                                   "that has the provided `id`"),
                                  ("ALL", "Delete all existing entities on the same topic")]),
                "id": {"type": "string", "description": "Identifier which must match if `type` is "
                       "`MATCHING_ID`."}}), "Scene entities to delete"),
        "entities": _array(_scene_entity(), "Scene entities to add or replace")},
    ["deletions", "entities"])

POSE_IN_FRAME: JsonObject = _root(
    "foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space", {
        "timestamp": _time("Timestamp of pose"),
        "frame_id": {"type": "string",
                     "description": "Frame of reference for pose position and orientation"},
        "pose": _pose("Pose in 3D space")},
    ["timestamp", "frame_id", "pose"])

LOCATION_FIX: JsonObject = _root(
    "foxglove.LocationFix", "A navigation satellite fix for any Global Navigation Satellite System", {
        "timestamp": _time("Timestamp of the message"),
        "frame_id": {"type": "string", "description": "Frame for the sensor. Latitude and "
                     "longitude readings are at the origin of the frame."},
        "latitude": _number("Latitude in degrees"),
        "longitude": _number("Longitude in degrees"),
        "altitude": _number("Altitude in meters"),
        "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9,
                                "maxItems": 9, "description": "Position covariance (m^2) defined "
                                "relative to a tangential plane through the reported position. "
                                "The components are East, North, and Up (ENU), in row-major order."},
        "position_covariance_type": _enum(
            "foxglove.PositionCovarianceType", "If `position_covariance` is available, "
            "`position_covariance_type` must be set to indicate the type of covariance.", [
                ("UNKNOWN", "Unknown position covariance type"),
                ("APPROXIMATED", "Position covariance is approximated"),
                ("DIAGONAL_KNOWN", "Position covariance is per-axis, so put it along the diagonal"),
                ("KNOWN", "Position covariance of the fix is known")]),
        "heading": _number("Heading (yaw angle), in radians, measured clockwise from north"),
        "velocity": _vector3("Velocity in local East-North-Up (ENU) frame in m/s"),
        "color": _color("Color used to visualize the location"),
        "metadata": _key_values("Additional user-provided metadata associated with the location fix.")},
    ["timestamp", "frame_id", "latitude", "longitude", "altitude", "position_covariance",
     "position_covariance_type"])

LOG_LEVELS = ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")

LOG: JsonObject = _root(
    "foxglove.Log", "A log message", {
        "timestamp": _time("Timestamp of log message"),
        "level": _enum("foxglove.LogLevel", "Log level",
                       [(name, f"{name.capitalize()} log level") for name in LOG_LEVELS]),
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"}},
    ["timestamp", "level", "message", "name", "file", "line"])

SCHEMAS: dict[str, JsonObject] = {s["title"]: s for s in (SCENE_UPDATE, POSE_IN_FRAME, LOCATION_FIX, LOG)}

# --- message builders -------------------------------------------------------------------------

IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def timestamp(now_s: float) -> dict[str, int]:
    """{"sec", "nsec"} of a non-negative time in seconds (nanoseconds rounded)."""
    if not math.isfinite(now_s) or now_s < 0:
        raise ValueError(f"a Foxglove timestamp needs a finite time >= 0 s, got {now_s}")
    total_ns = round(now_s * 1e9)
    return {"sec": total_ns // 1_000_000_000, "nsec": total_ns % 1_000_000_000}


def _vec(values: ArrayLike) -> dict[str, float]:
    x, y, z = (float(v) for v in np.asarray(values, dtype=float).reshape(3))
    return {"x": x, "y": y, "z": z}


def _rgba(color: Sequence[float]) -> dict[str, float]:
    r, g, b, a = (float(c) for c in color)
    return {"r": r, "g": g, "b": b, "a": a}


def _yaw_quaternion(yaw_enu_rad: float | None) -> dict[str, float]:
    """Rotation about +z (up) by the angle counterclockwise from east."""
    if yaw_enu_rad is None or not math.isfinite(yaw_enu_rad):
        return dict(IDENTITY)
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw_enu_rad / 2), "w": math.cos(yaw_enu_rad / 2)}


def scene_update_spheres(now_s: float, node_ids: Sequence[int], positions_enu_m: ArrayLike, *,
                         frame_id: str = "enu", diameter_m: float = 1.0,
                         own_id: int | None = None, lifetime_s: float = 2.0) -> dict[str, Any]:
    """A foxglove.SceneUpdate with one labelled sphere per node that has a position.

    Nodes whose row holds NaN (not placed) get no entity; with `lifetime_s` the old sphere then
    vanishes rather than standing still. `own_id`'s sphere is drawn in another colour.
    """
    positions = np.asarray(positions_enu_m, dtype=float).reshape(len(node_ids), 3)
    stamp = timestamp(now_s)
    lifetime = timestamp(lifetime_s)
    entities = []
    for node_id, position in zip(node_ids, positions, strict=True):
        if not np.isfinite(position).all():
            continue
        color = (0.95, 0.45, 0.1, 1.0) if node_id == own_id else (0.1, 0.5, 0.95, 1.0)
        label_at = position + np.array([0.0, 0.0, diameter_m])
        entities.append({
            "timestamp": stamp, "frame_id": frame_id, "id": f"node-{int(node_id)}",
            "lifetime": lifetime, "frame_locked": False,
            "metadata": [{"key": "node_id", "value": str(int(node_id))}],
            "arrows": [], "cubes": [], "cylinders": [], "lines": [], "triangles": [], "models": [],
            "spheres": [{"pose": {"position": _vec(position), "orientation": dict(IDENTITY)},
                         "size": _vec([diameter_m] * 3), "color": _rgba(color)}],
            "texts": [{"pose": {"position": _vec(label_at), "orientation": dict(IDENTITY)},
                       "billboard": True, "font_size": 14.0, "scale_invariant": True,
                       "color": _rgba((1.0, 1.0, 1.0, 1.0)), "text": str(int(node_id))}],
        })
    return {"deletions": [], "entities": entities}


def pose_in_frame(now_s: float, position_enu_m: ArrayLike, *, yaw_enu_rad: float | None = None,
                  frame_id: str = "enu") -> dict[str, Any]:
    """A foxglove.PoseInFrame; the yaw is counterclockwise from east (ENU), identity if None."""
    return {"timestamp": timestamp(now_s), "frame_id": frame_id,
            "pose": {"position": _vec(position_enu_m), "orientation": _yaw_quaternion(yaw_enu_rad)}}


def location_fix(now_s: float, lat_deg: float, lon_deg: float, altitude_m: float, *,
                 covariance_enu_m2: ArrayLike | None = None,
                 frame_id: str = "enu") -> dict[str, Any]:
    """A foxglove.LocationFix for the Map panel. A 3x3 ENU covariance (m²) is marked KNOWN;
    without one the covariance is zeros, type UNKNOWN."""
    if covariance_enu_m2 is None:
        covariance, kind = [0.0] * 9, 0
    else:
        covariance = [float(c) for c in np.asarray(covariance_enu_m2, dtype=float).reshape(9)]
        kind = 3
    return {"timestamp": timestamp(now_s), "frame_id": frame_id, "latitude": float(lat_deg),
            "longitude": float(lon_deg), "altitude": float(altitude_m),
            "position_covariance": covariance, "position_covariance_type": kind}


def log_entry(now_s: float, level: str | int, message: str, name: str, *, file: str = "",
              line: int = 0) -> dict[str, Any]:
    """A foxglove.Log; level by name ("INFO", "warning", ...) or number (0..5)."""
    if isinstance(level, str):
        if level.upper() not in LOG_LEVELS:
            raise ValueError(f"log level {level!r} is not one of {', '.join(LOG_LEVELS)}")
        number = LOG_LEVELS.index(level.upper())
    else:
        if not 0 <= int(level) < len(LOG_LEVELS):
            raise ValueError(f"log level {level} is outside 0..{len(LOG_LEVELS) - 1}")
        number = int(level)
    return {"timestamp": timestamp(now_s), "level": number, "message": str(message),
            "name": str(name), "file": file, "line": int(line)}
