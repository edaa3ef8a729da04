"""The JSON schemas of the Foxglove message types the recording and the live view use, in one place.

Written from Foxglove's schema definitions (https://docs.foxglove.dev/docs/sdk/schemas, the ``jsonschema``
flavour the foxglove-sdk repository generates): same titles, fields, types and ``required`` lists, descriptions
left out. ``time`` is ``{sec, nsec}``; in JSON, bytes are base64 strings (``contentEncoding``). Foxglove picks
its panels by the schema *name* (``foxglove.SceneUpdate`` ...), so the name and the field names are what matter;
the test validates every recorded message against these schemas.
"""

from __future__ import annotations

from typing import Any

Schema = dict[str, Any]

NUMBER: Schema = {"type": "number"}
BOOLEAN: Schema = {"type": "boolean"}
STRING: Schema = {"type": "string"}
BYTES: Schema = {"type": "string", "contentEncoding": "base64"}
COUNT: Schema = {"type": "integer", "minimum": 0}


def obj(title: str | None, **properties: Schema) -> Schema:
    """An object with every property required (as in every Foxglove message type)."""
    out: Schema = {"type": "object", "properties": properties, "required": list(properties)}
    return {"title": title, **out} if title else out


def array(items: Schema) -> Schema:
    return {"type": "array", "items": items}


def enum(title: str, *names: str) -> Schema:
    """A Foxglove enum: integers 0, 1, ... named in order."""
    return {"title": title, "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": COUNT, "nsec": {**COUNT, "maximum": 999_999_999}},
}
DURATION = {
    "type": "object",
    "title": "duration",
    "properties": {"sec": {"type": "integer"}, "nsec": {**COUNT, "maximum": 999_999_999}},
}
VECTOR3 = obj("foxglove.Vector3", x=NUMBER, y=NUMBER, z=NUMBER)
POINT3 = obj("foxglove.Point3", x=NUMBER, y=NUMBER, z=NUMBER)
QUATERNION = obj("foxglove.Quaternion", x=NUMBER, y=NUMBER, z=NUMBER, w=NUMBER)
COLOR = obj("foxglove.Color", r=NUMBER, g=NUMBER, b=NUMBER, a=NUMBER)
POSE = obj("foxglove.Pose", position=VECTOR3, orientation=QUATERNION)
KEY_VALUE = obj("foxglove.KeyValuePair", key=STRING, value=STRING)

ARROW = obj(
    "foxglove.ArrowPrimitive",
    pose=POSE,
    shaft_length=NUMBER,
    shaft_diameter=NUMBER,
    head_length=NUMBER,
    head_diameter=NUMBER,
    color=COLOR,
)
CUBE = obj("foxglove.CubePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
SPHERE = obj("foxglove.SpherePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
CYLINDER = obj(
    "foxglove.CylinderPrimitive", pose=POSE, size=VECTOR3, bottom_scale=NUMBER, top_scale=NUMBER, color=COLOR
)
LINE_TYPE = enum("foxglove.LineType", "LINE_STRIP", "LINE_LOOP", "LINE_LIST")
LINE = obj(
    "foxglove.LinePrimitive",
    type=LINE_TYPE,
    pose=POSE,
    thickness=NUMBER,
    scale_invariant=BOOLEAN,
    points=array(POINT3),
    color=COLOR,
    colors=array(COLOR),
    indices=array(COUNT),
)
TRIANGLES = obj(
    "foxglove.TriangleListPrimitive",
    pose=POSE,
    points=array(POINT3),
    color=COLOR,
    colors=array(COLOR),
    indices=array(COUNT),
)
TEXT = obj(
    "foxglove.TextPrimitive",
    pose=POSE,
    billboard=BOOLEAN,
    font_size=NUMBER,
    scale_invariant=BOOLEAN,
    color=COLOR,
    text=STRING,
)
MODEL = obj(
    "foxglove.ModelPrimitive",
    pose=POSE,
    scale=VECTOR3,
    color=COLOR,
    override_color=BOOLEAN,
    url=STRING,
    media_type=STRING,
    data=BYTES,
)
ENTITY = obj(
    "foxglove.SceneEntity",
    timestamp=TIME,
    frame_id=STRING,
    id=STRING,
    lifetime=DURATION,
    frame_locked=BOOLEAN,
    metadata=array(KEY_VALUE),
    arrows=array(ARROW),
    cubes=array(CUBE),
    spheres=array(SPHERE),
    cylinders=array(CYLINDER),
    lines=array(LINE),
    triangles=array(TRIANGLES),
    texts=array(TEXT),
    models=array(MODEL),
)
DELETION = obj(
    "foxglove.SceneEntityDeletion",
    timestamp=TIME,
    type=enum("foxglove.SceneEntityDeletionType", "MATCHING_ID", "ALL"),
    id=STRING,
)

SCENE_UPDATE = obj("foxglove.SceneUpdate", deletions=array(DELETION), entities=array(ENTITY))
FRAME_TRANSFORM = obj(
    "foxglove.FrameTransform",
    timestamp=TIME,
    parent_frame_id=STRING,
    child_frame_id=STRING,
    translation=VECTOR3,
    rotation=QUATERNION,
)
FRAME_TRANSFORMS = obj("foxglove.FrameTransforms", transforms=array(FRAME_TRANSFORM))
RAW_IMAGE = obj(
    "foxglove.RawImage",
    timestamp=TIME,
    frame_id=STRING,
    width=COUNT,
    height=COUNT,
    encoding=STRING,
    step=COUNT,
    data=BYTES,
)

#: schema name -> JSON schema, for every Foxglove type written
SCHEMAS: dict[str, Schema] = {s["title"]: s for s in (SCENE_UPDATE, FRAME_TRANSFORMS, RAW_IMAGE)}
