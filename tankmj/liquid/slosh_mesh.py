"""Quadratic (P2, isoparametric) triangle meshes of the liquid below a level in a convex section, or in a
polygonal section of any shape (:func:`polygon_liquid_mesh`: the sections of a mesh tank).

The liquid region of a :class:`~tankmj.tank.section.ConvexSection` below the
horizontal line ``v = level`` is convex (a convex set cut by a half-plane), so
the Delaunay triangulation of points on its boundary and inside it covers
exactly the polygon of its boundary points. The steps:

1. boundary: every arc or segment piece of the section (pieces are monotone in
   ``v``) is clipped to ``v <= level`` and sampled at spacing about ``size``,
   its end points always included (corners stay corners); the free surface
   ``v = level`` is sampled likewise; all points are ordered by angle about
   ``(0, level / 2)``, an interior point;
2. interior: a triangular lattice of spacing ``size``, keeping the points
   farther than ``0.45 size`` from the boundary;
3. ``scipy.spatial.Delaunay`` on all of them; slivers of zero area dropped;
4. P2: a node at the middle of every edge; on wall edges that node is moved
   onto the curved wall (radial projection onto the arc), which makes the
   mesh isoparametric: the wetted wall is represented to O(size^3), not
   O(size^2) as with straight edges.

A full section (``level`` None: a full tank, for the potential-flow inertias of
:mod:`tankmj.liquid.slosh_equivalent`) is meshed whole, every boundary piece a wall and
no free surface.

Nodes 0..2 of a triangle are its corners (counter-clockwise), nodes 3, 4, 5 the
middles of edges 0-1, 1-2, 2-0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from ..errors import TankmjError
from ..tank.section import ConvexSection

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class P2Mesh:
    """An isoparametric P2 mesh of the liquid region.

    ``nodes`` (n, 2) as (h, v); ``tris`` (m, 6) node indices; ``fs_edges`` (k, 3)
    the free-surface edges as (end, middle, end) with the ends in increasing h;
    ``level`` the free-surface height, ``size`` the nominal element size.
    """

    nodes: np.ndarray
    tris: np.ndarray
    fs_edges: np.ndarray
    level: float
    size: float

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_triangles(self) -> int:
        return len(self.tris)


def _bisect(f, a, b, n=80):
    fa = f(a)
    for _ in range(n):
        m = 0.5 * (a + b)
        fm = f(m)
        if (fm <= 0) == (fa <= 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


def _wall_pieces(sec: ConvexSection, level: float):
    """The section's pieces clipped to v <= level: ('arc', ch, cv, r, t0, t1) or ('seg', p0, p1)."""
    out = []
    A = sec.arcs
    if A is not None:
        for ch, cv, r, t0, t1 in zip(A.ch, A.cv, A.r, A.t0, A.t1):
            v = lambda t, cv=cv, r=r: cv + r * np.sin(t) - level  # noqa: E731
            v0, v1 = v(t0), v(t1)
            if v0 > 0 and v1 > 0:
                continue
            if v0 > 0:
                t0 = _bisect(v, t1, t0)
            elif v1 > 0:
                t1 = _bisect(v, t0, t1)
            if t1 - t0 > 1e-12:
                out.append(("arc", ch, cv, r, t0, t1))
    for h0, v0, h1, v1 in sec.segs:
        p0, p1 = np.array([h0, v0]), np.array([h1, v1])
        g0, g1 = v0 - level, v1 - level
        if g0 > 0 and g1 > 0:
            continue
        if g0 > 0:
            p0 = p0 + (p1 - p0) * (g0 / (g0 - g1))
        elif g1 > 0:
            p1 = p0 + (p1 - p0) * (g0 / (g0 - g1))
        if np.hypot(*(p1 - p0)) > 1e-12:
            out.append(("seg", p0, p1))
    return out


def _sample_piece(pc, size):
    if pc[0] == "arc":
        _, ch, cv, r, t0, t1 = pc
        k = max(1, int(np.ceil(r * (t1 - t0) / size)))
        t = np.linspace(t0, t1, k + 1)
        return np.stack([ch + r * np.cos(t), cv + r * np.sin(t)], -1)
    _, p0, p1 = pc
    k = max(1, int(np.ceil(np.hypot(*(p1 - p0)) / size)))
    s = np.linspace(0.0, 1.0, k + 1)[:, None]
    return p0 * (1 - s) + p1 * s


def project_to_wall(pieces, pts):
    """The nearest point of the wall pieces to each of ``pts`` (n, 2)."""
    pts = np.asarray(pts, float)
    best = np.full(len(pts), np.inf)
    out = pts.copy()
    for pc in pieces:
        if pc[0] == "arc":
            _, ch, cv, r, t0, t1 = pc
            d = pts - np.array([ch, cv])
            rel = np.mod(np.arctan2(d[:, 1], d[:, 0]) - t0, TWO_PI)
            span = t1 - t0
            # outside the arc's span the nearest point is the nearer end (in angle)
            th = t0 + np.where(rel <= span, rel, np.where(rel - span < TWO_PI - rel, span, 0.0))
            q = np.stack([ch + r * np.cos(th), cv + r * np.sin(th)], -1)
        else:
            _, p0, p1 = pc
            e = p1 - p0
            s = np.clip((pts - p0) @ e / (e @ e), 0.0, 1.0)
            q = p0 + s[:, None] * e
        dist = np.hypot(*(q - pts).T)
        better = dist < best
        best = np.where(better, dist, best)
        out[better] = q[better]
    return out


def _right_half(pieces):
    """The parts of the pieces with h >= 0 (arc pieces are split at the bottom, so whole arcs)."""
    out = []
    for pc in pieces:
        if pc[0] == "arc":
            _, ch, cv, r, t0, t1 = pc
            if ch + r * np.cos(0.5 * (t0 + t1)) > 0:
                out.append(pc)
            continue
        _, p0, p1 = pc
        if p0[0] < 0 and p1[0] < 0 or (p0[0] <= 0 and p1[0] <= 0):
            continue
        if p0[0] < 0:
            p0 = p0 + (p1 - p0) * (-p0[0] / (p1[0] - p0[0]))
        elif p1[0] < 0:
            p1 = p1 + (p0 - p1) * (-p1[0] / (p0[0] - p1[0]))
        out.append(("seg", p0, p1))
    return out


def _delaunay_ccw(pts):
    """The Delaunay triangles of ``pts`` (m, 3) turned counter-clockwise, twice their signed areas before the
    turn and their corners (m, 3, 2)."""
    tri = Delaunay(pts).simplices
    p = pts[tri]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1])
    return np.where((area2 < 0)[:, None], tri[:, [0, 2, 1]], tri), area2, p


def _p2_mesh(pts, tri, uniq, inv, mid, fs_ids, level, size) -> P2Mesh:
    """The P2 mesh of the triangles ``tri`` of ``pts``, their edges ``uniq`` (``inv``: each triangle side's
    edge, sides 01, 12, 20 in turn) with mid-nodes ``mid``; ``fs_ids`` the edges on the free surface (their
    end-mid-end triples ordered along it, each from its lower h)."""
    nodes = np.concatenate([pts, mid], 0)
    m = len(tri)
    tris6 = np.concatenate([tri, len(pts) + inv.reshape(3, m).T], 1)
    a, b = uniq[fs_ids, 0], uniq[fs_ids, 1]
    swap = pts[a, 0] > pts[b, 0]
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    fs_edges = np.stack([a, len(pts) + fs_ids, b], -1)
    fs_edges = fs_edges[np.argsort(nodes[fs_edges[:, 0], 0])]
    return P2Mesh(nodes=nodes, tris=tris6, fs_edges=fs_edges, level=level, size=size)


def liquid_mesh(sec: ConvexSection, level: float | None, size: float, half: bool = False) -> P2Mesh:
    """P2 mesh of {p in ``sec`` : v <= ``level``} with elements of about ``size`` (m); ``level`` None:
    the whole section (a full tank: no free surface, ``fs_edges`` empty, ``level`` its height).

    The free surface always has a node at h = 0. With ``half`` only the part h >= 0 is meshed
    (the meridian section of the container of revolution about h = 0), bounded by the axis.
    """
    full = level is None
    level, size = (float(sec.height) if full else float(level)), float(size)
    if not full and not (np.isfinite(level) and 0.0 < level < sec.height):
        raise TankmjError("level", f"must lie inside the section, in (0, {sec.height:g}) m, got {level:g}")
    if not (np.isfinite(size) and size > 0):
        raise TankmjError("mesh size", f"must be a positive length in m, got {size:g}")
    if full and half:
        raise TankmjError("level", "a full section is meshed whole (half = False)")
    w = float(sec.half_width(level)) if not full else 0.5 * sec.width
    if not full and w <= 1e-9 * sec.width:
        raise TankmjError("level", f"{level:g} m leaves no free surface in {sec.name}")
    pieces = _wall_pieces(sec, level)
    if half:
        pieces = _right_half(pieces)
    wall = np.concatenate([_sample_piece(p, size) for p in pieces], 0)
    k = max(1, int(np.ceil(w / size)))
    fs = np.stack([np.linspace(0.0 if half else -w, w, (1 if half else 2) * k + 1), np.full((1 if half else 2) * k + 1, level)], -1)
    parts = [wall] if full else [wall, fs]
    if half:
        ka = max(1, int(np.ceil(level / size)))
        parts.append(np.stack([np.zeros(ka + 1), np.linspace(0.0, level, ka + 1)], -1))
    # the waterline points of the wall pieces and of the free surface coincide up to round-off
    bnd = np.concatenate(parts, 0)
    bnd[:, 1] = np.where(np.abs(bnd[:, 1] - level) < 1e-9 * (1 + level), level, bnd[:, 1])
    bnd[:, 0] = np.where(np.abs(bnd[:, 0]) < 1e-12 * (1 + w), 0.0, bnd[:, 0])
    centre = np.array([0.25 * w, 0.6 * level]) if half else np.array([0.0, 0.5 * level])
    ang = np.mod(np.arctan2(bnd[:, 1] - centre[1], bnd[:, 0] - centre[0]) + np.pi / 2, TWO_PI)
    bnd = bnd[np.argsort(ang, kind="stable")]
    keep = np.ones(len(bnd), bool)
    keep[1:] = np.hypot(*np.diff(bnd, axis=0).T) > 1e-6 * size
    bnd = bnd[keep]
    if np.hypot(*(bnd[0] - bnd[-1])) <= 1e-6 * size:
        bnd = bnd[:-1]
    # interior: a triangular lattice, away from the boundary (dense boundary samples for the distance)
    lo, hi = bnd.min(0), bnd.max(0)
    dy = size * np.sqrt(3) / 2
    ys = np.arange(lo[1] + dy / 2, hi[1], dy)
    rows = []
    for j, y in enumerate(ys):
        off = 0.5 * size * (j % 2)
        xs = np.arange(np.floor(lo[0] / size) * size + off, hi[0], size)
        rows.append(np.stack([xs, np.full(len(xs), y)], -1))
    inner = np.concatenate(rows, 0) if rows else np.zeros((0, 2))
    if len(inner):
        e0, e1 = bnd, np.roll(bnd, -1, axis=0)
        # inside the (convex, CCW) boundary polygon: matplotlib's compiled point-in-polygon test, not an
        # (inner x boundary) array of cross products (gigabytes, minutes, for a thin film of liquid);
        # points on or near the boundary are dropped below anyway
        from matplotlib.path import Path as _Path

        inner = inner[_Path(bnd, closed=False).contains_points(inner)]
        s = np.linspace(0, 1, 9)[:-1, None, None]
        dense = (e0[None] * (1 - s) + e1[None] * s).reshape(-1, 2)
        dist, _ = cKDTree(dense).query(inner)
        inner = inner[dist > 0.45 * size]
    pts = np.concatenate([bnd, inner], 0)
    tri, area2, _ = _delaunay_ccw(pts)
    tri = tri[np.abs(area2) > 1e-10 * size * size]
    # P2: one node per edge
    ed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], 0)
    key = np.sort(ed, axis=1)
    uniq, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    mid = 0.5 * (pts[uniq[:, 0]] + pts[uniq[:, 1]])
    on_fs = (np.abs(pts[uniq[:, 0], 1] - level) < 1e-12) & (np.abs(pts[uniq[:, 1], 1] - level) < 1e-12) & (not full)
    on_axis = half & (pts[uniq[:, 0], 0] == 0.0) & (pts[uniq[:, 1], 0] == 0.0)
    wall_edge = (cnt == 1) & ~on_fs & ~on_axis
    mid[wall_edge] = project_to_wall(pieces, mid[wall_edge])
    return _p2_mesh(pts, tri, uniq, inv, mid, np.nonzero((cnt == 1) & on_fs)[0], level, size)


def _sample_ring(ring: np.ndarray, size: float) -> np.ndarray:
    """The closed polyline ``ring`` (k, 2; last point not repeated) with points added along each edge at a
    spacing of at most ``size`` (its own points kept: corners stay corners)."""
    out = []
    for a, b in zip(ring, np.roll(ring, -1, axis=0)):
        k = max(1, int(np.ceil(np.hypot(*(b - a)) / size)))
        s = np.linspace(0.0, 1.0, k + 1)[:-1, None]
        out.append(a * (1 - s) + b * s)
    return np.concatenate(out, 0)


def polygon_liquid_mesh(region, level: float, size: float) -> P2Mesh:
    """P2 mesh of a polygonal liquid region (a shapely ``Polygon`` in (h, v), possibly non-convex, with
    holes; its top edges on ``v = level`` are the free surface) with elements of about ``size`` (m).

    The boundary is sampled at spacing ``size`` (its vertices kept), a triangular lattice fills the inside
    (points farther than ``0.45 size`` from the boundary), ``scipy.spatial.Delaunay`` triangulates all of
    them, and the triangles whose centroid lies outside the region (the convex hull's, across a concave
    corner or a hole) are dropped. The kept triangles must cover the region's area (to 1e-9): where they do
    not (a Delaunay edge crossing the boundary), the boundary is sampled finer, up to 4 times, else an
    error. The walls are straight (a polygon): the edge nodes stay at the edges' middles."""
    import shapely
    from shapely.geometry import Polygon

    if not isinstance(region, Polygon) or region.is_empty or region.area <= 0:
        raise TankmjError("section", f"the liquid region must be one polygon of positive area, got {region.geom_type}")
    level, size = float(level), float(size)
    if not (np.isfinite(size) and size > 0):
        raise TankmjError("mesh size", f"must be a positive length in m, got {size:g}")
    rings = [np.asarray(region.exterior.coords)[:-1]] + [np.asarray(r.coords)[:-1] for r in region.interiors]
    tol_v = 1e-9 * (1.0 + abs(level))
    for bsize in (size, size / 2, size / 4, size / 8):
        bnd = np.concatenate([_sample_ring(r, bsize) for r in rings], 0)
        bnd[:, 1] = np.where(np.abs(bnd[:, 1] - level) < tol_v, level, bnd[:, 1])
        # points closer than a round-off of the size are one (Delaunay would leave one of them unused)
        _, first = np.unique(np.round(bnd / (1e-7 * size)), axis=0, return_index=True)
        bnd = bnd[np.sort(first)]
        lo, hi = bnd.min(0), bnd.max(0)
        dy = size * np.sqrt(3) / 2
        rows = []
        for j, y in enumerate(np.arange(lo[1] + dy / 2, hi[1], dy)):
            xs = np.arange(np.floor(lo[0] / size) * size + 0.5 * size * (j % 2), hi[0], size)
            rows.append(np.stack([xs, np.full(len(xs), y)], -1))
        inner = np.concatenate(rows, 0) if rows else np.zeros((0, 2))
        if len(inner):
            inner = inner[shapely.contains_xy(region, inner[:, 0], inner[:, 1])]
        if len(inner):
            dense = np.concatenate([_sample_ring(r, bsize / 8) for r in rings], 0)
            dist, _ = cKDTree(dense).query(inner)
            inner = inner[dist > 0.45 * size]
        pts = np.concatenate([bnd, inner], 0)
        tri, area2, p = _delaunay_ccw(pts)
        keep = np.abs(area2) > 1e-10 * size * size
        cen = p.mean(1)
        keep &= shapely.contains_xy(region, cen[:, 0], cen[:, 1])
        tri, a = tri[keep], 0.5 * np.abs(area2[keep])
        if abs(a.sum() - region.area) <= 1e-9 * region.area:
            break
    else:
        raise TankmjError("section", f"could not mesh the liquid region (area {region.area:g} m^2) to its boundary")
    used = np.unique(tri)  # the points some kept triangle uses, renumbered
    ren = np.full(len(pts), -1)
    ren[used] = np.arange(len(used))
    pts, tri = pts[used], ren[tri]
    ed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], 0)
    key = np.sort(ed, axis=1)
    uniq, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    mid = 0.5 * (pts[uniq[:, 0]] + pts[uniq[:, 1]])
    on_fs = (pts[uniq[:, 0], 1] == level) & (pts[uniq[:, 1], 1] == level) & (cnt == 1)
    return _p2_mesh(pts, tri, uniq, inv, mid, np.nonzero(on_fs)[0], level, size)
