"""The 3D scene of a run log, as entity dicts (:func:`tankmj.log.entity`), each in its own /tf frame.

Frames (published on /tf by :mod:`tankmj.log.runwriter`): ``tractor`` and ``trailer`` (the MuJoCo
bodies: tractor at its cg, trailer at the kingpin), ``tank`` (the liquid body: the tank frame),
``liquid_cg`` (in ``tank``) and one frame per wheel body ``{axle}_wheel_{side}`` (spin and steer).

Dimensions come from the vehicle: wheelbases, tandem spreads, tracks, dual spacing, loaded tyre radii,
cg and fifth-wheel heights (the vehicle file), the tyre width (its .tir file), the kingpin and tank
positions (the compiled model) and the tank's own mesh. What no vehicle file gives (overhangs, cab
size, frame rails) are drawing sizes named below; they only shape the picture.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

import numpy as np

from .messages import entity, mesh_triangles, pose

# drawing sizes [m] (not model data)
CAB_LENGTH, CAB_HEIGHT, FRONT_OVERHANG, REAR_OVERHANG = 2.3, 2.6, 1.3, 0.8
RAIL_WIDTH, RAIL_HEIGHT = 0.9, 0.3
GRID_STEP, GRID_HALF = 5.0, 60.0  # road grid: 5 m squares over +-60 m around the vehicle

TANK_COLOR = (0.75, 0.8, 0.85, 0.28)  # see-through: the free surface and the liquid cg show inside
LIQUID_COLOR = (0.1, 0.45, 0.95, 0.5)
CG_COLOR = (1.0, 0.55, 0.0, 1.0)
TRACTOR_COLOR = (0.75, 0.12, 0.1, 0.9)
TRAILER_COLOR = (0.55, 0.57, 0.6, 0.9)
ROAD_COLOR = (0.55, 0.6, 0.65, 0.8)
LANE_EDGE_COLOR = (0.95, 0.95, 0.95, 1.0)
CENTRE_LINE_COLOR = (1.0, 0.85, 0.1, 1.0)
CONE_COLOR = (1.0, 0.4, 0.0, 1.0)
CONE_BASE_M, CONE_HEIGHT_M = 0.3, 0.5  # drawing size of a road cone (its base as tankmj.sim.course counts it)
LANE_LINE_M, CENTRE_DASH_M = 0.12, 3.0  # lane line width; the reference line's dashes and gaps
_Q_WHEEL = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # cylinder axis (z) onto the wheel's y


def _box(centre, size, color):
    return {"pose": pose(centre), "size": tuple(size), "color": color}


def _tyre_width(veh, k) -> float:
    """The tyre width of axle ``k`` (its tyre file's WIDTH; 0.3 m where the file gives none)."""
    return veh.tires[k].width or 0.3


def vehicle_bodies(veh, tank_mesh) -> list[dict]:
    """Tank mesh (frame ``tank``), tractor and trailer bodies (frames ``tractor``, ``trailer``)."""
    p, m = veh.p, veh.model
    axles = p.axles
    width = [a.tire_track_m + a.dual_spacing_m + _tyre_width(veh, k) for k, a in enumerate(axles)]
    tr_w = max(w for w, a in zip(width, axles) if a.unit == "tractor")
    tl_w = max(w for w, a in zip(width, axles) if a.unit == "trailer")
    r_front = axles[0].loaded_tire_radius_m
    tractor_x = [a.x_m for a in axles if a.unit == "tractor"]
    trailer_x = [a.x_m for a in axles if a.unit == "trailer"]
    # tractor frame: origin at the cg, ground at -cg height
    t = p["tractor"]
    g1 = -t["cg_height_m"]
    kingpin = np.asarray(m.body("trailer").pos, dtype=float)  # in the tractor frame
    x_front = max(tractor_x) + FRONT_OVERHANG
    x_rear = min(tractor_x) - REAR_OVERHANG
    rail_top = kingpin[2] - 0.12
    cab_bottom = g1 + r_front + 0.35
    tractor = [
        _box(((x_front + x_rear) / 2, 0.0, rail_top - RAIL_HEIGHT / 2), (x_front - x_rear, RAIL_WIDTH, RAIL_HEIGHT), TRACTOR_COLOR),
        _box((x_front - CAB_LENGTH / 2, 0.0, cab_bottom + CAB_HEIGHT / 2), (CAB_LENGTH, tr_w, CAB_HEIGHT), TRACTOR_COLOR),
        _box((x_front - CAB_LENGTH - 0.4, 0.0, cab_bottom + 0.6), (0.8, tr_w * 0.9, 1.2), TRACTOR_COLOR),  # sleeper step
    ]
    fifth_wheel = {"pose": pose((kingpin[0], 0.0, kingpin[2] - 0.06)), "size": (1.0, 1.0, 0.1), "color": (0.2, 0.2, 0.2, 1.0)}
    # trailer frame: origin at the kingpin, ground at -fifth-wheel height
    g2 = -p["fifth_wheel"]["height_m"]
    tank_pos = np.asarray(m.body("liquid").pos, dtype=float)  # the tank frame in the trailer frame
    lo, hi = np.asarray(tank_mesh.bounds[0]), np.asarray(tank_mesh.bounds[1])
    rear_axle = min(trailer_x)
    group_mid, group_len = (max(trailer_x) + min(trailer_x)) / 2, max(trailer_x) - min(trailer_x)
    x1 = max(tank_pos[0] + hi[0], 0.8)
    x2 = min(tank_pos[0] + lo[0], rear_axle - REAR_OVERHANG)
    deck_z = tank_pos[2] - 0.12
    trailer = [
        _box(((x1 + x2) / 2, 0.0, deck_z), (x1 - x2, RAIL_WIDTH, 0.24), TRAILER_COLOR),
        _box((group_mid, 0.0, deck_z), (group_len + 2.2, tl_w, 0.2), TRAILER_COLOR),  # axle frame
        _box((x2 + 0.1, 0.0, g2 + 0.7), (0.2, tl_w, 0.15), TRAILER_COLOR),  # rear bumper
        _box((x2 + 0.1, 0.0, (deck_z + g2 + 0.7) / 2), (0.15, 0.3, deck_z - g2 - 0.7), TRAILER_COLOR),
        _box((-1.8, 0.0, (deck_z + g2 + 0.25) / 2), (0.2, tl_w * 0.8, deck_z - g2 - 0.25), (0.3, 0.3, 0.3, 1.0)),  # landing gear
    ]
    return [
        entity("tank", "tank", triangles=[mesh_triangles(tank_mesh.vertices, tank_mesh.faces, color=TANK_COLOR)],
               metadata={"what": "tank shell (tank frame)"}),
        entity("tractor", "tractor", cubes=tractor, cylinders=[fifth_wheel], metadata={"what": "tractor body"}),
        entity("trailer", "trailer", cubes=trailer, metadata={"what": "semitrailer frame"}),
    ]


def road_grid(x: float, y: float) -> dict:
    """A patch of road grid lines (``world``, 5 m squares) around (x, y), snapped to the grid: the lines
    stay put in the world while the patch follows the vehicle."""
    return entity("road", "world", frame_locked=False,
                  lines=[{"type": "list", "points": road_points(x, y), "thickness": 0.04, "color": ROAD_COLOR}],
                  metadata={"what": "road grid, 5 m squares"})


class RoadDrawing(NamedTuple):
    """A road as the scene draws it (world frame, m, on the road's surface): its lane edges ``left`` and
    ``right`` and its reference line ``centre`` as (k, 3) polylines, its cones' base centres (c, 3)
    (:meth:`tankmj.sim.roads.Road.drawing` makes one)."""

    left: np.ndarray
    right: np.ndarray
    centre: np.ndarray
    cones: np.ndarray


def road_entities(road: RoadDrawing) -> list[dict]:
    """The road (``world``): the lane edges as solid white line strips, the reference line dashed yellow
    (every other :data:`CENTRE_DASH_M` of it) and the cones as orange cones (truncated cylinders)."""
    lift = np.array([0.0, 0.0, 0.01])  # drawn just above the surface (the grid lies on it)
    lines = [{"type": "strip", "points": np.asarray(e, float) + lift, "thickness": LANE_LINE_M, "color": LANE_EDGE_COLOR}
             for e in (road.left, road.right) if len(e) > 1]
    c = np.asarray(road.centre, float) + lift
    if len(c) > 1:
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c[:, :2], axis=0), axis=1))])
        on = (np.floor(along / CENTRE_DASH_M).astype(int) % 2) == 0
        seg = np.flatnonzero(on[:-1] & on[1:])  # the pieces between two points both on a dash
        if len(seg):
            pts = np.stack([c[seg], c[seg + 1]], axis=1).reshape(-1, 3)
            lines.append({"type": "list", "points": pts, "thickness": LANE_LINE_M, "color": CENTRE_LINE_COLOR})
    out = [entity("road_lines", "world", lines=lines, metadata={"what": "road: lane edges, reference line (dashed)"})]
    cones = np.asarray(road.cones, float).reshape(-1, 3)
    if len(cones):
        out.append(entity("road_cones", "world", metadata={"what": f"{len(cones)} cones"}, cylinders=[
            {"pose": pose((float(x), float(y), float(z) + CONE_HEIGHT_M / 2)), "size": (CONE_BASE_M, CONE_BASE_M, CONE_HEIGHT_M),
             "bottom_scale": 1.0, "top_scale": 0.1, "color": CONE_COLOR} for x, y, z in cones]))
    return out


def road_points(x: float, y: float) -> np.ndarray:
    """The road grid's line segments (pairs of points, a line list) around (x, y)."""
    x0 = math.floor(x / GRID_STEP) * GRID_STEP
    y0 = math.floor(y / GRID_STEP) * GRID_STEP
    c = np.arange(-GRID_HALF, GRID_HALF + GRID_STEP / 2, GRID_STEP)
    pts = np.zeros((len(c), 4, 3))
    pts[:, 0, 0] = pts[:, 1, 0] = x0 + c
    pts[:, 0, 1], pts[:, 1, 1] = y0 - GRID_HALF, y0 + GRID_HALF
    pts[:, 2, 0], pts[:, 3, 0] = x0 - GRID_HALF, x0 + GRID_HALF
    pts[:, 2, 1] = pts[:, 3, 1] = y0 + c
    return pts.reshape(-1, 3)


def wheel_shapes(veh, lay) -> list[tuple[str, list[dict], list[dict]]]:
    """Per wheel side (``lay.wheel_names`` order): (frame, tyre cylinders, spoke cubes) in the wheel
    body's frame (spin axis y). Dual tyres are drawn as two at +-dual spacing / 2."""
    axles = veh.p.axles
    out = []
    for k, name in enumerate(lay.wheel_names):
        a = int(lay.wheel_axle[k])
        w = _tyre_width(veh, a)
        r, dual, n = axles[a].loaded_tire_radius_m, axles[a].dual_spacing_m, axles[a].tires_per_side
        offs = [0.0] if n < 2 else [-dual / 2, dual / 2]
        cyl = [{"pose": pose((0.0, o, 0.0), _Q_WHEEL), "size": (2 * r, 2 * r, w)} for o in offs]
        span = (dual if n > 1 else 0.0) + w + 0.03
        half_span = span / 2
        spokes = [{"pose": pose((0.0, 0.0, 0.0)), "size": (1.7 * r, span, 0.16)},
                  {"pose": pose((0.0, 0.0, 0.0)), "size": (0.16, span, 1.7 * r)}]
        axle, side = name.rsplit("_", 1)
        out.append((f"{axle}_wheel_{side}", cyl, spokes, half_span))
    return out


def load_color(dlf: float, fz: float) -> tuple:
    """Wheel colour by its share of the axle's load (DLF = 1 even): red when lifted (fz <= 0 or DLF
    0), dark grey at 1, blue when it carries the whole axle (DLF 2)."""
    if not (fz > 0.0) or not math.isfinite(dlf):
        return (1.0, 0.0, 0.0, 1.0)
    d = min(max(dlf, 0.0), 2.0)
    dark = (0.15, 0.15, 0.15)
    end = (1.0, 0.15, 0.05) if d < 1 else (0.1, 0.45, 1.0)  # (_compiled.wheels_wire inlines this)
    u = abs(d - 1.0)
    return (*(a + (b - a) * u for a, b in zip(dark, end)), 1.0)


# load_color's steps from dark grey (0.15) to its red and blue ends, for _compiled.wheels_wire
_TO_RED = tuple(b - 0.15 for b in (1.0, 0.15, 0.05))
_TO_BLUE = tuple(b - 0.15 for b in (0.1, 0.45, 1.0))
_TO_RED_A, _TO_BLUE_A = np.array(_TO_RED), np.array(_TO_BLUE)
_Q_LEFT = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))  # arrow (+x) onto +y
_Q_RIGHT = (math.cos(math.pi / 4), 0.0, 0.0, -math.sin(math.pi / 4))  # arrow (+x) onto -y
FORCE_COLOR = (1.0, 0.8, 0.0, 1.0)
FORCE_M_PER_N = 1.0 / 10e3  # tyre lateral force arrows: 1 m per 10 kN


def force_arrow(fy: float, half_span: float) -> list[dict]:
    """The tyre's lateral force as an arrow along the wheel's axis (spin leaves it in place, steer turns
    it), leaving the tyre's face it points at; none below 0.5 kN."""
    length = abs(fy) * FORCE_M_PER_N
    if not math.isfinite(length) or length < 0.05:
        return []
    s = 1.0 if fy > 0 else -1.0
    return [{"pose": pose((0.0, s * half_span, 0.0), _Q_LEFT if s > 0 else _Q_RIGHT), "shaft_length": 0.75 * length,
             "shaft_diameter": 0.06, "head_length": 0.25 * length, "head_diameter": 0.16, "color": FORCE_COLOR}]


class WheelScene:
    """The /scene/wheels message, built once (:func:`wheel_entities`) and updated in place per message:
    colours, arrows (as :func:`force_arrow`) and metadata (a SceneUpdate of dicts checked field by field
    costs ~2 ms; the Python encoder per wheel ~60 us a message; :meth:`bytes_many` ~15 us a message,
    10 at a time)."""

    def __init__(self, shapes):
        from .messages import _entity_value
        from .schemas import scene_update

        n = len(shapes)
        self.shapes = shapes
        self.msg = scene_update([_entity_value(e, 0, "wheels") for e in wheel_entities(shapes, [1.0] * n, [1.0] * n)])

    def _prepare_bytes(self):
        """Per wheel, the parts of its serialized entity that do not change (see :meth:`bytes`)."""
        from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
        from .wire import varint

        self._parts = []
        for ent, (_, _, _, half_span) in zip(self.msg.entities, self.shapes):
            head = type(ent)()
            head.CopyFrom(ent)
            for f in ("timestamp", "metadata", "arrows", "cubes", "cylinders"):
                head.ClearField(f)
            cubes = type(ent)()
            cubes.cubes.extend(ent.cubes)
            cyls = []
            for c in ent.cylinders:
                rest = type(c)()
                rest.CopyFrom(c)
                rest.ClearField("color")
                cyls.append(rest.SerializeToString())
            arrows = []  # per side: the arrow's pose field, and its colour field (fixed)
            for s in (1.0, -1.0):
                a = ArrowPrimitive()
                a.pose.position.y = s * half_span
                qw, qx, qy, qz = _Q_LEFT if s > 0 else _Q_RIGHT
                o = a.pose.orientation
                o.x, o.y, o.z, o.w = qx, qy, qz, qw
                pose = a.SerializeToString()
                a = ArrowPrimitive()
                col = a.color
                col.r, col.g, col.b, col.a = FORCE_COLOR
                arrows.append((pose, a.SerializeToString()))
            keys = [b"\x0a" + varint(len(kv.key.encode())) + kv.key.encode() + b"\x12" for kv in ent.metadata]
            self._parts.append((head.SerializeToString(), cubes.SerializeToString(),
                                [(b"\x52" + varint(len(c) + 38), c) for c in cyls], arrows, keys))
        # the compiled loop's tables (wheels_wire): per wheel its fixed parts' (start, end) in one buffer
        if any(len(cyls) > 2 for _, _, cyls, _, _ in self._parts):
            raise ValueError("WheelScene: at most 2 tyres per wheel side")
        blob, seg = bytearray(), np.zeros((len(self._parts), 12, 2), dtype=np.int64)

        def put(w, s, data):
            seg[w, s] = len(blob), len(blob) + len(data)
            blob.extend(data)

        for w, (head, cubes, cyls, arrows, keys) in enumerate(self._parts):
            put(w, 0, head)
            put(w, 1, cubes)
            for i, key in enumerate(keys):
                put(w, 2 + i, key)
            put(w, 5, arrows[0][0])
            put(w, 6, arrows[1][0])
            for c, (tag, cyl) in enumerate(cyls):
                put(w, 7 + c, tag + cyl)
        acol = self._parts[0][3][0][1]
        const = [struct.pack("<Bd", 0x19, 0.06), struct.pack("<Bd", 0x29, 0.16) + acol, struct.pack("<Bd", 0x21, 1.0)]
        at = np.cumsum([0] + [len(c) for c in const])
        seg[0, 9:12] = np.column_stack([at[:-1], at[1:]])
        self._fixed = np.frombuffer(bytes(blob), dtype=np.uint8)
        self._const = np.frombuffer(b"".join(const), dtype=np.uint8)
        self._seg = seg
        self._ncyl = np.array([len(cyls) for _, _, cyls, _, _ in self._parts], dtype=np.int64)
        # a message's bytes but its metadata text: fixed parts, stamps, colours, arrows, varints
        self._msg_max = len(blob) + len(self._parts) * (16 + 24 + 3 * 4 + 50 + 2 * 40)

    def bytes(self, t_ns: int, dlf, fz, fy) -> bytes:
        """The message :meth:`update` makes, stamped ``t_ns``, serialized (:meth:`bytes_many` for one)."""
        return self.bytes_many([t_ns], [dlf], [fz], [fy])[0]

    def bytes_many(self, t_ns, dlf, fz, fy) -> list:
        """The messages :meth:`update` makes, message ``m`` for ``dlf[m]``, ``fz[m]``, ``fy[m]`` (per wheel
        side) stamped ``t_ns[m]``, serialized: each wheel's entity from its fixed parts and the few changing
        fields (colour, arrow, metadata) in wire format, all messages by one compiled loop
        (:func:`tankmj.log._compiled.wheels_wire`). The colours and arrow lengths are :func:`load_color`'s
        and :func:`force_arrow`'s arithmetic (the same operations, compiled), the metadata the same ``.2f``
        / ``.3f`` text (Python's, one ``%`` for all)."""
        if not hasattr(self, "_parts"):
            self._prepare_bytes()
        M = len(t_ns)
        if M == 0:
            return []
        d = np.ascontiguousarray(np.asarray(dlf, dtype=np.float64).reshape(M, -1))
        f = np.ascontiguousarray(np.asarray(fz, dtype=np.float64).reshape(M, -1))
        y = np.ascontiguousarray(np.asarray(fy, dtype=np.float64).reshape(M, -1))
        W = len(self._parts)
        if d.shape[1] != W or f.shape != d.shape or y.shape != d.shape:
            raise ValueError(f"WheelScene: {W} wheels, got dlf {d.shape}, fz {f.shape}, fy {y.shape}")
        vals = np.stack([f / 1e3, d, y / 1e3], axis=-1).ravel().tolist()
        txt = np.frombuffer((("%.2f\n%.3f\n%.2f\n" * (M * W)) % tuple(vals)).encode(), dtype=np.uint8)
        sec, nsec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
        out = np.empty(M * self._msg_max + len(txt) * 2, dtype=np.uint8)
        ends = np.empty(M, dtype=np.int64)
        from . import _compiled

        _compiled.wheels_wire(sec, nsec, d, f, y, _TO_RED_A, _TO_BLUE_A, FORCE_M_PER_N, txt, self._fixed, self._seg,
                              self._ncyl, self._const, out, ends)
        flat = out[:ends[-1]].tobytes()
        e = [0, *ends.tolist()]
        return [flat[e[m]:e[m + 1]] for m in range(M)]

    def update(self, dlf, fz, fy):
        """The message for these loads and lateral forces (per wheel side)."""
        for ent, (_, _, _, half_span), d, f, y in zip(self.msg.entities, self.shapes, dlf, fz, fy):
            d, f, y = float(d), float(f), float(y)
            r, g, b, a = load_color(d, f)
            for c in ent.cylinders:
                col = c.color
                col.r, col.g, col.b, col.a = r, g, b, a
            del ent.arrows[:]
            length = abs(y) * FORCE_M_PER_N
            if math.isfinite(length) and length >= 0.05:  # as force_arrow
                s = 1.0 if y > 0 else -1.0
                arrow = ent.arrows.add(shaft_length=0.75 * length, shaft_diameter=0.06, head_length=0.25 * length,
                                       head_diameter=0.16)
                arrow.pose.position.y = s * half_span
                qw, qx, qy, qz = _Q_LEFT if s > 0 else _Q_RIGHT
                o = arrow.pose.orientation
                o.x, o.y, o.z, o.w = qx, qy, qz, qw
                col = arrow.color
                col.r, col.g, col.b, col.a = FORCE_COLOR
            md = ent.metadata
            md[0].value, md[1].value, md[2].value = f"{f / 1e3:.2f}", f"{d:.3f}", f"{y / 1e3:.2f}"
        return self.msg


def wheel_entities(shapes, dlf, fz, fy=None) -> list[dict]:
    """The wheels coloured by their load (see :func:`load_color`), with their lateral force ``fy`` [N]
    as an arrow (:func:`force_arrow`) when given."""
    ents = []
    fy = [0.0] * len(shapes) if fy is None else fy
    for (frame, cyl, spokes, half_span), d, f, y in zip(shapes, dlf, fz, fy):
        c = load_color(float(d), float(f))
        ents.append(entity(frame, frame, cylinders=[{**x, "color": c} for x in cyl],
                           cubes=[{**x, "color": (0.85, 0.85, 0.8, 1.0)} for x in spokes],
                           arrows=force_arrow(float(y), half_span),
                           metadata={"fz_kN": f"{f / 1e3:.2f}", "dlf": f"{d:.3f}", "fy_kN": f"{y / 1e3:.2f}"}))
    return ents


def liquid_entities(cg_size: float, surface=None) -> list[dict]:
    """The liquid cg (a sphere in ``liquid_cg``) and the free surface (a filled polygon in ``tank``)."""
    out = [entity("liquid_cg", "liquid_cg", spheres=[{"size": (cg_size,) * 3, "color": CG_COLOR}],
                  metadata={"what": "liquid centre of gravity"})]
    if surface is not None:
        loop = np.asarray(surface)
        faces = np.array([[0, j, j + 1] for j in range(1, len(loop) - 1)])
        out.append(entity("free_surface", "tank", triangles=[mesh_triangles(loop, faces, color=LIQUID_COLOR)]))
    return out


class LiquidScene:
    """The /scene message (:func:`liquid_entities`), built once; ``update(surface)`` puts a free surface
    polygon (n, 3) in (or leaves it out for None) as wire bytes instead of checked dicts."""

    def __init__(self, cg_size: float):
        from .messages import _entity_value
        from .schemas import scene_update

        tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self.msg = scene_update([_entity_value(e, 0, "liquid") for e in liquid_entities(cg_size, tri)])
        self.cg_only = scene_update([_entity_value(e, 0, "liquid") for e in liquid_entities(cg_size)])
        self._fans: dict = {}

    def bytes(self, t_ns: int, surface) -> bytes:
        """The message :meth:`update` makes, stamped ``t_ns``, serialized from fixed bytes: the cg entity
        serialized once, the surface entity's frame, id and the triangle list's pose and colour once, its
        points and fan indices in wire format."""
        from .schemas import StampedScene, _timestamp_field
        from .wire import points_bytes, varint

        if not hasattr(self, "_cg"):
            self._cg = StampedScene(self.cg_only)
            e = self.msg.entities[1]
            head = type(e)()
            head.CopyFrom(e)
            head.ClearField("timestamp")
            head.ClearField("triangles")
            tri = type(e.triangles[0])()
            tri.pose.CopyFrom(e.triangles[0].pose)
            pose = tri.SerializeToString()
            tri = type(e.triangles[0])()
            tri.color.CopyFrom(e.triangles[0].color)
            self._surf = (head.SerializeToString(), pose, tri.SerializeToString())
        if surface is None:
            return self._cg.bytes(t_ns)
        loop = np.asarray(surface, dtype=float)
        fan = self._fan(len(loop))
        head, pose, color = self._surf
        tri = pose + points_bytes(2, loop) + color + fan
        body = _timestamp_field(t_ns) + head + b"\x62" + varint(len(tri)) + tri  # triangles: field 12
        return self._cg.bytes(t_ns, [b"\x12" + varint(len(body)) + body])

    def _fan(self, n: int) -> bytes:
        """The indices of a triangle fan over an n-point polygon from its first point (wire bytes, kept per n)."""
        from .wire import fixed32_bytes

        fan = self._fans.get(n)
        if fan is None:
            j = np.arange(1, n - 1)
            fan = self._fans[n] = fixed32_bytes(5, np.column_stack([np.zeros_like(j), j, j + 1]))
        return fan

    def update(self, surface):
        """The message with this free surface (a filled polygon, triangle fan from its first point)."""
        if surface is None:
            return self.cg_only
        from .wire import points_bytes

        loop = np.asarray(surface, dtype=float)
        fan = self._fan(len(loop))
        tri = self.msg.entities[1].triangles[0]
        del tri.points[:]
        del tri.indices[:]
        tri.MergeFromString(points_bytes(2, loop) + fan)
        return self.msg
