"""Roads: the ``[road]`` table of a scenario (or its own TOML file) and its geometry as the kernel's arrays.

A road is a reference line of segments from a start point and heading, a height profile and friction
zones by station (ISO 8855 axes: x forward, y left, z up; stations s along the line, lateral offsets l
+ left)::

    [road]
    file = "ramp.toml"             # optional: the road from a file (its keys are these; the scenario's win)
    start_m = [0.0, 0.0]           # where station 0 is (m; default the origin, where the vehicle starts)
    heading_deg = 0.0              # the line's heading there (default 0: along x, the vehicle's heading)
    lane_width_m = 3.5             # for drawing and the driver's lane (default 3.5: assumed, a motorway lane)
    [[road.segments]]              # in order from station 0
    kind = "straight"              # "straight" | "arc" | "clothoid"
    length_m = 100.0
    [[road.segments]]
    kind = "clothoid"              # curvature linear from the end of the one before to the one it names
    length_m = 60.0
    radius_m = 100.0               # the curvature it ends at, 1/radius (omitted: 0, back to a straight)
    turn = "left"                  # "left" | "right"
    [[road.segments]]
    kind = "arc"
    length_m = 300.0
    radius_m = 100.0
    turn = "left"
    [[road.profile]]               # optional: grade dz/ds and crossfall dz/dl (+: rising to the left),
    station_m = 0.0                # linear between the points, constant beyond (default flat)
    grade = 0.0
    crossfall = 0.0
    [[road.friction]]              # optional: a scale of the tyres' own friction from a station on
    station_m = 0.0                # (default 1); ``scale``, or ``left`` and ``right`` of the line (mu-split)
    scale = 1.0
    cones = [[100.0, 1.5], ...]    # optional: cones, [station_m, lateral_m] each (tankmj.sim.course: cones_hit)

Before station 0 and after the last segment the end segments go on (a straight, or the arc). The vehicle
starts at the origin heading along x on the plane z = 0 and settles there at its speed: the road must be
level where it does (a scenario checks it: :func:`check_start`). The
geometry the kernel evaluates (:mod:`tankmj.vehicle.road`) is a chain of circular arcs: a straight and
an arc are one exact interval, a clothoid intervals of at most :data:`SAMPLE_M` of its mean curvature
each (the heading exact at the samples; the position off the true clothoid's by at most h^2 / (12 R)
at its end, h the interval, R the radius it reaches: 5e-5 m for R = 100 m; against the Fresnel integrals
in tests/test_roads.py). :func:`road_from_dict` validates a table into a :class:`Road`;
:meth:`Road.arrays` gives the kernel's :class:`RoadArrays`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import TankmjError, check_keys
from ..io import read_toml

#: the longest interval a clothoid is sampled in (m)
SAMPLE_M = 0.25
SEGMENT_KINDS = ("straight", "arc", "clothoid")
ROAD_KEYS = ("file", "start_m", "heading_deg", "lane_width_m", "segments", "profile", "friction", "cones")
SEGMENT_KEYS = ("kind", "length_m", "radius_m", "turn")
PROFILE_KEYS = ("station_m", "grade", "crossfall")
FRICTION_KEYS = ("station_m", "scale", "left", "right")
DEFAULT_LANE_WIDTH_M = 3.5  # assumed: a motorway lane (EU and US practice, 3.5-3.75 m)


class RoadArrays(NamedTuple):
    """The kernel's road (:class:`tankmj.vehicle.road.Road`'s rows for one slot): the reference line's
    samples (station, position, heading, curvature of the interval after each), the profile points
    (station, the line's height, grade, crossfall) and the friction zones (from station, left, right)."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    kap: np.ndarray
    ps: np.ndarray
    pz: np.ndarray
    pg: np.ndarray
    pc: np.ndarray
    fs: np.ndarray
    fl: np.ndarray
    fr: np.ndarray


@dataclass(frozen=True)
class Segment:
    kind: str
    length_m: float
    curvature: float  # 1/m, + left: an arc's, a clothoid's at its end (0 for a straight)


@dataclass(frozen=True)
class Road:
    """A validated road: its segments, profile points (station, grade, crossfall) and friction zones
    (station, left, right)."""

    segments: tuple
    start_m: tuple = (0.0, 0.0)
    heading_deg: float = 0.0
    lane_width_m: float = DEFAULT_LANE_WIDTH_M
    profile: tuple = ((0.0, 0.0, 0.0),)
    friction: tuple = ((0.0, 1.0, 1.0),)
    cones: tuple = ()  # (station, lateral offset) each

    @property
    def length_m(self) -> float:
        return float(sum(g.length_m for g in self.segments))

    def arrays(self) -> RoadArrays:
        s, x, y, psi, kap = _line(self)
        ps = np.array([p[0] for p in self.profile], float)
        pg = np.array([p[1] for p in self.profile], float)
        pc = np.array([p[2] for p in self.profile], float)
        pz = np.zeros_like(ps)  # the line's height: the integral of the grade (linear between the points)
        for j in range(1, len(ps)):
            pz[j] = pz[j - 1] + 0.5 * (pg[j - 1] + pg[j]) * (ps[j] - ps[j - 1])
        pz += pg[0] * ps[0]  # station 0 at height 0 (the first point's grade before it)
        fs = np.array([f[0] for f in self.friction], float)
        fl = np.array([f[1] for f in self.friction], float)
        fr = np.array([f[2] for f in self.friction], float)
        return RoadArrays(s=s, x=x, y=y, psi=psi, kap=kap, ps=ps, pz=pz, pg=pg, pc=pc, fs=fs, fl=fl, fr=fr)

    def points(self, st, lat=0.0) -> np.ndarray:
        """(k, 3) x, y, heading of the points at stations ``st`` and lateral offsets ``lat`` (+ left)."""
        from ..vehicle.road import points_into

        a = self.arrays()
        st = np.atleast_1d(np.asarray(st, float))
        lat = np.broadcast_to(np.asarray(lat, float), st.shape).copy()
        out = np.zeros((len(st), 3))
        points_into(a.s, a.x, a.y, a.psi, a.kap, st, lat, out)
        return out

    def locate(self, px, py) -> np.ndarray:
        """(k, 4) station, lateral offset, heading, curvature of the points (px, py) (in order along it)."""
        from ..vehicle.road import project_into

        a = self.arrays()
        px, py = np.atleast_1d(np.asarray(px, float)), np.atleast_1d(np.asarray(py, float))
        out = np.zeros((len(px), 4))
        project_into(a.s, a.x, a.y, a.psi, a.kap, px, py, out)
        return out

    def drawing(self, step_m: float = 1.0):
        """What the log's scene draws of the road (:class:`tankmj.log.scene.RoadDrawing`, world frame, on
        the surface): its two lane edges (at +-lane_width_m / 2 about the reference line) and the reference
        line, sampled every ``step_m`` along the road, and its cones' base centres."""
        from ..log.scene import RoadDrawing
        from ..vehicle.road import surface_into

        a = self.arrays()
        n = max(2, int(math.ceil(self.length_m / step_m)) + 1)
        st = np.linspace(0.0, self.length_m, n)
        half = 0.5 * self.lane_width_m

        def at(stations, lat):
            xy = self.points(stations, lat)
            z = np.zeros((len(stations), 3))
            surface_into(a.ps, a.pz, a.pg, a.pc, stations, np.broadcast_to(np.asarray(lat, float), stations.shape).copy(), z)
            return np.column_stack([xy[:, 0], xy[:, 1], z[:, 0]])

        lines = (at(st, half), at(st, -half), at(st, 0.0))
        cones = (at(np.array([c[0] for c in self.cones], float), np.array([c[1] for c in self.cones], float))
                 if self.cones else np.zeros((0, 3)))
        return RoadDrawing(left=lines[0], right=lines[1], centre=lines[2], cones=cones)

    def level_between(self, s0: float, s1: float) -> bool:
        """The surface level (no grade, no crossfall, height 0) from station ``s0`` to ``s1``."""
        a = self.arrays()
        st = np.linspace(s0, s1, 64)
        from ..vehicle.road import surface_into

        out = np.zeros((len(st), 3))
        for lat in (-3.0, 3.0):
            surface_into(a.ps, a.pz, a.pg, a.pc, st, np.full_like(st, lat), out)
            if np.abs(out).max() > 1e-12:
                return False
        return True

    def as_dict(self) -> dict:
        return {"start_m": list(self.start_m), "heading_deg": self.heading_deg, "lane_width_m": self.lane_width_m,
                "segments": [_segment_dict(g) for g in self.segments],
                "profile": [{"station_m": a, "grade": b, "crossfall": c} for a, b, c in self.profile],
                "friction": [{"station_m": a, "left": b, "right": c} for a, b, c in self.friction],
                **({"cones": [list(c) for c in self.cones]} if self.cones else {})}


def _segment_dict(g: Segment) -> dict:
    d = {"kind": g.kind, "length_m": g.length_m}
    if g.curvature != 0.0:
        d["radius_m"], d["turn"] = 1.0 / abs(g.curvature), "left" if g.curvature > 0 else "right"
    return d


def _line(road: Road):
    """The reference line as a chain of arcs: samples (s, x, y, psi) and each interval's curvature."""
    s, x, y, psi = [0.0], [float(road.start_m[0])], [float(road.start_m[1])], [math.radians(road.heading_deg)]
    kap = []
    k_end = 0.0
    for g in road.segments:
        if g.kind == "clothoid":
            n = max(1, math.ceil(g.length_m / SAMPLE_M - 1e-9))
            h = g.length_m / n
            ks = [k_end + (g.curvature - k_end) * (i + 0.5) / n for i in range(n)]  # the mean curvature of each
            k_end = g.curvature
        else:
            n, h, ks = 1, g.length_m, [g.curvature]
            k_end = g.curvature
        for k in ks:
            th = k * h
            if abs(th) < 1e-9:
                al, le = h, 0.0
            else:
                al, le = math.sin(th) / k, (1.0 - math.cos(th)) / k
            c, sn = math.cos(psi[-1]), math.sin(psi[-1])
            x.append(x[-1] + al * c - le * sn)
            y.append(y[-1] + al * sn + le * c)
            psi.append(psi[-1] + th)
            s.append(s[-1] + h)
            kap.append(k)
    kap.append(kap[-1])  # (the curvature "after" the last sample: the last interval goes on)
    return (np.array(s), np.array(x), np.array(y), np.array(psi), np.array(kap))


# --- parsing ---------------------------------------------------------------------------------------------


def _number(d: dict, key: str, where: str, lo=-math.inf, hi=math.inf, lo_open=False, default=None) -> float:
    v = d.get(key, default)
    f = f"{where}.{key}"
    if v is None:
        raise TankmjError(f, "is required")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TankmjError(f, f"must be a finite number, got {v!r}")
    v = float(v)
    if (v <= lo if lo_open else v < lo) or v > hi:
        raise TankmjError(f, f"must be {'>' if lo_open else '>='} {lo:g}" + (f" and <= {hi:g}" if hi < math.inf else "")
                          + f", got {v:g}")
    return v


def _table_list(d: dict, key: str, where: str, keys: tuple) -> list:
    v = d.get(key, [])
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise TankmjError(f"{where}.{key}", "must be a list of tables ([[...]])")
    for i, e in enumerate(v):
        check_keys(e, keys, f"{where}.{key}[{i}]")
    return v


def road_from_dict(d: dict, base: Path, where: str = "road") -> Road:
    """A :class:`Road` from a ``[road]`` table (a ``file`` relative to ``base``)."""
    if not isinstance(d, dict):
        raise TankmjError(where, f"must be a table, got {d!r}")
    check_keys(d, ROAD_KEYS, where)
    if "file" in d:
        f = d["file"]
        if not isinstance(f, str) or not f.lower().endswith(".toml"):
            raise TankmjError(f"{where}.file", f"must be a road .toml file, got {f!r}")
        p = Path(f) if Path(f).is_absolute() else base / f
        if not p.is_file():
            raise TankmjError(f"{where}.file", f"file {p} does not exist")
        inner = read_toml(p, "road")
        if "file" in inner:
            raise TankmjError(f"{where}.file", "a road file cannot name another road file")
        d = {**inner, **{k: v for k, v in d.items() if k != "file"}}
        return road_from_dict(d, p.resolve().parent, where)
    start = d.get("start_m", [0.0, 0.0])
    if (not isinstance(start, list) or len(start) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in start)):
        raise TankmjError(f"{where}.start_m", f"must be [x, y] in m, got {start!r}")
    heading = _number(d, "heading_deg", where, -360.0, 360.0, default=0.0)
    lane = _number(d, "lane_width_m", where, 0.0, 20.0, lo_open=True, default=DEFAULT_LANE_WIDTH_M)
    segs = []
    raw = _table_list(d, "segments", where, SEGMENT_KEYS)
    if not raw:
        raise TankmjError(f"{where}.segments", "must list at least one segment ([[road.segments]])")
    for i, e in enumerate(raw):
        w = f"{where}.segments[{i}]"
        kind = e.get("kind")
        if kind not in SEGMENT_KINDS:
            raise TankmjError(f"{w}.kind", f"must be one of {', '.join(SEGMENT_KINDS)}, got {kind!r}")
        length = _number(e, "length_m", w, 0.0, 1e5, lo_open=True)
        k = 0.0
        if kind == "straight":
            if "radius_m" in e or "turn" in e:
                raise TankmjError(f"{w}.radius_m", "a straight has no radius_m or turn")
        elif kind == "arc" or "radius_m" in e:
            r = _number(e, "radius_m", w, 1.0, 1e6)
            turn = e.get("turn")
            if turn not in ("left", "right"):
                raise TankmjError(f"{w}.turn", f"must be left or right, got {turn!r}")
            k = (1.0 if turn == "left" else -1.0) / r
        elif "turn" in e:
            raise TankmjError(f"{w}.turn", "a clothoid back to a straight (no radius_m) has no turn")
        segs.append(Segment(kind, length, k))
    prof = []
    for i, e in enumerate(_table_list(d, "profile", where, PROFILE_KEYS)):
        w = f"{where}.profile[{i}]"
        st = _number(e, "station_m", w)
        if prof and st <= prof[-1][0]:
            raise TankmjError(f"{w}.station_m", f"must be above the point before's ({prof[-1][0]:g}), got {st:g}")
        prof.append((st, _number(e, "grade", w, -0.3, 0.3, default=0.0), _number(e, "crossfall", w, -0.3, 0.3, default=0.0)))
    fric = []
    for i, e in enumerate(_table_list(d, "friction", where, FRICTION_KEYS)):
        w = f"{where}.friction[{i}]"
        st = _number(e, "station_m", w)
        if fric and st <= fric[-1][0]:
            raise TankmjError(f"{w}.station_m", f"must be above the zone before's ({fric[-1][0]:g}), got {st:g}")
        if "scale" in e and ("left" in e or "right" in e):
            raise TankmjError(f"{w}.scale", "give scale, or left and right, not both")
        if "scale" in e:
            lft = rgt = _number(e, "scale", w, 0.0, 2.0, lo_open=True)
        else:
            lft, rgt = _number(e, "left", w, 0.0, 2.0, lo_open=True), _number(e, "right", w, 0.0, 2.0, lo_open=True)
        fric.append((st, lft, rgt))
    cones = d.get("cones", [])
    if (not isinstance(cones, list) or not all(isinstance(c, list) and len(c) == 2 for c in cones)
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for c in cones for v in c)):
        raise TankmjError(f"{where}.cones", f"must be a list of [station_m, lateral_m] pairs, got {cones!r}")
    return Road(cones=tuple((float(a), float(b)) for a, b in cones), segments=tuple(segs), start_m=(float(start[0]), float(start[1])), heading_deg=heading,
                lane_width_m=lane, profile=tuple(prof) or ((0.0, 0.0, 0.0),), friction=tuple(fric) or ((0.0, 1.0, 1.0),))


def check_start(road: Road, speed_m_s: float, settle_s: float, where: str = "road.profile") -> None:
    """Refuse a road that is not level where the vehicle starts and settles (from 30 m behind the origin to
    30 m past where the settling at ``speed_m_s`` ends): the vehicle is built on the plane z = 0."""
    s1 = speed_m_s * settle_s + 30.0
    if not road.level_between(-30.0, s1):
        raise TankmjError(where, f"must be level (grade and crossfall 0) from station -30 to {s1:.0f} m, where the "
                                 "vehicle starts and settles (it is built on the plane z = 0)")
