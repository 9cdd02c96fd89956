"""The JSON schemas of every recorded topic, as Foxglove reads them (``jsonschema`` encoding).

Camera frames and the tracker's boxes use Foxglove's own schemas (``foxglove.CompressedImage``,
``foxglove.ImageAnnotations``; JSON versions, bytes as base64), so the Image panel shows the video
with boxes and no plug-in. Everything else uses usvdash's own schemas, generated from the pydantic
records in ``usvdash.recording.records`` with every ``$ref`` inlined (Foxglove's JSON schema reader
wants one self-contained object per topic).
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

SCENE_UPDATE: dict[str, Any] = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {"type": "object"}},
        "entities": {"type": "array", "items": {
            "type": "object", "title": "foxglove.SceneEntity",
            "properties": {
                "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                              "nsec": {"type": "integer"}}},
                "frame_locked": {"type": "boolean"},
                "cubes": {"type": "array", "items": {
                    "type": "object", "title": "foxglove.CubePrimitive",
                    "properties": {"pose": {"type": "object", "title": "foxglove.Pose",
                                            "properties": {"position": _VEC3, "orientation": _QUAT}},
                                   "size": _VEC3, "color": _COLOR}}},
            }}},
    },
}


_POSE = {"type": "object", "title": "foxglove.Pose", "properties": {"position": _VEC3, "orientation": _QUAT}}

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

    result: dict[str, Any] = inline(schema)
    return result


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, separators=(",", ":")).encode()
