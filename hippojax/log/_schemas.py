"""Schemas written into hippojax MCAP files: foxglove JSON schemas and ROS 2 message definitions.

The foxglove schemas follow the published ``foxglove-sdk/schemas/jsonschema/*.json`` (same titles,
field names, types, nsec bounds and ``required`` lists; the newer optional provenance fields
``message_id`` and ``lineage`` are left out since we never send them). They are built here from
small pieces so that every message we write can be validated against exactly the schema bytes
stored in the file.

ROS 2 definitions are the .msg texts of the standard packages, concatenated with their
dependencies in the ``MSG: pkg/Type`` form that MCAP's ros2msg schema encoding uses.
``hippojax_msgs/msg/Series`` is our own type for the lossless time series (state, bodies,
controller and estimator internals).
"""

from __future__ import annotations

import json
from typing import Any

__all__ = ["FOXGLOVE_SCHEMAS", "ROS2_MSGDEFS", "SERIES_TYPE", "foxglove_schema_bytes"]


def _time(desc: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": desc,
    }


def _duration(desc: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": desc,
    }


def _obj(title: str, desc: str, props: dict[str, Any]) -> dict[str, Any]:
    # foxglove-sdk's generated schemas mark every field required
    return {"title": title, "description": desc, "type": "object", "properties": props, "required": list(props)}


def _num(desc: str) -> dict[str, Any]:
    return {"type": "number", "description": desc}


def _str(desc: str) -> dict[str, Any]:
    return {"type": "string", "description": desc}


def _bool(desc: str) -> dict[str, Any]:
    return {"type": "boolean", "description": desc}


def _array(items: dict[str, Any], desc: str) -> dict[str, Any]:
    return {"type": "array", "items": items, "description": desc}


def _vector3(desc: str) -> dict[str, Any]:
    d = _obj("foxglove.Vector3", desc, {a: _num(f"{a} coordinate length") for a in "xyz"})
    return d


def _point3(desc: str) -> dict[str, Any]:
    return _obj("foxglove.Point3", desc, {a: _num(f"{a} coordinate position") for a in "xyz"})


def _quaternion(desc: str) -> dict[str, Any]:
    return _obj("foxglove.Quaternion", desc, {a: _num(f"{a} value") for a in "xyzw"})


def _pose(desc: str) -> dict[str, Any]:
    return _obj(
        "foxglove.Pose",
        desc,
        {
            "position": _vector3("Point denoting position in 3D space"),
            "orientation": _quaternion("Quaternion denoting orientation in 3D space"),
        },
    )


def _color(desc: str) -> dict[str, Any]:
    return _obj(
        "foxglove.Color",
        desc,
        {
            "r": _num("Red value between 0 and 1"),
            "g": _num("Green value between 0 and 1"),
            "b": _num("Blue value between 0 and 1"),
            "a": _num("Alpha value between 0 and 1"),
        },
    )


def _enum(title: str, desc: str, values: list[tuple[str, int, str]]) -> dict[str, Any]:
    return {
        "title": title,
        "description": desc,
        "oneOf": [{"title": n, "const": v, "description": d} for n, v, d in values],
    }


def _frame_transform() -> dict[str, Any]:
    d = _obj(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space",
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": _str("Name of the parent frame"),
            "child_frame_id": _str("Name of the child frame"),
            "translation": _vector3("Translation component of the transform"),
            "rotation": _quaternion("Rotation component of the transform"),
        },
    )
    d["$comment"] = "Generated from the published foxglove schema by hippojax.log"
    return d


def _pose_in_frame() -> dict[str, Any]:
    return _obj(
        "foxglove.PoseInFrame",
        "A timestamped pose for an object or reference frame in 3D space",
        {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": _str("Frame of reference for pose position and orientation"),
            "pose": _pose("Pose in 3D space"),
        },
    )


def _scene_update() -> dict[str, Any]:
    deletion = _obj(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        {
            "timestamp": _time(
                "Timestamp of the deletion. Only matching entities earlier than this timestamp will be deleted."
            ),
            "type": _enum(
                "foxglove.SceneEntityDeletionType",
                "Type of deletion action to perform",
                [
                    ("MATCHING_ID", 0, "Delete the existing entity on the same topic that has the provided `id`"),
                    ("ALL", 1, "Delete all existing entities on the same topic"),
                ],
            ),
            "id": _str("Identifier which must match if `type` is `MATCHING_ID`."),
        },
    )
    kv = _obj("foxglove.KeyValuePair", "A key with its associated value", {"key": _str("Key"), "value": _str("Value")})
    arrow = _obj(
        "foxglove.ArrowPrimitive",
        "A primitive representing an arrow",
        {
            "pose": _pose("Position of the arrow's tail and orientation of the arrow."),
            "shaft_length": _num("Length of the arrow shaft"),
            "shaft_diameter": _num("Diameter of the arrow shaft"),
            "head_length": _num("Length of the arrow head"),
            "head_diameter": _num("Diameter of the arrow head"),
            "color": _color("Color of the arrow"),
        },
    )
    cube = _obj(
        "foxglove.CubePrimitive",
        "A primitive representing a cube or rectangular prism",
        {
            "pose": _pose("Position of the center of the cube and orientation of the cube"),
            "size": _vector3("Size of the cube along each axis"),
            "color": _color("Color of the cube"),
        },
    )
    sphere = _obj(
        "foxglove.SpherePrimitive",
        "A primitive representing a sphere or ellipsoid",
        {
            "pose": _pose("Position of the center of the sphere and orientation of the sphere"),
            "size": _vector3("Size (diameter) of the sphere along each axis"),
            "color": _color("Color of the sphere"),
        },
    )
    cylinder = _obj(
        "foxglove.CylinderPrimitive",
        "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
        {
            "pose": _pose("Position of the center of the cylinder and orientation of the cylinder."),
            "size": _vector3("Size of the cylinder's bounding box"),
            "bottom_scale": _num(
                "0-1, ratio of the diameter of the cylinder's bottom face (min z) to the bounding box"
            ),
            "top_scale": _num("0-1, ratio of the diameter of the cylinder's top face (max z) to the bounding box"),
            "color": _color("Color of the cylinder"),
        },
    )
    indices = _array({"type": "integer", "minimum": 0}, "Indices into the `points` and `colors` attribute arrays")
    line = _obj(
        "foxglove.LinePrimitive",
        "A primitive representing a series of points connected by lines",
        {
            "type": _enum(
                "foxglove.LineType",
                "Drawing primitive to use for lines",
                [
                    ("LINE_STRIP", 0, "Connected line segments: 0-1, 1-2, ..., (n-1)-n"),
                    ("LINE_LOOP", 1, "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0"),
                    ("LINE_LIST", 2, "Individual line segments: 0-1, 2-3, 4-5, ..."),
                ],
            ),
            "pose": _pose("Origin of lines relative to reference frame"),
            "thickness": _num("Line thickness"),
            "scale_invariant": _bool("Indicates whether `thickness` is a fixed size in screen pixels (true)"),
            "points": _array(_point3("A point representing a position in 3D space"), "Points along the line"),
            "color": _color("Solid color to use for the whole line. One of `color` or `colors` must be provided."),
            "colors": _array(_color("A color in RGBA format"), "Per-point colors"),
            "indices": indices,
        },
    )
    triangles = _obj(
        "foxglove.TriangleListPrimitive",
        "A primitive representing a set of triangles or a surface tiled by triangles",
        {
            "pose": _pose("Origin of triangles relative to reference frame"),
            "points": _array(_point3("A point representing a position in 3D space"), "Vertices to use for triangles"),
            "color": _color("Solid color to use for the whole shape."),
            "colors": _array(_color("A color in RGBA format"), "Per-vertex colors"),
            "indices": indices,
        },
    )
    text = _obj(
        "foxglove.TextPrimitive",
        "A primitive representing a text label",
        {
            "pose": _pose("Position of the center of the text box and orientation of the text."),
            "billboard": _bool("Whether the text should respect `pose.orientation` (false) or face the camera (true)"),
            "font_size": _num("Font size (height of one line of text)"),
            "scale_invariant": _bool("Indicates whether `font_size` is a fixed size in screen pixels (true)"),
            "color": _color("Color of the text"),
            "text": _str("Text"),
        },
    )
    model = _obj(
        "foxglove.ModelPrimitive",
        "A primitive representing a 3D model file loaded from an external URL or embedded data",
        {
            "pose": _pose("Origin of model relative to reference frame"),
            "scale": _vector3("Scale factor to apply to the model along each axis"),
            "color": _color("Solid color to use for the whole model if `override_color` is true."),
            "override_color": _bool("Whether to use the color specified in `color` instead of any materials"),
            "url": _str("URL pointing to model file. One of `url` or `data` should be provided."),
            "media_type": _str("Media type of embedded model (e.g. `model/gltf-binary`)."),
            "data": {"type": "string", "contentEncoding": "base64", "description": "Embedded model."},
        },
    )
    entity = _obj(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same "
        "frame of reference.",
        {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": _str("Frame of reference"),
            "id": _str("Identifier for the entity. A entity will replace any prior entity on the same topic with the "
                       "same `id`."),
            "lifetime": _duration("Length of time (relative to `timestamp`) after which the entity should be "
                                  "automatically removed. Zero value indicates the entity should remain visible until "
                                  "it is replaced or deleted."),
            "frame_locked": _bool("Whether the entity should keep its location in the fixed frame (false) or follow "
                                  "the frame specified in `frame_id` as it moves relative to the fixed frame (true)"),
            "metadata": _array(
                kv, "Additional user-provided metadata associated with the entity. Keys must be unique."
            ),
            "arrows": _array(arrow, "Arrow primitives"),
            "cubes": _array(cube, "Cube primitives"),
            "spheres": _array(sphere, "Sphere primitives"),
            "cylinders": _array(cylinder, "Cylinder primitives"),
            "lines": _array(line, "Line primitives"),
            "triangles": _array(triangles, "Triangle list primitives"),
            "texts": _array(text, "Text primitives"),
            "models": _array(model, "Model primitives"),
        },
    )
    d = _obj(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        {
            "deletions": _array(deletion, "Scene entities to delete"),
            "entities": _array(entity, "Scene entities to add or replace"),
        },
    )
    return d


FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransform": _frame_transform(),
    "foxglove.PoseInFrame": _pose_in_frame(),
    "foxglove.SceneUpdate": _scene_update(),
}


def foxglove_schema_bytes(name: str) -> bytes:
    return json.dumps(FOXGLOVE_SCHEMAS[name], indent=2).encode()


_SEP = "\n" + "=" * 80 + "\n"

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_VEC3 = "float64 x\nfloat64 y\nfloat64 z\n"
_POSE = "Point position\nQuaternion orientation\n"


def _with_deps(main: str, deps: list[tuple[str, str]]) -> str:
    return main + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps)


SERIES_TYPE = "hippojax_msgs/msg/Series"

ROS2_MSGDEFS: dict[str, str] = {
    "geometry_msgs/msg/PoseStamped": _with_deps(
        "std_msgs/Header header\nPose pose\n",
        [
            ("std_msgs/Header", _HEADER),
            ("builtin_interfaces/Time", _TIME),
            ("geometry_msgs/Pose", _POSE),
            ("geometry_msgs/Point", _POINT),
            ("geometry_msgs/Quaternion", _QUAT),
        ],
    ),
    "nav_msgs/msg/Odometry": _with_deps(
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist\n",
        [
            ("std_msgs/Header", _HEADER),
            ("builtin_interfaces/Time", _TIME),
            ("geometry_msgs/PoseWithCovariance", "Pose pose\nfloat64[36] covariance\n"),
            ("geometry_msgs/Pose", _POSE),
            ("geometry_msgs/Point", _POINT),
            ("geometry_msgs/Quaternion", _QUAT),
            ("geometry_msgs/TwistWithCovariance", "Twist twist\nfloat64[36] covariance\n"),
            ("geometry_msgs/Twist", "Vector3 linear\nVector3 angular\n"),
            ("geometry_msgs/Vector3", _VEC3),
        ],
    ),
    "sensor_msgs/msg/Imu": _with_deps(
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
        [
            ("std_msgs/Header", _HEADER),
            ("builtin_interfaces/Time", _TIME),
            ("geometry_msgs/Quaternion", _QUAT),
            ("geometry_msgs/Vector3", _VEC3),
        ],
    ),
    "tf2_msgs/msg/TFMessage": _with_deps(
        "geometry_msgs/TransformStamped[] transforms\n",
        [
            ("geometry_msgs/TransformStamped", "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"),
            ("std_msgs/Header", _HEADER),
            ("builtin_interfaces/Time", _TIME),
            ("geometry_msgs/Transform", "Vector3 translation\nQuaternion rotation\n"),
            ("geometry_msgs/Vector3", _VEC3),
            ("geometry_msgs/Quaternion", _QUAT),
        ],
    ),
    SERIES_TYPE: _with_deps(
        "# One row of a hippojax time series; the column names are in the channel metadata \"columns\".\n"
        "builtin_interfaces/Time stamp\nfloat64[] values\n",
        [("builtin_interfaces/Time", _TIME)],
    ),
}
