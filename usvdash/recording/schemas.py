"""The JSON schemas of every recorded topic, as Foxglove reads them (``jsonschema`` encoding).

Camera frames and the tracker's boxes use Foxglove's own schemas (``foxglove.CompressedImage``,
``foxglove.ImageAnnotations``; JSON versions, bytes as base64), so the Image panel shows the video
with boxes and no plug-in. Everything else uses usvdash's own schemas, generated from the pydantic
records in ``usvdash.recording.records`` and rewritten into the subset Foxglove's JSON-schema reader
(``parseJsonSchema`` of its mcap-support package, in Foxglove Studio and Lichtblick) accepts; it
skips a whole topic at the first field it cannot read:

- every ``$ref`` inlined (one self-contained object per topic);
- an optional field, which pydantic writes ``anyOf: [{type: X}, {type: null}]``, becomes
  ``{type: X, nullable: true}``: the reader wants one ``type`` string per field (it also refuses
  ``type: [X, "null"]``), and ``nullable`` (OpenAPI 3.0's keyword, which ajv honours) keeps null
  allowed for a validator;
- a dict field (``additionalProperties`` only) gets ``properties: {}``; a tuple of one type
  (``prefixItems``) gets ``items`` of that type;
- an array of arrays (obstacles, a detour, keep-in rings, fences), which the reader cannot type,
  moves from ``properties`` to ``patternProperties`` under its exact name: validators still check
  it, the reader skips it (Foxglove's Raw Messages panel shows it; a plot path cannot name it).
"""

from __future__ import annotations

import copy
import json
from typing import Any

from pydantic import BaseModel

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_COLOR = {
    "type": "object",
    "title": "foxglove.Color",
    "properties": {k: {"type": "number"} for k in ("r", "g", "b", "a")},
}
_POINT2 = {"type": "object", "title": "foxglove.Point2",
           "properties": {"x": {"type": "number"}, "y": {"type": "number"}}}

COMPRESSED_IMAGE: dict[str, Any] = {
    "title": "foxglove.CompressedImage",
    "description": "A compressed image",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}

IMAGE_ANNOTATIONS: dict[str, Any] = {
    "title": "foxglove.ImageAnnotations",
    "description": "Array of annotations for a 2D image",
    "type": "object",
    "properties": {
        "circles": {"type": "array", "items": {"type": "object", "title": "foxglove.CircleAnnotation",
                                               "properties": {"timestamp": _TIME, "position": _POINT2,
                                                              "diameter": {"type": "number"},
                                                              "thickness": {"type": "number"},
                                                              "fill_color": _COLOR,
                                                              "outline_color": _COLOR}}},
        "points": {"type": "array", "items": {
            "type": "object", "title": "foxglove.PointsAnnotation",
            "properties": {
                "timestamp": _TIME,
                "type": {"title": "foxglove.PointsAnnotationType", "type": "integer",
                         "oneOf": [{"title": t, "const": i} for i, t in enumerate(
                             ("UNKNOWN", "POINTS", "LINE_LOOP", "LINE_STRIP", "LINE_LIST"))]},
                "points": {"type": "array", "items": _POINT2},
                "outline_color": _COLOR,
                "outline_colors": {"type": "array", "items": _COLOR},
                "fill_color": _COLOR,
                "thickness": {"type": "number"},
            }}},
        "texts": {"type": "array", "items": {
            "type": "object", "title": "foxglove.TextAnnotation",
            "properties": {"timestamp": _TIME, "position": _POINT2, "text": {"type": "string"},
                           "font_size": {"type": "number"}, "text_color": _COLOR,
                           "background_color": _COLOR}}},
    },
}

LINE_LOOP = 2

NO_RETURN_M = 1e39
"""A ``foxglove.LaserScan`` beam with no return. The schema holds "distances of detections" at
equally spaced angles, with no range limits, and JSON has no infinity: a number beyond float32's
range (3.4e38), which Foxglove's 3D panel (ranges as float32) holds as +inf (REP 117's "no return")
and does not draw; a range of 0 would put the beam on the sensor. Its intensity is 0 as well.
(The largest double would do too, but writing it as text costs ~10x a short number.)"""

_VEC3 = {"type": "object", "title": "foxglove.Vector3",
         "properties": {k: {"type": "number"} for k in ("x", "y", "z")}}
_QUAT = {"type": "object", "title": "foxglove.Quaternion",
         "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")}}

FRAME_TRANSFORMS: dict[str, Any] = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {"transforms": {"type": "array", "items": {
        "type": "object", "title": "foxglove.FrameTransform",
        "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT}}}},
}

_POSE = {"type": "object", "title": "foxglove.Pose", "properties": {"position": _VEC3, "orientation": _QUAT}}
_NUMBER = {"type": "number"}
_POINT3 = {"type": "object", "title": "foxglove.Point3", "properties": {k: _NUMBER for k in ("x", "y", "z")}}


def _primitive(title: str, **fields: Any) -> dict[str, Any]:
    """An array of one of ``foxglove.SceneEntity``'s primitives (all of them have a pose and a color)."""
    return {"type": "array", "items": {"type": "object", "title": f"foxglove.{title}",
                                       "properties": {"pose": _POSE, **fields, "color": _COLOR}}}


def _enum(title: str, names: tuple[str, ...]) -> dict[str, Any]:
    return {"title": title, "type": "integer", "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


_INDICES = {"type": "array", "items": {"type": "integer", "minimum": 0}}
_COLORS_ = {"type": "array", "items": _COLOR}

SCENE_UPDATE: dict[str, Any] = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {
            "type": "object", "title": "foxglove.SceneEntityDeletion",
            "properties": {"timestamp": _TIME,
                           "type": _enum("foxglove.SceneEntityDeletionType", ("MATCHING_ID", "ALL")),
                           "id": {"type": "string"}}}},
        "entities": {"type": "array", "items": {
            "type": "object", "title": "foxglove.SceneEntity",
            "properties": {
                "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": {"type": "object", "title": "duration",
                             "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0}}},
                "frame_locked": {"type": "boolean"},
                "metadata": {"type": "array", "items": {"type": "object", "title": "foxglove.KeyValuePair",
                                                        "properties": {"key": {"type": "string"},
                                                                       "value": {"type": "string"}}}},
                "arrows": _primitive("ArrowPrimitive", shaft_length=_NUMBER, shaft_diameter=_NUMBER,
                                     head_length=_NUMBER, head_diameter=_NUMBER),
                "cubes": _primitive("CubePrimitive", size=_VEC3),
                "spheres": _primitive("SpherePrimitive", size=_VEC3),
                "cylinders": _primitive("CylinderPrimitive", size=_VEC3, bottom_scale=_NUMBER, top_scale=_NUMBER),
                "lines": _primitive("LinePrimitive", type=_enum("foxglove.LineType", ("LINE_STRIP", "LINE_LOOP",
                                                                                      "LINE_LIST")),
                                    thickness=_NUMBER, scale_invariant={"type": "boolean"},
                                    points={"type": "array", "items": _POINT3}, colors=_COLORS_, indices=_INDICES),
                "triangles": _primitive("TriangleListPrimitive", points={"type": "array", "items": _POINT3},
                                        colors=_COLORS_, indices=_INDICES),
                "texts": _primitive("TextPrimitive", billboard={"type": "boolean"}, font_size=_NUMBER,
                                    scale_invariant={"type": "boolean"}, text={"type": "string"}),
                "models": _primitive("ModelPrimitive", scale=_VEC3, override_color={"type": "boolean"},
                                     url={"type": "string"}, media_type={"type": "string"},
                                     data={"type": "string", "contentEncoding": "base64"}),
            }}},
    },
}

CAMERA_CALIBRATION: dict[str, Any] = {
    "title": "foxglove.CameraCalibration",
    "description": "Camera calibration parameters",
    "type": "object",
    "properties": {
        "timestamp": _TIME, "frame_id": {"type": "string"},
        "width": {"type": "integer", "minimum": 0}, "height": {"type": "integer", "minimum": 0},
        "distortion_model": {"type": "string"},
        "D": {"type": "array", "items": _NUMBER},
        "K": {"type": "array", "items": _NUMBER, "minItems": 9, "maxItems": 9},
        "R": {"type": "array", "items": _NUMBER, "minItems": 9, "maxItems": 9},
        "P": {"type": "array", "items": _NUMBER, "minItems": 12, "maxItems": 12},
    },
}
LASER_SCAN: dict[str, Any] = {
    "title": "foxglove.LaserScan",
    "description": "A single scan from a planar laser range-finder",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "pose": _POSE,
        "start_angle": {"type": "number"},
        "end_angle": {"type": "number"},
        "ranges": {"type": "array", "items": {"type": "number"}},
        "intensities": {"type": "array", "items": {"type": "number"}},
    },
}


def model_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``model``'s JSON schema with every ``$ref`` replaced by its definition."""
    schema = model.model_json_schema()
    defs = schema.pop("$defs", {})

    def inline(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                return inline(copy.deepcopy(defs[ref.removeprefix("#/$defs/")]))
            return {k: inline(v) for k, v in node.items()}
        if isinstance(node, list):
            return [inline(v) for v in node]
        return node

    result: dict[str, Any] = foxglove_form(inline(schema))
    return result


def foxglove_form(node: Any) -> Any:
    """``node`` rewritten into what Foxglove's JSON-schema reader accepts (see the module's docstring)."""
    if isinstance(node, list):
        return [foxglove_form(v) for v in node]
    if not isinstance(node, dict):
        return node
    node = {k: foxglove_form(v) for k, v in node.items()}
    alternatives = node.get("anyOf")
    if isinstance(alternatives, list):
        others = [a for a in alternatives if a != {"type": "null"}]
        if len(others) == 1 and len(others) < len(alternatives):
            node = {**{k: v for k, v in node.items() if k != "anyOf"}, **others[0],
                    "nullable": True}
            if "const" in node:
                node["enum"] = [node.pop("const")]
            if isinstance(node.get("enum"), list) and None not in node["enum"]:
                node["enum"] = [*node["enum"], None]
    prefix = node.get("prefixItems")
    if node.get("type") == "array" and "items" not in node and isinstance(prefix, list) and prefix \
            and all(p == prefix[0] for p in prefix):
        node["items"] = prefix[0]  # a pair of numbers: an array of numbers to the reader
    if node.get("type") == "object" and isinstance(node.get("additionalProperties"), dict | bool):
        node.setdefault("properties", {})
    props = node.get("properties")
    if isinstance(props, dict):
        nested = {k: v for k, v in props.items() if _array_of_arrays(v)}
        if nested:
            node["properties"] = {k: v for k, v in props.items() if k not in nested}
            node["patternProperties"] = {**node.get("patternProperties", {}),
                                         **{f"^{k}$": v for k, v in nested.items()}}
    return node


def _array_of_arrays(node: Any) -> bool:
    items = node.get("items") if isinstance(node, dict) and node.get("type") == "array" else None
    return isinstance(items, dict) and items.get("type") == "array"


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, separators=(",", ":")).encode()
