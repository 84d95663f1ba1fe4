"""Foxglove well-known JSON schemas and message builders used in fwctl artifacts.

The schemas follow Foxglove's published ``foxglove.*`` JSON schemas (field names, nesting and
enum values), restricted to what Foxglove's JSON-schema parser accepts: every object carries
``"type": "object"`` and ``"properties"``, every field has a single JSON type (or a ``oneOf`` of
numeric constants for enums), there are no arrays of arrays and no ``"null"`` type. The optional
``lineage``/``message_id`` provenance fields of recent Foxglove releases are left out.

Frames: fwctl writes positions and attitudes in the ``"ned"`` frame (x north, y east, z down).
Foxglove's 3D panel works in a right-handed z-up world, so every artifact also carries one static
:func:`frame_transform_world_ned` (``world`` is ENU). Quaternions are w-first in fwctl
(body FRD -> NED, PX4 order) and x, y, z, w in Foxglove messages; the builders convert.
Timestamps are flight time ``t_s`` (s, >= 0) written as ``{"sec", "nsec"}``.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

# --- schema building blocks ----------------------------------------------------------------------


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _obj(title: str, description: str, properties: dict[str, Any],
         required: Iterable[str] | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"title": title, "description": description, "type": "object",
                           "properties": properties}
    out["required"] = list(properties) if required is None else list(required)
    return out


def _array(items: dict[str, Any], description: str) -> dict[str, Any]:
    return {"type": "array", "items": items, "description": description}


def _enum(title: str, description: str, values: Mapping[str, int]) -> dict[str, Any]:
    return {"title": title, "description": description,
            "oneOf": [{"title": name, "const": value} for name, value in values.items()]}


def _time(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _duration(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _vector3(description: str) -> dict[str, Any]:
    return _obj("foxglove.Vector3", description, {
        "x": _number("x coordinate length"),
        "y": _number("y coordinate length"),
        "z": _number("z coordinate length"),
    })


def _point3(description: str) -> dict[str, Any]:
    return _obj("foxglove.Point3", description, {
        "x": _number("x coordinate position"),
        "y": _number("y coordinate position"),
        "z": _number("z coordinate position"),
    })


def _quaternion(description: str) -> dict[str, Any]:
    return _obj("foxglove.Quaternion", description, {
        "x": _number("x value"),
        "y": _number("y value"),
        "z": _number("z value"),
        "w": _number("w value"),
    })


def _color(description: str) -> dict[str, Any]:
    return _obj("foxglove.Color", description, {
        "r": _number("Red value between 0 and 1"),
        "g": _number("Green value between 0 and 1"),
        "b": _number("Blue value between 0 and 1"),
        "a": _number("Alpha value between 0 and 1"),
    })


def _pose(description: str) -> dict[str, Any]:
    return _obj("foxglove.Pose", description, {
        "position": _vector3("Point denoting position in 3D space"),
        "orientation": _quaternion("Quaternion denoting orientation in 3D space"),
    })


def _key_value_pairs(description: str) -> dict[str, Any]:
    return _array(_obj("foxglove.KeyValuePair", "A key with its associated value", {
        "key": {"type": "string", "description": "Key"},
        "value": {"type": "string", "description": "Value"},
    }), description)


def _index_array(description: str) -> dict[str, Any]:
    return _array({"type": "integer", "minimum": 0}, description)


LINE_TYPES = {"LINE_STRIP": 0, "LINE_LOOP": 1, "LINE_LIST": 2}
LOG_LEVELS = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}
DELETION_TYPES = {"MATCHING_ID": 0, "ALL": 1}
POSITION_COVARIANCE_TYPES = {"UNKNOWN": 0, "APPROXIMATED": 1, "DIAGONAL_KNOWN": 2, "KNOWN": 3}

# The eight primitive lists of a foxglove.SceneEntity, in Foxglove's order.
SCENE_PRIMITIVE_LISTS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                         "models")


def _scene_entity_schema() -> dict[str, Any]:
    """foxglove.SceneEntity with its eight primitive types. Long because it is a schema literal
    transcribed field by field from Foxglove's definition, not because it holds logic."""
    arrow = _obj("foxglove.ArrowPrimitive", "A primitive representing an arrow", {
        "pose": _pose("Position of the arrow's tail and orientation of the arrow"),
        "shaft_length": _number("Length of the arrow shaft"),
        "shaft_diameter": _number("Diameter of the arrow shaft"),
        "head_length": _number("Length of the arrow head"),
        "head_diameter": _number("Diameter of the arrow head"),
        "color": _color("Color of the arrow"),
    })
    cube = _obj("foxglove.CubePrimitive", "A primitive representing a cube or rectangular prism", {
        "pose": _pose("Position of the center of the cube and orientation of the cube"),
        "size": _vector3("Size of the cube along each axis"),
        "color": _color("Color of the cube"),
    })
    sphere = _obj("foxglove.SpherePrimitive", "A primitive representing a sphere or ellipsoid", {
        "pose": _pose("Position of the center of the sphere and orientation of the sphere"),
        "size": _vector3("Size (diameter) of the sphere along each axis"),
        "color": _color("Color of the sphere"),
    })
    cylinder = _obj("foxglove.CylinderPrimitive", "A primitive representing a cylinder, elliptic "
                    "cylinder, or truncated cone", {
                        "pose": _pose("Position of the center of the cylinder and orientation of "
                                      "the cylinder"),
                        "size": _vector3("Size of the cylinder's bounding box"),
                        "bottom_scale": _number("0-1, ratio of the diameter of the cylinder's "
                                                "bottom face (min z) to the bottom of the "
                                                "bounding box"),
                        "top_scale": _number("0-1, ratio of the diameter of the cylinder's top "
                                             "face (max z) to the top of the bounding box"),
                        "color": _color("Color of the cylinder"),
                    })
    line = _obj("foxglove.LinePrimitive", "A primitive representing a series of points connected "
                "by lines", {
                    "type": _enum("foxglove.LineType", "Drawing primitive to use for lines",
                                  LINE_TYPES),
                    "pose": _pose("Origin of lines relative to reference frame"),
                    "thickness": _number("Line thickness"),
                    "scale_invariant": {"type": "boolean", "description": "Whether `thickness` "
                                        "is in screen pixels (true) or world units (false)"},
                    "points": _array(_point3("A point representing a position in 3D space"),
                                     "Points along the line"),
                    "color": _color("Solid color to use for the whole line. Ignored if `colors` "
                                    "is non-empty."),
                    "colors": _array(_color("A color in RGBA format"), "Per-point colors (if "
                                     "non-empty, must have the same length as `points`)."),
                    "indices": _index_array("Indices into the `points` and `colors` attribute "
                                            "arrays; empty means 0..N-1"),
                })
    triangles = _obj("foxglove.TriangleListPrimitive", "A primitive representing a set of "
                     "triangles or a surface tiled by triangles", {
                         "pose": _pose("Origin of triangles relative to reference frame"),
                         "points": _array(_point3("A point representing a position in 3D space"),
                                          "Vertices to use for triangles, interpreted as a list "
                                          "of triples (0-1-2, 3-4-5, ...)"),
                         "color": _color("Solid color to use for the whole shape. Ignored if "
                                         "`colors` is non-empty."),
                         "colors": _array(_color("A color in RGBA format"), "Per-vertex colors"),
                         "indices": _index_array("Indices into the `points` and `colors` "
                                                 "attribute arrays"),
                     })
    text = _obj("foxglove.TextPrimitive", "A primitive representing a text label", {
        "pose": _pose("Position of the center of the text box and orientation of the text"),
        "billboard": {"type": "boolean", "description": "Whether the text should respect "
                      "`pose.orientation` (false) or always face the camera (true)"},
        "font_size": _number("Font size (height of one line of text)"),
        "scale_invariant": {"type": "boolean", "description": "Whether `font_size` is in screen "
                            "pixels (true) or world units (false)"},
        "color": _color("Color of the text"),
        "text": {"type": "string", "description": "Text"},
    })
    model = _obj("foxglove.ModelPrimitive", "A primitive representing a 3D model file loaded "
                 "from an external URL or embedded data", {
                     "pose": _pose("Origin of model relative to reference frame"),
                     "scale": _vector3("Scale factor to apply to the model along each axis"),
                     "color": _color("Solid color to use for the whole model if "
                                     "`override_color` is true."),
                     "override_color": {"type": "boolean", "description": "Whether to use "
                                        "`color` instead of the model's own materials"},
                     "url": {"type": "string", "description": "URL pointing to model file"},
                     "media_type": {"type": "string", "description": "Media type of embedded "
                                    "model (e.g. `model/gltf-binary`)"},
                     "data": {"type": "string", "contentEncoding": "base64",
                              "description": "Embedded model"},
                 })
    primitives = {"arrows": arrow, "cubes": cube, "spheres": sphere, "cylinders": cylinder,
                  "lines": line, "triangles": triangles, "texts": text, "models": model}
    properties: dict[str, Any] = {
        "timestamp": _time("Timestamp of the entity"),
        "frame_id": {"type": "string", "description": "Frame of reference"},
        "id": {"type": "string", "description": "Identifier for the entity. A entity will "
               "replace any prior entity on the same topic with the same `id`."},
        "lifetime": _duration("Length of time (relative to `timestamp`) after which the entity "
                              "should be automatically removed. Zero value indicates the entity "
                              "should remain visible until it is replaced or deleted."),
        "frame_locked": {"type": "boolean", "description": "Whether the entity should keep its "
                         "location in the fixed frame (false) or follow the frame specified in "
                         "`frame_id` as it moves relative to the fixed frame (true)"},
        "metadata": _key_value_pairs("Additional user-provided metadata associated with the "
                                     "entity. Keys must be unique."),
    }
    for name in SCENE_PRIMITIVE_LISTS:
        properties[name] = _array(primitives[name], f"{name.capitalize()} primitives")
    return _obj("foxglove.SceneEntity", "A visual element in a 3D scene. An entity may be "
                "composed of multiple primitives which all share the same frame of reference.",
                properties)


def _build_schemas() -> dict[str, dict[str, Any]]:
    schemas: dict[str, dict[str, Any]] = {}
    schemas["foxglove.FrameTransform"] = _obj(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space: the position and orientation of "
        "the child frame within the parent frame",
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": _vector3("Translation component of the transform, the position of "
                                    "the child frame's origin in the parent frame"),
            "rotation": _quaternion("Rotation component of the transform, the orientation of "
                                    "the child frame in the parent frame"),
        })
    schemas["foxglove.PoseInFrame"] = _obj(
        "foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space",
        {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": {"type": "string",
                         "description": "Frame of reference for pose position and orientation"},
            "pose": _pose("Pose in 3D space"),
        })
    schemas["foxglove.PosesInFrame"] = _obj(
        "foxglove.PosesInFrame",
        "An array of timestamped poses for an object or reference frame in 3D space",
        {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": {"type": "string",
                         "description": "Frame of reference for pose position and orientation"},
            "poses": _array(_pose("A position and orientation for an object or reference frame "
                                  "in 3D space"), "Poses in 3D space"),
        })
    schemas["foxglove.SceneUpdate"] = _obj(
        "foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene",
        {
            "deletions": _array(_obj(
                "foxglove.SceneEntityDeletion", "Command to remove previously published entities",
                {
                    "timestamp": _time("Timestamp of the deletion. Only matching entities "
                                       "earlier than this timestamp will be deleted."),
                    "type": _enum("foxglove.SceneEntityDeletionType",
                                  "Type of deletion action to perform", DELETION_TYPES),
                    "id": {"type": "string",
                           "description": "Identifier which must match if `type` is MATCHING_ID."},
                }), "Scene entities to delete"),
            "entities": _array(_scene_entity_schema(), "Scene entities to add or replace"),
        })
    schemas["foxglove.LocationFix"] = _obj(
        "foxglove.LocationFix", "A navigation satellite fix for any Global Navigation Satellite "
        "System",
        {
            "timestamp": _time("Timestamp of the message"),
            "frame_id": {"type": "string", "description": "Frame for the sensor. Latitude and "
                         "longitude readings are at the origin of the frame."},
            "latitude": _number("Latitude in degrees"),
            "longitude": _number("Longitude in degrees"),
            "altitude": _number("Altitude in meters"),
            "position_covariance": {
                "type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9,
                "description": "Position covariance (m^2) defined relative to a tangential plane "
                "through the reported position. The components are East, North, and Up (ENU), "
                "in row-major order."},
            "position_covariance_type": _enum(
                "foxglove.PositionCovarianceType", "If `position_covariance` is available, "
                "`position_covariance_type` must be set to indicate the type of covariance.",
                POSITION_COVARIANCE_TYPES),
        })
    schemas["foxglove.GeoJSON"] = _obj(
        "foxglove.GeoJSON", "GeoJSON data for annotating maps",
        {"geojson": {"type": "string", "description": "GeoJSON data encoded as a UTF-8 string"}})
    schemas["foxglove.Log"] = _obj(
        "foxglove.Log", "A log message",
        {
            "timestamp": _time("Timestamp of log message"),
            "level": _enum("foxglove.LogLevel", "Log level", LOG_LEVELS),
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        })
    return schemas


_SCHEMAS = _build_schemas()

#: Names of the Foxglove well-known schemas fwctl writes.
FOXGLOVE_SCHEMA_NAMES: tuple[str, ...] = tuple(_SCHEMAS)


def foxglove_schema(name: str) -> dict[str, Any]:
    """The JSON schema (a fresh copy) of the Foxglove well-known schema ``name``.

    Raises KeyError for names fwctl does not define.
    """
    return copy.deepcopy(_SCHEMAS[name])


def is_foxglove_schema(name: str) -> bool:
    """True if ``name`` is one of the Foxglove well-known schemas defined here."""
    return name in _SCHEMAS


# --- Foxglove's schema rules -------------------------------------------------------------------

_SCALAR_TYPES = ("boolean", "string", "number", "integer")


def foxglove_schema_problems(schema: Mapping[str, Any], where: str = "$") -> list[str]:
    """Every way ``schema`` breaks the rules of Foxglove's JSON-schema parser (empty if none).

    The root must be an object schema; each object needs ``"type": "object"`` and a
    ``"properties"`` mapping; each field has one JSON type (no type lists, no ``"null"``) or is an
    enum (``oneOf`` of numeric ``const``); array items are scalars or objects, never arrays.
    """
    problems: list[str] = []
    if not isinstance(schema, Mapping):
        return [f"{where}: schema is not a JSON object"]
    if schema.get("type") != "object":
        problems.append(f"{where}: object schema needs \"type\": \"object\", "
                        f"got {schema.get('type')!r}")
    properties = schema.get("properties")
    if not isinstance(properties, Mapping):
        problems.append(f"{where}: object schema needs a \"properties\" mapping")
        return problems
    for name, field in properties.items():
        path = f"{where}.{name}"
        if not isinstance(field, Mapping):
            problems.append(f"{path}: field schema is not a JSON object")
            continue
        if "oneOf" in field:
            alternatives = field["oneOf"]
            if not (isinstance(alternatives, list) and alternatives and all(
                    isinstance(a, Mapping) and isinstance(a.get("const"), (int, float))
                    and not isinstance(a.get("const"), bool) for a in alternatives)):
                problems.append(f"{path}: oneOf is only allowed as an enum of numeric consts")
            continue
        kind = field.get("type")
        if kind == "object":
            problems.extend(foxglove_schema_problems(field, path))
        elif kind == "array":
            items = field.get("items")
            if not isinstance(items, Mapping):
                problems.append(f"{path}: array needs an \"items\" schema")
                continue
            item_kind = items.get("type")
            if item_kind == "object":
                problems.extend(foxglove_schema_problems(items, f"{path}[]"))
            elif item_kind == "array":
                problems.append(f"{path}: arrays of arrays are not allowed")
            elif item_kind not in _SCALAR_TYPES:
                problems.append(f"{path}[]: unsupported item type {item_kind!r}")
            elif item_kind == "string" and "contentEncoding" in items:
                problems.append(f"{path}[]: contentEncoding is not allowed on array items")
        elif kind == "string":
            if field.get("contentEncoding") not in (None, "base64"):
                problems.append(f"{path}: unsupported contentEncoding "
                                f"{field.get('contentEncoding')!r}")
        elif kind not in _SCALAR_TYPES:
            problems.append(f"{path}: unsupported type {kind!r} (one of object, array, "
                            f"{', '.join(_SCALAR_TYPES)} is required)")
    return problems


# --- message builders --------------------------------------------------------------------------

SQRT_HALF = math.sqrt(0.5)

#: Frame names used in fwctl artifacts.
WORLD_FRAME = "world"  # ENU, z up: Foxglove's natural display frame
NED_FRAME = "ned"  # x north, y east, z down, origin at home


def foxglove_time(t_s: float) -> dict[str, int]:
    """Flight time ``t_s`` (s, finite, >= 0) as a Foxglove ``{"sec", "nsec"}`` timestamp."""
    t = float(t_s)
    if not (math.isfinite(t) and t >= 0.0):
        raise ValueError(f"timestamp must be a finite time >= 0 s, got {t_s!r}")
    ns = int(t * 1e9 + 0.5)  # same rounding as the MCAP log_time of the message
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _xyz(p: ArrayLike, what: str) -> dict[str, float]:
    a = np.asarray(p, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{what} must have 3 components (north, east, down), got {a.size}")
    return {"x": float(a[0]), "y": float(a[1]), "z": float(a[2])}


def quat_wxyz_to_foxglove(q_wxyz: ArrayLike) -> dict[str, float]:
    """A w-first quaternion (fwctl/PX4 order) as Foxglove's ``{"x","y","z","w"}``."""
    q = np.asarray(q_wxyz, dtype=float).reshape(-1)
    if q.shape != (4,):
        raise ValueError(f"quaternion must have 4 components (w, x, y, z), got {q.size}")
    return {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]), "w": float(q[0])}


def _color_dict(rgba: ArrayLike) -> dict[str, float]:
    c = np.asarray(rgba, dtype=float).reshape(-1)
    if c.shape != (4,):
        raise ValueError(f"color must be (r, g, b, a) in [0, 1], got {c.size} components")
    return {"r": float(c[0]), "g": float(c[1]), "b": float(c[2]), "a": float(c[3])}


def frame_transform_world_ned(t_s: float = 0.0) -> dict[str, Any]:
    """foxglove.FrameTransform placing the ``ned`` frame in the ENU ``world`` frame.

    Same origin; rotation (x, y, z, w) = (√½, √½, 0, 0), i.e. 180° about (north+east)/√2,
    which maps north to world y, east to world x and down to world -z.
    """
    return {
        "timestamp": foxglove_time(t_s),
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": NED_FRAME,
        "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
        "rotation": {"x": SQRT_HALF, "y": SQRT_HALF, "z": 0.0, "w": 0.0},
    }


def pose_in_frame(t_s: float, p_ned: Any, q_wxyz: Any, frame: str = NED_FRAME) -> dict[str, Any]:
    """foxglove.PoseInFrame of the aircraft.

    ``p_ned``: position (m) in ``frame`` (NED by default); ``q_wxyz``: attitude quaternion body
    (FRD) -> ``frame``, w-first (converted to Foxglove's x, y, z, w).
    """
    return {
        "timestamp": foxglove_time(t_s),
        "frame_id": frame,
        "pose": {"position": _xyz(p_ned, "position"), "orientation": quat_wxyz_to_foxglove(q_wxyz)},
    }


def poses_in_frame(t_s: float, positions: ArrayLike, quats_wxyz: ArrayLike,
                   frame: str = NED_FRAME) -> dict[str, Any]:
    """foxglove.PosesInFrame of a path: ``positions`` (n, 3) in m (NED), ``quats_wxyz`` (n, 4)
    body(FRD) -> NED, w-first."""
    p = np.asarray(positions, dtype=float)
    q = np.asarray(quats_wxyz, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (n, 3), got {p.shape}")
    if q.shape != (p.shape[0], 4):
        raise ValueError(f"quaternions must have shape ({p.shape[0]}, 4), got {q.shape}")
    poses = [
        {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}
        for (x, y, z), (qw, qx, qy, qz) in zip(p.tolist(), q.tolist())
    ]
    return {"timestamp": foxglove_time(t_s), "frame_id": frame, "poses": poses}


def line_strip_scene(t_s: float, entity_id: str, points: ArrayLike, color: ArrayLike,
                     frame: str = NED_FRAME, *, thickness: float = 3.0,
                     scale_invariant: bool = True) -> dict[str, Any]:
    """foxglove.SceneUpdate with one entity holding one LINE_STRIP through ``points`` (n, 3), m.

    Publish every step with the same ``entity_id``: Foxglove replaces the previous entity of that
    id, so the NMPC horizon moves instead of piling up. ``color`` is (r, g, b, a) in [0, 1];
    ``thickness`` is in screen pixels when ``scale_invariant`` (default) else in metres.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"line strip points must have shape (n, 3), got {pts.shape}")
    stamp = foxglove_time(t_s)
    line = {
        "type": LINE_TYPES["LINE_STRIP"],
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "thickness": float(thickness),
        "scale_invariant": bool(scale_invariant),
        "points": [{"x": x, "y": y, "z": z} for x, y, z in pts.tolist()],
        "color": _color_dict(color),
        "colors": [],
        "indices": [],
    }
    entity: dict[str, Any] = {
        "timestamp": stamp,
        "frame_id": frame,
        "id": str(entity_id),
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for name in SCENE_PRIMITIVE_LISTS:
        entity[name] = [line] if name == "lines" else []
    return {"deletions": [], "entities": [entity]}


def location_fix(t_s: float, lat_deg: float, lon_deg: float, alt_m: float,
                 frame: str = "aircraft") -> dict[str, Any]:
    """foxglove.LocationFix (Map panel): latitude/longitude in degrees, altitude in metres
    (whatever datum the caller's geodetic origin uses, usually AMSL); covariance unknown."""
    return {
        "timestamp": foxglove_time(t_s),
        "frame_id": frame,
        "latitude": float(lat_deg),
        "longitude": float(lon_deg),
        "altitude": float(alt_m),
        "position_covariance": [0.0] * 9,
        "position_covariance_type": POSITION_COVARIANCE_TYPES["UNKNOWN"],
    }


def geojson_line(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike | None = None,
                 properties: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """foxglove.GeoJSON holding one LineString Feature through the points (degrees; altitude in m
    as the third coordinate when given). GeoJSON orders coordinates longitude first."""

    lat = np.asarray(lat_deg, dtype=float).reshape(-1)
    lon = np.asarray(lon_deg, dtype=float).reshape(-1)
    if lat.shape != lon.shape or lat.size < 2:
        raise ValueError("a GeoJSON line needs at least two points of equal-length latitude and longitude")
    cols = [lon, lat] if alt_m is None else [lon, lat, np.asarray(alt_m, dtype=float).reshape(-1)]
    coords = np.round(np.column_stack(cols), 8).tolist()
    feature = {"type": "Feature", "properties": dict(properties or {}),
               "geometry": {"type": "LineString", "coordinates": coords}}
    return {"geojson": json.dumps({"type": "FeatureCollection", "features": [feature]}, allow_nan=False)}


def log_message(t_s: float, level: int | str, text: str, name: str = "fwctl") -> dict[str, Any]:
    """foxglove.Log: ``level`` is a name (``"debug"``, ``"info"``, ``"warning"``, ``"error"``,
    ``"fatal"``) or Foxglove's integer level (0..5)."""
    if isinstance(level, str):
        key = level.upper()
        if key == "WARN":
            key = "WARNING"
        if key not in LOG_LEVELS:
            raise ValueError(f"unknown log level {level!r}; use one of "
                             f"{', '.join(k.lower() for k in LOG_LEVELS)}")
        value = LOG_LEVELS[key]
    else:
        value = int(level)
        if value not in LOG_LEVELS.values():
            raise ValueError(f"log level must be 0..5, got {level!r}")
    return {"timestamp": foxglove_time(t_s), "level": value, "message": str(text),
            "name": str(name), "file": "", "line": 0}
