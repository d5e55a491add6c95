"""The schemas of the log's channels.

Foxglove's well-known types (``foxglove.FrameTransforms``, ``foxglove.SceneUpdate``) are Foxglove's
own published protobuf schemas (the ``foxglove-schemas-protobuf`` package, generated from
github.com/foxglove/foxglove-sdk); a channel of one carries ``message_encoding="protobuf"`` and the
schema as a serialized ``FileDescriptorSet`` (built by ``mcap-protobuf-support``), as the Foxglove
SDK writes them. The plot channels (/vehicle, /wheels, /liquid, /tyres) stay JSON with a generated
JSON schema (``tankmj.Timeseries``): it measured cheapest to write (benchmarks/step_cost.py) and a
viewer plots any numeric field of it.

:func:`scene_update` and :func:`frame_transforms` turn the normalised dicts of
:mod:`tankmj.log.messages` into those protobuf messages; :func:`decode` turns a logged message back
into a dict (field names as in the schema) for the readers.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from .messages import _PRIMITIVES
from .wire import fixed32_bytes, points_bytes, varint  # noqa: F401 (points_bytes: for callers)

__all__ = ["FOXGLOVE_TYPES", "FrameTransforms", "SceneUpdate", "descriptor_set", "timeseries_schema",
           "scene_update", "frame_transforms", "decode"]

PROTOBUF = "protobuf"
JSON = "json"
JSONSCHEMA = "jsonschema"

#: the Foxglove types the log uses, by schema name
FOXGLOVE_TYPES = {cls.DESCRIPTOR.full_name: cls for cls in (FrameTransforms, SceneUpdate)}


@lru_cache(maxsize=None)
def descriptor_set(name: str) -> bytes:
    """The schema record's data for a Foxglove type: its serialized FileDescriptorSet."""
    return build_file_descriptor_set(FOXGLOVE_TYPES[name]).SerializeToString()


def timeseries_schema(topic: str, fields: Sequence[str]) -> dict:
    """The JSON schema of a timeseries channel with these fields (all numbers, null = non-finite)."""
    props: dict[str, Any] = {"timestamp": {
        "type": "object", "title": "time", "description": "Log time of the sample (run start date + simulated time)",
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}}
    for f in fields:
        props[f] = {"type": "number", "description": f"{f} (SI units); null marks a non-finite value (NaN/inf)"}
    return {"title": "tankmj.Timeseries", "description": f"Scalar signals of {topic}, one message per logged step",
            "type": "object", "properties": props, "required": list(props)}


# --------------------------------------------------------------------------
# normalised dicts -> protobuf
# --------------------------------------------------------------------------

def _set_time(pb, t: dict) -> None:
    pb.seconds, pb.nanos = t["sec"], t["nsec"]


def _xyz(pb, d: dict) -> None:
    pb.x, pb.y, pb.z = d["x"], d["y"], d["z"]


def _pose(pb, d: dict) -> None:
    _xyz(pb.position, d["position"])
    o, q = pb.orientation, d["orientation"]
    o.x, o.y, o.z, o.w = q["x"], q["y"], q["z"], q["w"]


def _color(pb, c: dict) -> None:
    pb.r, pb.g, pb.b, pb.a = c["r"], c["g"], c["b"], c["a"]


def _primitive(pb, d: dict) -> None:
    for k, v in d.items():
        if k == "pose":
            _pose(pb.pose, v)
        elif k == "color":
            _color(pb.color, v)
        elif k in ("size", "scale"):
            _xyz(getattr(pb, k), v)
        elif k == "points":  # (n, 3) array: merged in as wire bytes (adding 2000 points one by one costs ~2 ms)
            if len(v):
                pb.MergeFromString(points_bytes(pb.DESCRIPTOR.fields_by_name["points"].number, v))
        elif k == "colors":
            for c in v:
                _color(pb.colors.add(), c)
        elif k == "indices":
            if len(v):
                pb.MergeFromString(fixed32_bytes(pb.DESCRIPTOR.fields_by_name["indices"].number, v))
        elif k == "data":
            pb.data = base64.b64decode(v) if v else b""
        else:  # numbers, bools, strings, the line type
            setattr(pb, k, v)


def scene_update(entities: Sequence[dict], deletions: Sequence[dict] = ()) -> SceneUpdate:
    """A ``foxglove.SceneUpdate`` from normalised entity and deletion dicts (messages._entity_value)."""
    msg = SceneUpdate()
    for d in deletions:
        pb = msg.deletions.add()
        _set_time(pb.timestamp, d["timestamp"])
        pb.type, pb.id = d["type"], d["id"]
    for e in entities:
        pb = msg.entities.add()
        _set_time(pb.timestamp, e["timestamp"])
        pb.frame_id, pb.id, pb.frame_locked = e["frame_id"], e["id"], e["frame_locked"]
        pb.lifetime.seconds, pb.lifetime.nanos = e["lifetime"]["sec"], e["lifetime"]["nsec"]
        for kv in e["metadata"]:
            pb.metadata.add(key=kv["key"], value=kv["value"])
        for arr in _PRIMITIVES:
            for p in e[arr]:
                _primitive(getattr(pb, arr).add(), p)
    return msg


def frame_transforms(transforms: Sequence[dict]) -> FrameTransforms:
    """A ``foxglove.FrameTransforms`` from normalised transform dicts (messages._transform_value)."""
    msg = FrameTransforms()
    for d in transforms:
        pb = msg.transforms.add(parent_frame_id=d["parent_frame_id"], child_frame_id=d["child_frame_id"])
        _set_time(pb.timestamp, d["timestamp"])
        _xyz(pb.translation, d["translation"])
        r, q = pb.rotation, d["rotation"]
        r.x, r.y, r.z, r.w = q["x"], q["y"], q["z"], q["w"]
    return msg


class StampedScene:
    """A fixed ``foxglove.SceneUpdate`` (entities only) re-sent with new timestamps: each entity is
    serialized once without its timestamp, and ``bytes(t_ns)`` puts the timestamp field (field 1, so
    the bytes are what ``stamp_scene`` serializes) in front of each; ``extra`` entities' bytes (e.g. a
    changing one, from :func:`entity_bytes`) are appended."""

    def __init__(self, msg: SceneUpdate):
        self.rest = []
        for e in msg.entities:
            c = type(e)()
            c.CopyFrom(e)
            c.ClearField("timestamp")
            self.rest.append(c.SerializeToString())

    def bytes(self, t_ns: int, extra=()) -> bytes:
        ts = _timestamp_field(t_ns)
        parts = []
        for r in self.rest:  # the entities joined once (a tank mesh is ~130 kB: no copy per entity)
            parts += (b"\x12", varint(len(ts) + len(r)), ts, r)
        parts += extra
        return b"".join(parts)


def _timestamp_field(t_ns: int) -> bytes:
    """Field 1 (a google.protobuf.Timestamp) = t_ns, as a SceneEntity's or FrameTransform's timestamp."""
    s, ns = divmod(t_ns, 1_000_000_000)
    ts = (b"\x08" + varint(s) if s else b"") + (b"\x10" + varint(ns) if ns else b"")
    return b"\x0a" + varint(len(ts)) + ts


def entity_bytes(entity, t_ns: int) -> bytes:
    """One SceneEntity stamped ``t_ns``, as the bytes of a SceneUpdate holding it (field 2)."""
    s, ns = divmod(t_ns, 1_000_000_000)
    entity.timestamp.seconds, entity.timestamp.nanos = s, ns
    body = entity.SerializeToString()
    return b"\x12" + varint(len(body)) + body


def stamp_scene(msg: SceneUpdate, t_ns: int) -> bytes:
    """``msg`` serialized with every entity's timestamp set to ``t_ns`` (a re-sent static scene)."""
    s, ns = divmod(t_ns, 1_000_000_000)
    for e in msg.entities:
        e.timestamp.seconds, e.timestamp.nanos = s, ns
    return msg.SerializeToString()


# --------------------------------------------------------------------------
# logged message -> dict
# --------------------------------------------------------------------------

def decode(schema_name: str, encoding: str, data: bytes) -> dict:
    """A logged message as a dict: JSON as written; protobuf with the schema's field names, every field
    present, times as ``{"sec", "nsec"}``. ValueError if it does not decode."""
    if encoding == JSON:
        return json.loads(data)
    if encoding != PROTOBUF or schema_name not in FOXGLOVE_TYPES:
        raise ValueError(f"unknown message encoding {encoding!r} / schema {schema_name!r}")
    msg = FOXGLOVE_TYPES[schema_name].FromString(data)
    return _to_dict(msg)


def _to_dict(msg) -> dict:
    out = {}
    for f in msg.DESCRIPTOR.fields:
        v = getattr(msg, f.name)
        if f.message_type is not None and f.message_type.full_name in ("google.protobuf.Timestamp",
                                                                         "google.protobuf.Duration"):
            out[f.name] = {"sec": v.seconds, "nsec": v.nanos}
        elif f.message_type is not None:
            out[f.name] = [_to_dict(x) for x in v] if _repeated(f) else _to_dict(v)
        elif _repeated(f):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def _repeated(f) -> bool:
    try:
        return f.is_repeated
    except AttributeError:  # older protobuf
        return f.label == f.LABEL_REPEATED

