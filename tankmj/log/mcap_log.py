"""MCAP run logs (JSON messages) that open offline in Foxglove, and their reader.

Writing
-------
:class:`RunLog` is a context manager around ``mcap.writer.Writer``::

    with RunLog("runs/dlc.mcap", metadata={"scenario": "dlc_80kmh", "fill": 0.6}) as log:
        for step in ...:
            log.timeseries("/vehicle", t, {"speed_mps": v, "ltr": ltr, ...})
            log.frames(t, [transform("world", "tractor", pos, quat_wxyz)])
        log.scene(0.0, [entity("tank", "trailer", triangles=[mesh_triangles(V, F)])])

* Every message is JSON (``message_encoding="json"``) described by a JSON
  schema (schema encoding ``"jsonschema"``).  Log time and publish time are
  the simulated time ``t`` [s] rounded to integer nanoseconds.
* Messages go into the writer's zstd-compressed chunks (1 MiB), i.e. they are
  buffered in memory and written a chunk at a time.
* The file is written to a hidden temporary file in the destination folder and
  renamed onto ``path`` by :meth:`RunLog.close` (``os.replace``: atomic on one
  file system).  An existing file at ``path`` is untouched until then.  When the
  ``with`` body raises, the log is still finalised with everything logged so
  far plus a metadata record ``run_status`` (``status="failed"``, exception
  text, traceback), then renamed, and the exception propagates.  A clean run
  gets ``run_status`` with ``status="ok"``.  Only a killed process (SIGKILL,
  power loss) can leave the temporary ``.<name>.*.mcap.tmp`` behind.
* The caller's ``metadata`` dict is one MCAP metadata record named
  ``"tankmj"``; every value is converted to a string (containers as JSON).

Channels
--------
``timeseries(topic, t, values)``
    Scalar signals, one message per call:
    ``{"timestamp": {"sec", "nsec"}, "<field>": number, ...}``.  The schema
    (``tankmj.Timeseries``) is generated from the first message's keys; later
    messages must carry the same keys.  Values must be real numbers (bool,
    int, float, numpy scalars); they are written as floats.  NaN and +-inf are
    written as JSON ``null`` (JSON has no NaN), counted per field in
    :attr:`RunLog.nonfinite`, reported once per field with a
    ``RuntimeWarning`` and listed in ``run_status``.  The readers turn null
    back into NaN.  The fields are declared ``"type": "number"``, not
    ``["number", "null"]``: Foxglove's JSON-schema parser
    (``packages/mcap-support/src/parseJsonSchema.ts`` in foxglove/studio)
    rejects type arrays, which would make the whole channel unreadable there.
    Null therefore means "non-finite" by this module's convention.

``frames(t, transforms, topic="/tf")``
    ``foxglove.FrameTransforms``.

``scene(t, entities, deletions=(), topic="/scene")``
    ``foxglove.SceneUpdate`` with entities made of arrows, cubes, spheres,
    cylinders, lines, triangles (a tank mesh), texts and models.

A frames/scene message holding a non-finite number cannot be expressed in
those schemas; it is dropped, counted in :attr:`RunLog.dropped` and listed in
``run_status`` (a diverged run keeps its log instead of crashing the logger).

Foxglove schemas
----------------
The two well-known schemas are built below field by field after the official
generated JSON schemas of github.com/foxglove/foxglove-sdk:
``schemas/jsonschema/FrameTransforms.json`` (commits c2981a4 and 3b892da) and
``schemas/jsonschema/SceneUpdate.json`` (commit 7250564), documented at
docs.foxglove.dev/docs/visualization/message-schemas/ (scene-update,
frame-transforms).  ``foxglove.FrameTransform`` = timestamp, parent_frame_id,
child_frame_id, translation (Vector3), rotation (Quaternion x, y, z, w);
``foxglove.SceneEntity`` = timestamp, frame_id, id, lifetime, frame_locked,
metadata, arrows, cubes, spheres, cylinders, lines, triangles, texts, models.
Same titles, property names, JSON types, enum constants (``oneOf`` +
``const``), time/duration objects ``{sec, nsec}``, ``contentEncoding: base64``
and ``required`` lists; the descriptions are our own and shorter.  The
optional ``message_id``/``lineage`` properties of a later SceneUpdate.json
(commit 40ea5eb) are left out: optional, and unknown to older Foxglove.

Reading
-------
:func:`read_run`, :func:`read_timeseries`, :func:`read_metadata`.  A missing,
truncated or corrupt file raises :class:`~tankmj.errors.TankmjError` naming
the file.
"""

from __future__ import annotations

import base64
import json
import math
import numbers
import os
import tempfile
import traceback
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from tankmj.errors import TankmjError

__all__ = [
    "RunLog",
    "read_run",
    "read_timeseries",
    "read_metadata",
    "pose",
    "transform",
    "entity",
    "mesh_triangles",
    "FRAME_TRANSFORMS_SCHEMA",
    "SCENE_UPDATE_SCHEMA",
    "timeseries_schema",
]

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
METADATA_NAME = "tankmj"
RUN_STATUS_NAME = "run_status"
_KIND_KEY = "tankmj.kind"  # channel metadata: "timeseries" | "foxglove"

# --------------------------------------------------------------------------
# JSON schemas (structure of foxglove-sdk/schemas/jsonschema/*.json)
# --------------------------------------------------------------------------


def _time_schema(desc: str) -> dict:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": desc,
    }


def _duration_schema(desc: str) -> dict:
    return {
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "description": desc,
    }


def _obj(title: str, desc: str, props: dict, required: list[str] | None = None) -> dict:
    return {
        "title": title,
        "description": desc,
        "type": "object",
        "properties": props,
        "required": list(props) if required is None else required,
    }


def _array(items: dict, desc: str) -> dict:
    return {"type": "array", "items": items, "description": desc}


def _num(desc: str) -> dict:
    return {"type": "number", "description": desc}


def _vector3(desc: str) -> dict:
    return _obj("foxglove.Vector3", desc, {k: _num(f"{k} coordinate length") for k in "xyz"})


def _point3(desc: str = "A position in 3D space") -> dict:
    return _obj("foxglove.Point3", desc, {k: _num(f"{k} coordinate position") for k in "xyz"})


def _quaternion(desc: str) -> dict:
    return _obj("foxglove.Quaternion", desc, {k: _num(f"{k} value") for k in "xyzw"})


def _pose(desc: str) -> dict:
    return _obj(
        "foxglove.Pose",
        desc,
        {"position": _vector3("Position in 3D space"), "orientation": _quaternion("Orientation in 3D space")},
    )


def _color(desc: str) -> dict:
    names = {"r": "Red", "g": "Green", "b": "Blue", "a": "Alpha"}
    return _obj("foxglove.Color", desc, {k: _num(f"{v} value between 0 and 1") for k, v in names.items()})


def _enum(title: str, desc: str, values: list[tuple[str, int, str]]) -> dict:
    return {
        "title": title,
        "description": desc,
        "oneOf": [{"title": n, "const": c, "description": d} for n, c, d in values],
    }


def _indices() -> dict:
    return _array({"type": "integer", "minimum": 0}, "Indices into `points` and `colors`; empty means 0..N-1")


def _build_frame_transforms_schema() -> dict:
    ft = _obj(
        "foxglove.FrameTransform",
        "Position and orientation of a child frame in a parent frame (translation applied first, then rotation)",
        {
            "timestamp": _time_schema("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": _vector3("Position of the child frame's origin in the parent frame"),
            "rotation": _quaternion("Orientation of the child frame in the parent frame"),
        },
    )
    schema = _obj(
        "foxglove.FrameTransforms",
        "An array of FrameTransform messages",
        {"transforms": _array(ft, "Array of transforms")},
    )
    return {"$comment": "After github.com/foxglove/foxglove-sdk schemas/jsonschema/FrameTransforms.json", **schema}


_COLOR = ("color", "color")
_POSE = ("pose", "pose")

# primitive array name -> (schema title, description, [(field, kind)]); every field is required
# in the official schema.  The kinds drive both the schema and the input normalisation.
_PRIMITIVES: dict[str, tuple[str, str, list[tuple[str, str]]]] = {
    "arrows": (
        "foxglove.ArrowPrimitive",
        "An arrow (identity orientation points along +x)",
        [_POSE, ("shaft_length", "number"), ("shaft_diameter", "number"), ("head_length", "number"),
         ("head_diameter", "number"), _COLOR],
    ),
    "cubes": ("foxglove.CubePrimitive", "A cube or rectangular prism", [_POSE, ("size", "vec3"), _COLOR]),
    "spheres": ("foxglove.SpherePrimitive", "A sphere or ellipsoid", [_POSE, ("size", "vec3"), _COLOR]),
    "cylinders": (
        "foxglove.CylinderPrimitive",
        "A cylinder, elliptic cylinder or truncated cone (flat faces normal to z)",
        [_POSE, ("size", "vec3"), ("bottom_scale", "number"), ("top_scale", "number"), _COLOR],
    ),
    "lines": (
        "foxglove.LinePrimitive",
        "Points connected by lines",
        [("type", "linetype"), _POSE, ("thickness", "number"), ("scale_invariant", "bool"),
         ("points", "points"), _COLOR, ("colors", "colors"), ("indices", "indices")],
    ),
    "triangles": (
        "foxglove.TriangleListPrimitive",
        "A set of triangles (vertex triples, or indexed)",
        [_POSE, ("points", "points"), _COLOR, ("colors", "colors"), ("indices", "indices")],
    ),
    "texts": (
        "foxglove.TextPrimitive",
        "A text label",
        [_POSE, ("billboard", "bool"), ("font_size", "number"), ("scale_invariant", "bool"), _COLOR,
         ("text", "string")],
    ),
    "models": (
        "foxglove.ModelPrimitive",
        "A 3D model file from a URL or embedded data",
        [_POSE, ("scale", "vec3"), _COLOR, ("override_color", "bool"), ("url", "string"),
         ("media_type", "string"), ("data", "bytes")],
    ),
}

_LINE_TYPES = [
    ("LINE_STRIP", 0, "Connected segments 0-1, 1-2, ..., (n-1)-n"),
    ("LINE_LOOP", 1, "Closed polygon 0-1, ..., (n-1)-n, n-0"),
    ("LINE_LIST", 2, "Separate segments 0-1, 2-3, ..."),
]
_DELETION_TYPES = [
    ("MATCHING_ID", 0, "Delete the entity on the same topic with the given `id`"),
    ("ALL", 1, "Delete all entities on the same topic"),
]


def _field_schema(name: str, kind: str) -> dict:
    if kind == "number":
        return _num(name.replace("_", " "))
    if kind == "bool":
        return {"type": "boolean", "description": name.replace("_", " ")}
    if kind == "string":
        return {"type": "string", "description": name.replace("_", " ")}
    if kind == "bytes":
        return {"type": "string", "contentEncoding": "base64", "description": "Embedded data"}
    if kind == "vec3":
        return _vector3(name.replace("_", " "))
    if kind == "pose":
        return _pose("Pose of the primitive in the entity's frame")
    if kind == "color":
        return _color("Solid color")
    if kind == "colors":
        return _array(_color("A color in RGBA format"), "Per-point colors (empty or same length as `points`)")
    if kind == "points":
        return _array(_point3(), "Points")
    if kind == "indices":
        return _indices()
    if kind == "linetype":
        return _enum("foxglove.LineType", "Drawing primitive to use for lines", _LINE_TYPES)
    raise AssertionError(kind)


def _build_scene_update_schema() -> dict:
    deletion = _obj(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        {
            "timestamp": _time_schema("Only matching entities earlier than this are deleted"),
            "type": _enum("foxglove.SceneEntityDeletionType", "Type of deletion action to perform", _DELETION_TYPES),
            "id": {"type": "string", "description": "Identifier which must match if `type` is MATCHING_ID"},
        },
    )
    kv = _obj(
        "foxglove.KeyValuePair",
        "A key with its associated value",
        {"key": {"type": "string", "description": "Key"}, "value": {"type": "string", "description": "Value"}},
    )
    props: dict[str, Any] = {
        "timestamp": _time_schema("Timestamp of the entity"),
        "frame_id": {"type": "string", "description": "Frame of reference"},
        "id": {"type": "string", "description": "Entity identifier; replaces a prior entity with the same id"},
        "lifetime": _duration_schema("Time after `timestamp` when the entity is removed; zero means never"),
        "frame_locked": {"type": "boolean", "description": "Follow `frame_id` as it moves (true) or stay fixed"},
        "metadata": _array(kv, "User metadata of the entity (unique keys)"),
    }
    for arr, (title, desc, fields) in _PRIMITIVES.items():
        item = _obj(title, desc, {f: _field_schema(f, k) for f, k in fields})
        props[arr] = _array(item, f"{title.split('.')[1]}s")
    ent = _obj(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene, made of primitives sharing one frame of reference",
        props,
    )
    schema = _obj(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        {"deletions": _array(deletion, "Scene entities to delete"),
         "entities": _array(ent, "Scene entities to add or replace")},
    )
    return {"$comment": "After github.com/foxglove/foxglove-sdk schemas/jsonschema/SceneUpdate.json", **schema}


FRAME_TRANSFORMS_SCHEMA: dict = _build_frame_transforms_schema()
SCENE_UPDATE_SCHEMA: dict = _build_scene_update_schema()


def timeseries_schema(topic: str, fields: Sequence[str]) -> dict:
    """The JSON schema of a :meth:`RunLog.timeseries` channel with these fields."""
    props: dict[str, Any] = {"timestamp": _time_schema("Simulated time of the sample")}
    for f in fields:
        props[f] = {"type": "number", "description": f"{f} (SI units); null marks a non-finite value (NaN/inf)"}
    return {
        "title": "tankmj.Timeseries",
        "description": f"Scalar signals of {topic}, one message per logged step",
        "type": "object",
        "properties": props,
        "required": list(props),
    }


# --------------------------------------------------------------------------
# input normalisation
# --------------------------------------------------------------------------


class _NonFinite(Exception):
    """Internal: a frames/scene message holds NaN/inf at ``field``."""

    def __init__(self, field: str):
        self.field = field


_FLOAT_ONLY = {float}
# exact types converted with float() without further checks
_PLAIN_NUMBERS = {float, int, bool, np.float64, np.float32, np.float16, np.int64, np.int32, np.int16, np.int8,
                  np.uint64, np.uint32, np.uint16, np.uint8, np.bool_}


def _is_real(v: Any) -> bool:
    return isinstance(v, (numbers.Real, np.bool_)) and not isinstance(v, (str, bytes))


def _real(v: Any, field: str) -> float:
    """A finite float, or _NonFinite; TankmjError for a non-number."""
    if type(v) is not float and type(v) is not int:
        if not _is_real(v):
            raise TankmjError(field, f"must be a real number, got {type(v).__name__} {v!r:.60}")
        v = float(v)
    if not math.isfinite(v):
        raise _NonFinite(field)
    return v


def _t_ns(t: Any, field: str = "t") -> int:
    """Simulated time [s] -> integer nanoseconds (>= 0)."""
    if type(t) is not float:
        if not _is_real(t) or isinstance(t, (bool, np.bool_)):
            raise TankmjError(field, f"time must be a real number of seconds, got {type(t).__name__} {t!r:.60}")
        t = float(t)
    if not (t >= 0.0 and t < 1.8e10):  # also false for NaN; MCAP times are uint64 ns
        raise TankmjError(field, f"time must be finite and >= 0 s (MCAP log time is unsigned), got {t!r}")
    return round(t * 1e9)


def _time_obj(t_ns: int) -> dict:
    s, ns = divmod(t_ns, 1_000_000_000)
    return {"sec": s, "nsec": ns}


def _time_value(v: Any, field: str) -> dict:
    if isinstance(v, Mapping):
        return _time_obj(_t_ns(v.get("sec", 0), field) + int(_real(v.get("nsec", 0), field)))
    return _time_obj(_t_ns(v, field))


def _duration_value(v: Any, field: str) -> dict:
    if isinstance(v, Mapping):
        _check_keys(v, {"sec", "nsec"}, field)
        return {"sec": int(_real(v.get("sec", 0), field)), "nsec": int(_real(v.get("nsec", 0), field))}
    d = round(_real(v, field) * 1e9)
    s, ns = divmod(d, 1_000_000_000)
    return {"sec": s, "nsec": ns}


def _check_keys(d: Mapping, allowed: set[str] | Sequence[str], field: str) -> None:
    if len(d) <= len(allowed) and all(k in allowed for k in d):
        return
    extra = [k for k in d if k not in allowed]
    if extra:
        raise TankmjError(f"{field}.{extra[0]}", f"unknown key; allowed: {', '.join(sorted(allowed))}")


def _xyz(v: Any, field: str, names: str = "xyz") -> dict:
    tv = type(v)
    if (tv is list or tv is tuple) and len(v) == len(names):
        return {k: _real(x, f"{field}.{k}") for k, x in zip(names, v)}
    if tv is dict or isinstance(v, Mapping):
        _check_keys(v, set(names), field)
        missing = [k for k in names if k not in v]
        if missing:
            raise TankmjError(f"{field}.{missing[0]}", f"required (keys {', '.join(names)})")
        return {k: _real(v[k], f"{field}.{k}") for k in names}
    if isinstance(v, (str, bytes)) or not isinstance(v, (Sequence, np.ndarray)) or len(v) != len(names):
        raise TankmjError(field, f"must be a dict with keys {', '.join(names)} or a sequence of {len(names)} numbers")
    return {k: _real(x, f"{field}.{k}") for k, x in zip(names, v)}


def _quat(v: Any, field: str) -> dict:
    if type(v) is not dict and not isinstance(v, Mapping):
        raise TankmjError(
            field,
            "a quaternion must be a dict {x, y, z, w} (a bare sequence is ambiguous: MuJoCo orders w, x, y, z); "
            "use pose(quat_wxyz=...) / transform(..., quat_wxyz=...)",
        )
    return _xyz(v, field, "xyzw")


def _color_value(v: Any, field: str) -> dict:
    if isinstance(v, Mapping):
        v = {"a": 1.0, **v}
        return _xyz(v, field, "rgba")
    if isinstance(v, (Sequence, np.ndarray)) and not isinstance(v, (str, bytes)) and len(v) == 3:
        v = [*v, 1.0]
    return _xyz(v, field, "rgba")


def _pose_value(v: Any, field: str) -> dict:
    if not isinstance(v, Mapping):
        raise TankmjError(field, "must be a dict {position, orientation}; see pose()")
    _check_keys(v, {"position", "orientation"}, field)
    return {
        "position": _xyz(v.get("position", (0.0, 0.0, 0.0)), f"{field}.position"),
        "orientation": _quat(v.get("orientation", {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}), f"{field}.orientation"),
    }


def _points_value(v: Any, field: str) -> list[dict]:
    if isinstance(v, np.ndarray) or (isinstance(v, Sequence) and v and not isinstance(v[0], Mapping)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError) as e:
            raise TankmjError(field, f"must be an (n, 3) array of numbers ({e})") from None
        if a.size == 0:
            return []
        if a.ndim != 2 or a.shape[1] != 3:
            raise TankmjError(field, f"must be an (n, 3) array of points, got shape {a.shape}")
        if not np.isfinite(a).all():
            raise _NonFinite(field)
        return [{"x": x, "y": y, "z": z} for x, y, z in a.tolist()]
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
        raise TankmjError(field, "must be an (n, 3) array or a list of {x, y, z}")
    return [_xyz(p, f"{field}[{i}]") for i, p in enumerate(v)]


def _colors_value(v: Any, field: str) -> list[dict]:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
        raise TankmjError(field, "must be a list of colors")
    return [_color_value(c, f"{field}[{i}]") for i, c in enumerate(v)]


def _indices_value(v: Any, field: str) -> list[int]:
    a = np.asarray(v)
    if a.size == 0:
        return []
    if not np.issubdtype(a.dtype, np.integer) or (a < 0).any():
        raise TankmjError(field, "must be non-negative integers")
    return a.ravel().tolist()


def _bool_value(v: Any, field: str) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise TankmjError(field, f"must be true or false, got {v!r:.60}")
    return bool(v)


def _string_value(v: Any, field: str) -> str:
    if type(v) is not str and not isinstance(v, str):
        raise TankmjError(field, f"must be a string, got {type(v).__name__}")
    return v


def _enum_value(v: Any, field: str, table: list[tuple[str, int, str]], prefix: str) -> int:
    if isinstance(v, str):
        for name, c, _ in table:
            if v.upper() in (name, name.removeprefix(prefix)):
                return c
    elif isinstance(v, numbers.Integral) and not isinstance(v, bool):
        if any(int(v) == c for _, c, _ in table):
            return int(v)
    names = ", ".join(f"{c} ({n.removeprefix(prefix).lower()})" for n, c, _ in table)
    raise TankmjError(field, f"must be one of {names}, got {v!r}")


def _bytes_value(v: Any, field: str) -> str:
    if isinstance(v, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(v)).decode("ascii")
    return _string_value(v, field)  # already base64


_NORMALISE = {
    "number": _real,
    "bool": _bool_value,
    "string": _string_value,
    "bytes": _bytes_value,
    "vec3": _xyz,
    "pose": _pose_value,
    "color": _color_value,
    "colors": _colors_value,
    "points": _points_value,
    "indices": _indices_value,
    "linetype": lambda v, f: _enum_value(v, f, _LINE_TYPES, "LINE_"),
}

_IDENTITY_POSE = {"position": (0.0, 0.0, 0.0), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
_GREY = (0.6, 0.6, 0.6, 1.0)
# defaults per field name; fields without a default are required from the caller
_DEFAULTS: dict[str, Any] = {
    "pose": _IDENTITY_POSE,
    "color": _GREY,
    "colors": (),
    "indices": (),
    "type": 0,
    "thickness": 0.02,
    "scale_invariant": False,
    "bottom_scale": 1.0,
    "top_scale": 1.0,
    "billboard": True,
    "font_size": 0.3,
    "override_color": False,
    "url": "",
    "media_type": "",
    "data": "",
    "scale": (1.0, 1.0, 1.0),
}


def _primitive(p: Any, arr: str, field: str) -> dict:
    title, _, fields = _PRIMITIVES[arr]
    if not isinstance(p, Mapping):
        raise TankmjError(field, f"a {title} must be a dict")
    _check_keys(p, [f for f, _ in fields], field)
    out = {}
    for f, kind in fields:
        if f in p:
            v = p[f]
        elif f in _DEFAULTS:
            v = _DEFAULTS[f]
        else:
            raise TankmjError(f"{field}.{f}", f"required for a {title}")
        out[f] = _NORMALISE[kind](v, f"{field}.{f}")
    return out


_ENTITY_KEYS = {"timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", *_PRIMITIVES}


def _entity_value(e: Any, t_ns: int, field: str) -> dict:
    if not isinstance(e, Mapping):
        raise TankmjError(field, "an entity must be a dict; see entity()")
    _check_keys(e, _ENTITY_KEYS, field)
    for k in ("id", "frame_id"):
        if k not in e:
            raise TankmjError(f"{field}.{k}", "required for a foxglove.SceneEntity")
    md = e.get("metadata", ())
    if isinstance(md, Mapping):
        md = [{"key": str(k), "value": _meta_str(v)} for k, v in md.items()]
    else:
        md = [{"key": _string_value(kv["key"], f"{field}.metadata.key"),
               "value": _string_value(kv["value"], f"{field}.metadata.value")} for kv in md]
    out = {
        "timestamp": _time_value(e["timestamp"], f"{field}.timestamp") if "timestamp" in e else _time_obj(t_ns),
        "frame_id": _string_value(e["frame_id"], f"{field}.frame_id"),
        "id": _string_value(e["id"], f"{field}.id"),
        "lifetime": _duration_value(e.get("lifetime", 0.0), f"{field}.lifetime"),
        "frame_locked": _bool_value(e.get("frame_locked", True), f"{field}.frame_locked"),
        "metadata": md,
    }
    for arr in _PRIMITIVES:
        prims = e.get(arr, ())
        if isinstance(prims, Mapping) or isinstance(prims, (str, bytes)) or not isinstance(prims, Sequence):
            raise TankmjError(f"{field}.{arr}", "must be a list of primitives")
        out[arr] = [_primitive(p, arr, f"{field}.{arr}[{i}]") for i, p in enumerate(prims)]
    return out


def _deletion_value(d: Any, t_ns: int, field: str) -> dict:
    if not isinstance(d, Mapping):
        raise TankmjError(field, "a deletion must be a dict {type, id}")
    _check_keys(d, {"timestamp", "type", "id"}, field)
    return {
        "timestamp": _time_value(d["timestamp"], f"{field}.timestamp") if "timestamp" in d else _time_obj(t_ns),
        "type": _enum_value(d.get("type", 0), f"{field}.type", _DELETION_TYPES, ""),
        "id": _string_value(d.get("id", ""), f"{field}.id"),
    }


_TRANSFORM_KEYS = frozenset({"timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"})


def _transform_value(tf: Any, t_ns: int, field: str) -> dict:
    if type(tf) is not dict and not isinstance(tf, Mapping):
        raise TankmjError(field, "a transform must be a dict; see transform()")
    _check_keys(tf, _TRANSFORM_KEYS, field)
    for k in ("parent_frame_id", "child_frame_id"):
        if k not in tf:
            raise TankmjError(f"{field}.{k}", "required for a foxglove.FrameTransform")
    return {
        "timestamp": _time_value(tf["timestamp"], f"{field}.timestamp") if "timestamp" in tf else _time_obj(t_ns),
        "parent_frame_id": _string_value(tf["parent_frame_id"], f"{field}.parent_frame_id"),
        "child_frame_id": _string_value(tf["child_frame_id"], f"{field}.child_frame_id"),
        "translation": _xyz(tf.get("translation", (0.0, 0.0, 0.0)), f"{field}.translation"),
        "rotation": _quat(tf.get("rotation", _IDENTITY_POSE["orientation"]), f"{field}.rotation"),
    }


def _meta_str(v: Any) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (Mapping, list, tuple)):
        return json.dumps(v, default=str, sort_keys=isinstance(v, Mapping))
    if isinstance(v, np.ndarray):
        return json.dumps(v.tolist())
    return str(v)


# --------------------------------------------------------------------------
# public helpers to build messages
# --------------------------------------------------------------------------


def _quat_from_wxyz(q: Any, field: str) -> dict:
    if isinstance(q, (str, bytes)) or not isinstance(q, (Sequence, np.ndarray)) or len(q) != 4:
        raise TankmjError(field, "must be 4 numbers (w, x, y, z), MuJoCo's order")
    w, x, y, z = (float(c) for c in q)
    return {"x": x, "y": y, "z": z, "w": w}


def pose(position: Sequence[float] = (0.0, 0.0, 0.0), quat_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> dict:
    """A ``foxglove.Pose`` dict; ``quat_wxyz`` in MuJoCo's order (w, x, y, z)."""
    return {"position": _xyz(position, "pose.position"), "orientation": _quat_from_wxyz(quat_wxyz, "pose.quat_wxyz")}


def transform(
    parent_frame_id: str,
    child_frame_id: str,
    translation: Sequence[float] = (0.0, 0.0, 0.0),
    quat_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
) -> dict:
    """A ``foxglove.FrameTransform`` dict for :meth:`RunLog.frames` (timestamp filled in there).

    ``translation`` [m] and ``quat_wxyz`` (MuJoCo order w, x, y, z) place the
    child frame in the parent frame (e.g. ``data.xpos[b]``, ``data.xquat[b]``
    with parent ``"world"``).
    """
    t = translation.tolist() if isinstance(translation, np.ndarray) else list(translation)
    return {
        "parent_frame_id": parent_frame_id,
        "child_frame_id": child_frame_id,
        "translation": t,
        "rotation": _quat_from_wxyz(quat_wxyz, "transform.quat_wxyz"),
    }


def entity(id: str, frame_id: str, **fields: Any) -> dict:
    """A ``foxglove.SceneEntity`` dict: ``entity("tank", "trailer", triangles=[...], cubes=[...])``.

    Accepted keywords: lifetime [s], frame_locked (default True), metadata
    (dict), arrows, cubes, spheres, cylinders, lines, triangles, texts, models
    (lists of primitive dicts; missing primitive fields get defaults: identity
    pose, grey colour, ...).
    """
    e = {"id": id, "frame_id": frame_id, **fields}
    _check_keys(e, _ENTITY_KEYS, f"entity[{id}]")
    return e


def mesh_triangles(
    vertices: Any,
    faces: Any,
    color: Any = _GREY,
    frame_pose: dict | None = None,
) -> dict:
    """A ``foxglove.TriangleListPrimitive`` of an indexed mesh (e.g. a trimesh tank).

    ``vertices`` (n, 3) [m] and ``faces`` (m, 3) vertex indices become
    ``points`` and ``indices``; ``frame_pose`` (see :func:`pose`) places the
    mesh in the entity's frame (identity by default).
    """
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise TankmjError("faces", f"must be an (m, 3) array of vertex indices, got shape {f.shape}")
    v = np.asarray(vertices, dtype=float)
    if f.size and (f.max() >= len(v)):
        raise TankmjError("faces", f"index {int(f.max())} out of range for {len(v)} vertices")
    return {"pose": frame_pose or _IDENTITY_POSE, "points": v, "color": color, "indices": f.astype(np.int64)}


# --------------------------------------------------------------------------
# writer
# --------------------------------------------------------------------------


class _Channel:
    __slots__ = ("id", "seq", "keys", "template", "null_template", "kind")

    def __init__(self, cid: int, kind: str, keys: tuple[str, ...] = (), template: str = "", null_template: str = ""):
        self.id = cid
        self.seq = 0
        self.kind = kind
        self.keys = keys
        self.template = template
        self.null_template = null_template


def _version(dist: str) -> str:
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:  # pragma: no cover - not installed as a distribution
        return "unknown"


class RunLog:
    """Write one run to an MCAP file, atomically; see the module docstring.

    Parameters
    ----------
    path:
        Destination ``.mcap`` file.  Its folder must exist and be writable.
    metadata:
        Written as the metadata record ``"tankmj"``; values become strings.
        ``tankmj_version`` and ``mcap_version`` are added unless given.
    chunk_size:
        Uncompressed chunk size in bytes (messages are buffered up to this).
    compression:
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        metadata: Mapping[str, Any],
        chunk_size: int = 1024 * 1024,
        compression: str = "zstd",
    ):
        self.path = Path(path)
        if not isinstance(metadata, Mapping):
            raise TankmjError("metadata", f"must be a dict of key -> value, got {type(metadata).__name__}")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise TankmjError("compression", f"must be one of {', '.join(comp)}, got {compression!r}")
        if self.path.is_dir():
            raise TankmjError(str(self.path), "is a folder; give a file path for the log")
        folder = self.path.parent
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=folder)
        except OSError as e:
            raise TankmjError(str(self.path), f"cannot create the log in folder {str(folder)!r}: {e.strerror or e}") from None
        self._tmp = Path(tmp)
        self._file = os.fdopen(fd, "wb", buffering=1 << 20)
        self._closed = False
        #: per timeseries topic: {field: number of non-finite values written as null}
        self.nonfinite: dict[str, dict[str, int]] = {}
        #: per frames/scene topic: number of messages dropped for holding NaN/inf
        self.dropped: dict[str, int] = {}
        self.message_count = 0
        #: extra fields for the run_status record (e.g. how the simulation ended), written at close
        self.extra_status: dict[str, Any] = {}
        self._channels: dict[str, _Channel] = {}
        try:
            umask = os.umask(0o022)
            os.umask(umask)
            os.chmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; give the log the usual permissions
            self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp[compression])
            self._writer.start(profile="", library=f"tankmj {_version('tankmj')}; mcap-python {_version('mcap')}")
            md = {str(k): _meta_str(v) for k, v in metadata.items()}
            md.setdefault("tankmj_version", _version("tankmj"))
            md.setdefault("mcap_version", _version("mcap"))
            self._writer.add_metadata(METADATA_NAME, md)
        except BaseException:
            self._abort()
            raise

    # -- context manager -------------------------------------------------
    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close(exc)
        return False

    @property
    def closed(self) -> bool:
        return self._closed

    # -- channels --------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise TankmjError(str(self.path), "the log is closed")

    def _register(self, topic: str, kind: str, schema_name: str, schema: dict, **kw) -> _Channel:
        sid = self._writer.register_schema(
            schema_name, SCHEMA_ENCODING, json.dumps(schema, separators=(",", ":")).encode()
        )
        cid = self._writer.register_channel(topic, MESSAGE_ENCODING, sid, {_KIND_KEY: kind})
        ch = _Channel(cid, kind, **kw)
        self._channels[topic] = ch
        return ch

    def _add(self, ch: _Channel, t_ns: int, data: bytes) -> None:
        self._writer.add_message(ch.id, t_ns, data, t_ns, ch.seq)
        ch.seq += 1
        self.message_count += 1

    def timeseries(self, topic: str, t: float, values: Mapping[str, Any]) -> None:
        """Log scalar signals ``values`` (field -> number) on ``topic`` at simulated time ``t`` [s]."""
        self._check_open()
        t_ns = _t_ns(t)
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._new_timeseries(topic, values)
        elif ch.kind != "timeseries":
            raise TankmjError("topic", f"{topic!r} is already a {ch.kind} channel")
        keys = ch.keys
        try:
            if len(values) != len(keys):
                raise KeyError
            vals = [values[k] for k in keys]
        except (KeyError, TypeError):
            self._fields_changed(topic, keys, values)
        types = set(map(type, vals))
        if types != _FLOAT_ONLY:
            if types <= _PLAIN_NUMBERS:
                vals = list(map(float, vals))
            else:
                vals = [self._number(topic, k, v) for k, v in zip(keys, vals)]
        s, ns = divmod(t_ns, 1_000_000_000)
        if math.isfinite(sum(vals)):
            text = ch.template % (s, ns, *vals)
        else:  # some NaN/inf: slow path writes them as null
            text = ch.null_template % (s, ns, *self._nulls(topic, keys, vals))
        self._add(ch, t_ns, text.encode())

    def row_writer(self, topic: str, keys: Sequence[str], digits: int = 10):
        """A fast writer for a timeseries topic with fixed fields: ``write(t, values)`` with ``values`` a
        sequence of floats in the order of ``keys`` (no dict per message). ``digits`` significant digits
        (17 round-trips a double; 10 is ~1e-10 relative and formats twice as fast). Non-finite values go
        through :meth:`timeseries`'s null path."""
        keys = tuple(keys)
        ch = self._new_timeseries(topic, {k: 0.0 for k in keys})
        names = [json.dumps(k).replace("%", "%%") for k in keys]
        fast = '{"timestamp":{"sec":%d,"nsec":%d}' + "".join(f",{n}:%.{int(digits)}g" for n in names) + "}"
        add, isfinite, fsum = self._add, math.isfinite, math.fsum

        def write(t: float, values) -> None:
            if self._closed:
                self._check_open()
            t_ns = round(t * 1e9)
            s, ns = divmod(t_ns, 1_000_000_000)
            if isfinite(fsum(values)):
                add(ch, t_ns, (fast % (s, ns, *values)).encode())
            else:
                self.timeseries(topic, t, dict(zip(keys, map(float, values))))

        return write

    def frames_writer(self, pairs: Sequence[tuple[str, str]], topic: str = "/tf", digits: int = 10):
        """A fast writer of ``foxglove.FrameTransforms`` for fixed (parent, child) frame pairs:
        ``write(t, values)`` with 7 floats per pair (translation x, y, z; quaternion w, x, y, z, MuJoCo
        order). A message holding NaN/inf is dropped (counted in ``dropped``), as :meth:`frames` does."""
        ch = self._foxglove(topic, "foxglove.FrameTransforms", FRAME_TRANSFORMS_SCHEMA)
        g = f"%.{int(digits)}g"
        parts = []
        for parent, child in pairs:
            parts.append('{"timestamp":{"sec":%%d,"nsec":%%d},"parent_frame_id":%s,"child_frame_id":%s,'
                         % (json.dumps(_string_value(parent, f"{topic}.parent")).replace("%", "%%"),
                            json.dumps(_string_value(child, f"{topic}.child")).replace("%", "%%"))
                         + f'"translation":{{"x":{g},"y":{g},"z":{g}}},"rotation":{{"x":{g},"y":{g},"z":{g},"w":{g}}}}}')
        template = '{"transforms":[' + ",".join(parts) + "]}"
        n = len(pairs)
        add, isfinite, fsum = self._add, math.isfinite, math.fsum

        def write(t: float, values) -> bool:
            if self._closed:
                self._check_open()
            if len(values) != 7 * n:
                raise TankmjError(f"{topic}.values", f"needs 7 numbers per frame pair ({7 * n}), got {len(values)}")
            if not isfinite(fsum(values)):
                self._drop(topic, "a translation or rotation")
                return False
            t_ns = round(t * 1e9)
            s, ns = divmod(t_ns, 1_000_000_000)
            args = []
            for k in range(n):
                x, y, z, qw, qx, qy, qz = values[7 * k:7 * k + 7]
                args += (s, ns, x, y, z, qx, qy, qz, qw)
            add(ch, t_ns, (template % tuple(args)).encode())
            return True

        return write

    def _new_timeseries(self, topic: str, values: Mapping[str, Any]) -> _Channel:
        if not isinstance(topic, str) or not topic:
            raise TankmjError("topic", f"must be a non-empty string, got {topic!r}")
        if not isinstance(values, Mapping) or not values:
            raise TankmjError(f"{topic}.values", "must be a non-empty dict of field -> number")
        keys = tuple(values)
        for k in keys:
            if not isinstance(k, str) or not k:
                raise TankmjError(f"{topic}.{k!r}", "field names must be non-empty strings")
            if k == "timestamp":
                raise TankmjError(f"{topic}.timestamp", "is reserved for the message time")
        for k in keys:  # type check before anything is registered
            if not _is_real(values[k]):
                self._number(topic, k, values[k])
        # %.17g round-trips every double exactly and formats ~40 % faster than repr;
        # the null template takes preformatted strings ("null" for NaN/inf)
        names = [json.dumps(k).replace("%", "%%") for k in keys]
        head = '{"timestamp":{"sec":%d,"nsec":%d}'
        template = head + "".join(f",{n}:%.17g" for n in names) + "}"
        null_template = head + "".join(f",{n}:%s" for n in names) + "}"
        return self._register(topic, "timeseries", "tankmj.Timeseries", timeseries_schema(topic, keys),
                              keys=keys, template=template, null_template=null_template)

    @staticmethod
    def _number(topic: str, key: str, v: Any) -> float:
        if not _is_real(v):
            raise TankmjError(f"{topic}.{key}", f"must be a real number, got {type(v).__name__} {v!r:.60}")
        return float(v)

    @staticmethod
    def _fields_changed(topic: str, keys: tuple[str, ...], values: Any) -> None:
        if not isinstance(values, Mapping):
            raise TankmjError(f"{topic}.values", f"must be a dict of field -> number, got {type(values).__name__}")
        missing = [k for k in keys if k not in values]
        extra = [k for k in values if k not in keys]
        raise TankmjError(
            f"{topic}.values",
            f"fields must stay those of the first message; missing {missing}, unexpected {extra}",
        )

    def _nulls(self, topic: str, keys: tuple[str, ...], vals: list[float]) -> list:
        counts = self.nonfinite.setdefault(topic, {})
        out = []
        for k, v in zip(keys, vals):
            if math.isfinite(v):
                out.append("%.17g" % v)
                continue
            out.append("null")
            if k not in counts:
                counts[k] = 0
                warnings.warn(f"tankmj log {self.path.name}: {topic}.{k} = {v} written as null "
                              "(further ones counted in run_status)", RuntimeWarning, stacklevel=3)
            counts[k] += 1
        return out

    def _foxglove(self, topic: str, name: str, schema: dict) -> _Channel:
        ch = self._channels.get(topic)
        if ch is None:
            if not isinstance(topic, str) or not topic:
                raise TankmjError("topic", f"must be a non-empty string, got {topic!r}")
            ch = self._register(topic, name, name, schema)
        elif ch.kind != name:
            raise TankmjError("topic", f"{topic!r} is already a {ch.kind} channel")
        return ch

    def _drop(self, topic: str, field: str) -> None:
        if topic not in self.dropped:
            self.dropped[topic] = 0
            warnings.warn(f"tankmj log {self.path.name}: {topic} message dropped, {field} is not finite "
                          "(further ones counted in run_status)", RuntimeWarning, stacklevel=3)
        self.dropped[topic] += 1

    def frames(self, t: float, transforms: Sequence[Mapping[str, Any]], topic: str = "/tf") -> bool:
        """Log a ``foxglove.FrameTransforms`` message (see :func:`transform`).

        Returns False if the message was dropped for holding NaN/inf.
        """
        self._check_open()
        t_ns = _t_ns(t)
        if isinstance(transforms, Mapping) or not isinstance(transforms, Sequence):
            raise TankmjError(f"{topic}.transforms", "must be a list of transforms")
        try:
            msg = {"transforms": [_transform_value(tf, t_ns, f"{topic}.transforms[{i}]")
                                  for i, tf in enumerate(transforms)]}
        except _NonFinite as e:
            self._drop(topic, e.field)
            return False
        ch = self._foxglove(topic, "foxglove.FrameTransforms", FRAME_TRANSFORMS_SCHEMA)
        self._add(ch, t_ns, json.dumps(msg, separators=(",", ":")).encode())
        return True

    def scene(
        self,
        t: float,
        entities: Sequence[Mapping[str, Any]],
        deletions: Sequence[Mapping[str, Any]] = (),
        topic: str = "/scene",
    ) -> bool:
        """Log a ``foxglove.SceneUpdate`` message (see :func:`entity`, :func:`mesh_triangles`).

        ``deletions``: dicts ``{"type": "matching_id" | "all" | 0 | 1, "id": str}``.
        Returns False if the message was dropped for holding NaN/inf.
        """
        self._check_open()
        t_ns = _t_ns(t)
        for name, seq in (("entities", entities), ("deletions", deletions)):
            if isinstance(seq, Mapping) or not isinstance(seq, Sequence):
                raise TankmjError(f"{topic}.{name}", "must be a list")
        try:
            msg = {
                "deletions": [_deletion_value(d, t_ns, f"{topic}.deletions[{i}]") for i, d in enumerate(deletions)],
                "entities": [_entity_value(e, t_ns, f"{topic}.entities[{i}]") for i, e in enumerate(entities)],
            }
        except _NonFinite as e:
            self._drop(topic, e.field)
            return False
        ch = self._foxglove(topic, "foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA)
        self._add(ch, t_ns, json.dumps(msg, separators=(",", ":")).encode())
        return True

    # -- closing ---------------------------------------------------------
    def _abort(self) -> None:
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass
        try:
            self._tmp.unlink()
        except OSError:
            pass

    def close(self, exc: BaseException | None = None) -> None:
        """Finalise the file and rename it onto ``path``.

        ``exc``: the exception that ended the run, if any; it is recorded in
        ``run_status`` (status ``failed``, or ``interrupted`` for
        KeyboardInterrupt / SystemExit).  Closing twice is a no-op.
        """
        if self._closed:
            return
        status = {"status": "ok", "messages": str(self.message_count)}
        status.update({str(k): _meta_str(v) for k, v in self.extra_status.items() if k not in status})
        if exc is not None:
            status["status"] = "failed" if isinstance(exc, Exception) else "interrupted"
            status["exception"] = f"{type(exc).__name__}: {exc}"
            status["traceback"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        if self.nonfinite:
            status["nonfinite_as_null"] = json.dumps(self.nonfinite, sort_keys=True)
        if self.dropped:
            status["dropped_nonfinite_messages"] = json.dumps(self.dropped, sort_keys=True)
        try:
            self._writer.add_metadata(RUN_STATUS_NAME, status)
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
        except BaseException as e:
            self._abort()
            if isinstance(e, OSError):
                raise TankmjError(str(self.path), f"could not finish the log: {e}") from e
            raise
        self._closed = True
        try:
            os.replace(self._tmp, self.path)
        except OSError as e:
            # keep the finished temporary file: it holds the whole run
            raise TankmjError(str(self.path), f"could not rename the finished log {str(self._tmp)!r}: {e}") from e
        try:  # make the rename durable
            dfd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
        except OSError:  # pragma: no cover - platforms without directory fsync
            pass


# --------------------------------------------------------------------------
# reader
# --------------------------------------------------------------------------


def _fail(path: Path, e: BaseException) -> TankmjError:
    return TankmjError(str(path), f"not a readable MCAP log ({type(e).__name__}: {e})")


def _open(path: str | os.PathLike):
    p = Path(path)
    if not p.is_file():
        raise TankmjError(str(p), "no such log file" if not p.exists() else "is not a file")
    try:
        return p, open(p, "rb")
    except OSError as e:
        raise TankmjError(str(p), f"cannot open: {e.strerror or e}") from None


def _iter(path: str | os.PathLike, topics: list[str] | None = None):
    """Yield (schema, channel, message) in log-time order; TankmjError for a bad file."""
    p, f = _open(path)
    with f:
        try:
            reader = make_reader(f)
            for item in reader.iter_messages(topics=topics, log_time_order=True):
                yield item
        except TankmjError:
            raise
        except Exception as e:
            raise _fail(p, e) from None


def _decode(p: Path, channel, data: bytes) -> dict:
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError) as e:
        raise TankmjError(str(p), f"message on {channel.topic} is not JSON ({e})") from None


def read_run(path: str | os.PathLike, topics: Sequence[str] | None = None) -> dict[str, list[tuple[float, dict]]]:
    """All messages: ``{topic: [(t [s], message dict), ...]}`` in time order.

    ``t`` is the message log time (ns) in seconds.  In timeseries messages the
    signal fields are floats (null -> NaN); other messages are the JSON as written.
    """
    p = Path(path)
    out: dict[str, list[tuple[float, dict]]] = {}
    nan = float("nan")
    for _, channel, message in _iter(p, list(topics) if topics is not None else None):
        m = _decode(p, channel, message.data)
        if channel.metadata.get(_KIND_KEY) == "timeseries":
            m = {k: (v if k == "timestamp" else nan if v is None else float(v)) for k, v in m.items()}
        out.setdefault(channel.topic, []).append((message.log_time / 1e9, m))
    return out


def read_timeseries(path: str | os.PathLike, topic: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One timeseries channel: ``(t [s], {field: values})`` as float arrays (null -> NaN)."""
    p = Path(path)
    fields: list[str] | None = None
    ts: list[int] = []
    rows: list[list] = []
    for schema, channel, message in _iter(p, [topic]):
        if fields is None:
            if channel.metadata.get(_KIND_KEY) != "timeseries":
                raise TankmjError("topic", f"{topic!r} in {str(p)!r} is not a timeseries channel")
            fields = [k for k in json.loads(schema.data)["properties"] if k != "timestamp"]
        m = _decode(p, channel, message.data)
        ts.append(message.log_time)
        rows.append([m.get(k) for k in fields])
    if fields is None:
        known = sorted({c.topic for _, c, _ in _iter(p)})
        raise TankmjError("topic", f"{topic!r} is not in {str(p)!r}; topics: {', '.join(known)}")
    arr = np.array(rows, dtype=float).reshape(len(rows), len(fields))
    t = np.array(ts, dtype=np.int64) / 1e9
    return t, {k: arr[:, i] for i, k in enumerate(fields)}


def read_metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """All metadata records by name, e.g. ``{"tankmj": {...}, "run_status": {"status": "ok", ...}}``."""
    p, f = _open(path)
    out: dict[str, dict[str, str]] = {}
    with f:
        try:
            reader = make_reader(f)
            for rec in reader.iter_metadata():
                out[rec.name] = dict(rec.metadata)
        except Exception as e:
            raise _fail(p, e) from None
    return out
