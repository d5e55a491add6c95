"""A tank from a triangle mesh (STL, OBJ, PLY, OFF: a tank builder's CAD export), placed in the tank frame.

**Placement** (docs/mesh_tanks.md). The file's numbers are scaled by ``units`` (default metres), its axes
turned so that its ``forward`` axis (default ``+x``) is the tank frame's x and its ``up`` axis (default
``+z``) is z (y = z cross x, left), and, with ``origin = "tank"`` (default), moved so that the origin is the
tank frame's (DESIGN.md): x at the middle of the mesh's length, y and z at the lowest point of the
mid-length section (the middle of that section's lowest points, for a flat bottom). ``origin = "file"``
keeps the file's origin (after units and axes). The settings come from a design TOML with a ``[mesh]``
table, or from a sidecar ``FILE.toml`` beside ``FILE`` (e.g. ``tank.stl.toml``); without one, the defaults.

**Checks** on loading, each a one-line :class:`~tankmj.errors.TankmjError`:

- closed: every edge shared by exactly two faces (``trimesh.Trimesh.is_watertight``, after merging
  duplicate vertices) and one body (``body_count``);
- oriented: consistent winding (``is_winding_consistent``); an inside-out mesh (negative volume) is turned
  outside-out and says so in ``meta``;
- not self-intersecting, checked on sections: the mesh is cut by planes across each axis (``CHECK_PLANES``
  per axis, offset so that no vertex lies on one); on each, the cut's loops must be simple, must not cross
  one another, and their orientation must alternate with their nesting (outer boundaries counter-clockwise
  about the plane normal, holes clockwise). A self-intersection whose intersection curve meets one of those
  planes is found; one lying wholly between two planes (a small fold, a few facets wide) is not, nor is a
  surface touching itself without crossing (zero volume between).

**Symmetry.** The liquid table (:mod:`tankmj.liquid.table`) mirrors the lateral half (y -> -y), and the
fore-aft half (x -> -x) when the tank allows: :attr:`MeshTank.symmetric_y`, :attr:`MeshTank.symmetric_x`
compare the sections at ``SYMMETRY_STATIONS`` stations with their mirror images (the area of the symmetric
difference within ``SYMMETRY_TOL`` of the section's area).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh

from ..errors import TankmjError, check_keys
from . import meshclip

# shapely (the sections' polygons) is imported where it is used: a run of a tank of sections imports this
# module for MESH_SUFFIXES, and shapely's import costs ~0.1-0.2 s of a sweep worker's first run

#: the mesh formats read (trimesh's loaders)
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")
#: length units a mesh file may be in, metres per unit
UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "ft": 0.3048}
_AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0), "-z": (2, -1.0)}
MESH_KEYS = {"file", "units", "forward", "up", "origin", "name", "source"}
#: planes per axis of the self-intersection check
CHECK_PLANES = 12
#: stations (fractions of the length) whose sections are compared with their mirror images
SYMMETRY_STATIONS = (0.5, 0.3, 0.1, 0.02)
#: symmetric-difference area / section area below which a section counts as mirror-symmetric
SYMMETRY_TOL = 1e-4


@dataclass(frozen=True)
class MeshPlacement:
    """How a mesh file's coordinates become the tank frame's: p_tank = scale * R p_file - offset."""

    units: str = "m"
    forward: str = "+x"
    up: str = "+z"
    origin: str = "tank"  # "tank": re-origined to the tank frame; "file": the file's origin kept

    @classmethod
    def from_dict(cls, d: dict, where: str = "mesh") -> "MeshPlacement":
        vals = {}
        for k, allowed in (("units", tuple(UNITS)), ("forward", tuple(_AXES)), ("up", tuple(_AXES)),
                           ("origin", ("tank", "file"))):
            if k in d:
                v = d[k]
                if not isinstance(v, str) or v.strip().lower() not in allowed:
                    raise TankmjError(f"{where}.{k}", f"must be one of {', '.join(allowed)}, got {v!r}")
                vals[k] = v.strip().lower()
        p = cls(**vals)
        if _AXES[p.forward][0] == _AXES[p.up][0]:
            raise TankmjError(f"{where}.up", f"must be another axis than forward ({p.forward}), got {p.up}")
        return p

    def rotation(self) -> np.ndarray:
        """R (3, 3): rows are the tank frame's x, y, z axes in the file's coordinates."""
        def axis(name):
            i, s = _AXES[name]
            e = np.zeros(3)
            e[i] = s
            return e

        x, z = axis(self.forward), axis(self.up)
        return np.array([x, np.cross(z, x), z])


@dataclass(frozen=True)
class SectionLoops:
    """A plane cut of a closed mesh: its loops as 2D polygons in the plane's (a, b) coordinates, oriented
    counter-clockwise about the plane's normal for outer boundaries (``area`` > 0) and clockwise for holes."""

    loops: tuple  # of (k, 2) arrays, each a closed loop (last point not repeated)
    offset: float  # the plane's actual position (moved off the vertices by at most a round-off-sized amount)

    def polygons(self):
        """The cut as polygons with holes (nesting by containment): a shapely MultiPolygon."""
        import shapely
        from shapely.geometry import Polygon

        rings = [Polygon(lp) for lp in self.loops if len(lp) >= 3]
        geom = shapely.MultiPolygon()
        for r in sorted(rings, key=lambda g: -g.area):  # outer first; a ring inside an odd number is a hole
            geom = geom.symmetric_difference(r)
        if isinstance(geom, Polygon):
            geom = shapely.MultiPolygon([geom])
        return geom


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


class MeshTank:
    """A closed, consistently oriented triangle mesh as a tank, in the tank frame (m)."""

    def __init__(self, mesh: trimesh.Trimesh, *, name: str = "mesh", placement: MeshPlacement = MeshPlacement(),
                 meta: dict | None = None, check: bool = True):
        self.name = name
        self.placement = placement
        self.meta = dict(meta or {})
        mesh = mesh.copy()
        if check:
            _check_closed(mesh, name)
        if mesh.volume < 0:
            mesh.invert()
            self.meta["inverted"] = "the file's faces pointed inwards; turned outside-out"
        R = placement.rotation()
        V = np.asarray(mesh.vertices, float) @ R.T * UNITS[placement.units]
        mesh = trimesh.Trimesh(V, np.asarray(mesh.faces), process=False)
        if placement.origin == "tank":
            off = _tank_origin(mesh)
            mesh.apply_translation(-off)
            self.meta["moved_by_m"] = (-off).tolist()
        self._mesh = mesh
        if check:
            _check_self_intersection(self, name)
        self.bulkheads: tuple = ()
        self.baffles: tuple = ()
        lo, hi = mesh.bounds
        self.L = float(hi[0] - lo[0])
        self.H = float(hi[2] - lo[2])
        self.x_range = (float(lo[0]), float(hi[0]))

    # --- geometry ----------------------------------------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        return self._mesh.vertices

    @property
    def faces(self) -> np.ndarray:
        return self._mesh.faces

    @cached_property
    def triangles(self) -> np.ndarray:
        """(m, 3, 3) C-contiguous vertex coordinates of every face (m), outward counter-clockwise."""
        return np.ascontiguousarray(self._mesh.triangles, float)

    @cached_property
    def face_adjacency(self) -> tuple[np.ndarray, np.ndarray]:
        """(pairs of faces sharing an edge (k, 2), that edge's two vertices (k, 2)), int64."""
        return (np.ascontiguousarray(self._mesh.face_adjacency, np.int64),
                np.ascontiguousarray(self._mesh.face_adjacency_edges, np.int64))

    def mesh(self, n_around: int | None = None, n_along: int | None = None) -> trimesh.Trimesh:
        """The tank's mesh in the tank frame (a copy). With the arguments of :meth:`Tank.mesh
        <tankmj.tank.tank3d.Tank.mesh>` (a log's drawn tank), a drawing of at most about 2 n_around n_along
        faces: the mesh itself if it has no more, else its vertices clustered on a grid (:func:`cluster`),
        which draws the shape but is not the closed surface the liquid is solved in."""
        if n_around is None or n_along is None or len(self.faces) <= 2 * n_around * n_along:
            return self._mesh.copy()
        return cluster(self._mesh, 2 * n_around * n_along)

    @cached_property
    def _moments(self) -> np.ndarray:
        mom, _ = meshclip.clip_moments(self.triangles, np.array([0.0, 0.0, 1.0]), float(self._mesh.bounds[1, 2]) + 1.0)
        return mom

    @property
    def volume(self) -> float:
        """Enclosed volume (m^3)."""
        return float(self._moments[0])

    @property
    def centroid(self) -> np.ndarray:
        return self._moments[1:4] / self._moments[0]

    @property
    def surface_area(self) -> float:
        """Wall area (m^2)."""
        return float(self._mesh.area)

    @property
    def dimensions(self) -> dict:
        """Overall length, width and height (m)."""
        e = self._mesh.extents
        return {"length_m": float(e[0]), "width_m": float(e[1]), "height_m": float(e[2])}

    @property
    def compartment_ranges(self) -> list:
        return [self.x_range]

    def compartment(self, x0: float, x1: float) -> "MeshTank":
        """The whole tank (a mesh tank is one compartment: bulkheads are not supported)."""
        if abs(x0 - self.x_range[0]) > 1e-9 or abs(x1 - self.x_range[1]) > 1e-9:
            raise TankmjError("bulkheads_m", f"a mesh tank ({self.name}) is one compartment; bulkheads are not supported")
        return self

    @cached_property
    def geometry_hash(self) -> str:
        """SHA-256 (hex) of the placed mesh (vertex coordinates and faces): the shape, not the name."""
        h = hashlib.sha256(b"mesh-tank-1\0")
        h.update(np.ascontiguousarray(self._mesh.vertices, "<f8").tobytes())
        h.update(np.ascontiguousarray(self._mesh.faces, "<i8").tobytes())
        return h.hexdigest()

    # --- sections ----------------------------------------------------------------------------------
    def section(self, axis: int, at: float) -> SectionLoops:
        """The cut of the mesh by the plane {p[axis] = at}, in the plane's coordinates (a, b) = the other two
        axes in cyclic order (axis x: (y, z); y: (z, x); z: (x, y)), loops oriented about +axis."""
        return mesh_section(self._mesh, axis, at)

    def roll_section(self, x: float = 0.0):
        """The roll-plane section at station x as polygons in (y, z)."""
        return self.section(0, x).polygons()

    def centre_section(self, y: float = 0.0):
        """The longitudinal section in the plane y as polygons in (x, z) (the cut's (z, x) swapped)."""
        s = self.section(1, y)
        return SectionLoops(tuple(lp[::-1, ::-1] for lp in s.loops), s.offset).polygons()

    def _mirror_error(self, axis: int) -> float:
        """Largest symmetric-difference area / area of the sections at SYMMETRY_STATIONS and their mirror
        images in the plane {p[axis] = 0} (axis 1: sections across x mirrored in y; axis 0: the sections
        at +-x compared)."""
        import shapely.affinity

        lo, hi = self._mesh.bounds
        worst = 0.0
        for s in SYMMETRY_STATIONS:
            if axis == 1:
                x = lo[0] + s * (hi[0] - lo[0])
                a = self.roll_section(x)
                b = shapely.affinity.scale(a, xfact=-1.0, origin=(0.0, 0.0))
            else:
                x = s * min(-lo[0], hi[0])
                a, b = self.roll_section(x), self.roll_section(-x)
            if a.area <= 0:
                continue
            worst = max(worst, float(a.symmetric_difference(b).area / a.area))
        return worst

    @cached_property
    def symmetric_y(self) -> bool:
        """Whether the tank is its own mirror image in y (the centre plane y = 0), to SYMMETRY_TOL."""
        return self._mirror_error(1) <= SYMMETRY_TOL

    @cached_property
    def symmetric_x(self) -> bool:
        """Whether the tank is its own mirror image in x (the mid-length plane x = 0), to SYMMETRY_TOL."""
        return self._mirror_error(0) <= SYMMETRY_TOL

    def summary(self) -> dict:
        d = {"name": self.name, "volume_m3": self.volume, "surface_area_m2": self.surface_area, **self.dimensions,
             "faces": int(len(self.faces)), "vertices": int(len(self.vertices)),
             "placement": {"units": self.placement.units, "forward": self.placement.forward, "up": self.placement.up,
                           "origin": self.placement.origin},
             "symmetric_y": self.symmetric_y, "symmetric_x": self.symmetric_x}
        d.update(self.meta)
        return d


def cluster(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """A drawing of ``mesh`` with at most about ``max_faces`` faces: vertices merged per cell of a cubic grid
    (their mean), faces that collapse dropped; the grid is coarsened until the count fits."""
    V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
    h = float(np.sqrt(mesh.area / max(max_faces, 1)))
    for _ in range(30):
        key = np.floor((V - V.min(0)) / h).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.ravel()
        G = inv[F]
        keep = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])
        G = np.unique(G[keep], axis=0)
        if len(G) <= max_faces:
            W = np.zeros((inv.max() + 1, 3))
            np.add.at(W, inv, V)
            W /= np.bincount(inv)[:, None]
            return trimesh.Trimesh(W, G, process=False)
        h *= 1.25
    return mesh.copy()


# --- cutting a closed mesh by a plane ---------------------------------------------------------------

def mesh_section(mesh: trimesh.Trimesh, axis: int, at: float) -> SectionLoops:
    """The loops of the cut {p[axis] = at} of a closed, consistently oriented mesh (see :class:`SectionLoops`).

    Every crossed edge gives one point (so neighbouring faces share it exactly) and every crossed face one
    directed segment between its two crossed edges; on a closed oriented surface they chain into closed
    loops. The plane is moved off any vertex by a few round-offs of the mesh's size."""
    V = np.asarray(mesh.vertices, float)
    E = mesh.edges_unique
    FE = mesh.faces_unique_edges  # (m, 3): edge of (v0 v1), (v1 v2), (v2 v0)
    scale = float(np.max(mesh.extents)) or 1.0
    at = float(at)
    for k in range(40):  # off the vertices
        d = V[:, axis] - at
        if not np.any(np.abs(d) <= 1e-12 * scale):
            break
        at += 1e-9 * scale * (k + 1) * (-1) ** k
    F = mesh.faces
    below = d[F] < 0  # (m, 3)
    nb = below.sum(1)
    cut = (nb == 1) | (nb == 2)
    if not cut.any():
        return SectionLoops((), at)
    e0, e1 = V[E[:, 0]], V[E[:, 1]]
    d0, d1 = d[E[:, 0]], d[E[:, 1]]
    with np.errstate(divide="ignore", invalid="ignore"):  # (edges that do not cross: never used)
        t = d0 / (d0 - d1)
        P = e0 + (e1 - e0) * t[:, None]
    fi = np.nonzero(cut)[0]
    b = below[fi]
    # the special vertex: the single one below (nb == 1) or the single one above (nb == 2)
    special = np.where(nb[fi] == 1, np.argmax(b, 1), np.argmax(~b, 1))
    # the face's edges from its special vertex s: (s, s+1) is edge index s, (s+2, s) is edge index s+2
    ea = FE[fi, special]  # edge s -> s+1
    ec = FE[fi, (special + 2) % 3]  # edge s+2 -> s
    # wall edge on the plane: below-vertex case (A inside): pAB -> pAC, i.e. edge (s, s+1) -> edge (s+2, s);
    # above-vertex case (A outside): pCA -> pAB, i.e. edge (s+2, s) -> edge (s, s+1). Loops run the wall's
    # way reversed (the way a cap of the part below the plane runs: counter-clockwise about +axis).
    start = np.where(nb[fi] == 1, ec, ea)
    end = np.where(nb[fi] == 1, ea, ec)
    nxt = dict(zip(start.tolist(), end.tolist()))
    ia, ib = [(axis + 1) % 3, (axis + 2) % 3]
    loops, seen = [], set()
    for s0 in nxt:
        if s0 in seen:
            continue
        lp, s = [], s0
        while s not in seen:
            seen.add(s)
            lp.append(s)
            s = nxt.get(s)
            if s is None:
                raise TankmjError("mesh", "is not closed: a plane cut of it has an open curve")
        loops.append(P[lp][:, [ia, ib]])
    return SectionLoops(tuple(loops), at)


# --- loading and checks -----------------------------------------------------------------------------

def _check_closed(mesh: trimesh.Trimesh, name: str):
    if len(mesh.faces) < 4:
        raise TankmjError("mesh", f"{name}: has {len(mesh.faces)} faces; a closed tank surface needs at least 4")
    if not np.all(np.isfinite(mesh.vertices)):
        raise TankmjError("mesh", f"{name}: has vertices that are not finite numbers")
    if not mesh.is_watertight:
        counts = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
        n_open, n_many = int(np.sum(counts == 1)), int(np.sum(counts > 2))
        raise TankmjError("mesh", f"{name}: is not closed (watertight): {n_open} edges belong to one face only and "
                                  f"{n_many} to more than two; a tank must be one closed surface")
    if not mesh.is_winding_consistent:
        raise TankmjError("mesh", f"{name}: faces are not consistently oriented (neighbouring faces wind opposite ways)")
    if mesh.body_count != 1:
        raise TankmjError("mesh", f"{name}: has {mesh.body_count} separate bodies; a tank is one closed surface")
    if abs(mesh.volume) <= 1e-12 * float(np.max(mesh.extents)) ** 3:
        raise TankmjError("mesh", f"{name}: encloses no volume")


def _check_self_intersection(tank: MeshTank, name: str):
    """Sections across each axis (CHECK_PLANES each): simple loops that do not cross, oriented as nested."""
    import shapely
    from shapely.geometry import Polygon

    lo, hi = tank._mesh.bounds
    for axis in range(3):
        for s in (np.arange(CHECK_PLANES) + 0.5) / CHECK_PLANES:
            at = lo[axis] + s * (hi[axis] - lo[axis])
            sec = tank.section(axis, at)
            rings = [shapely.LinearRing(lp) for lp in sec.loops if len(lp) >= 3]
            where = f"{'xyz'[axis]} = {sec.offset:.6g} m"
            for r in rings:
                if not r.is_simple:
                    raise TankmjError("mesh", f"{name}: intersects itself (its cut at {where} crosses itself)")
            if len(rings) > 1:
                tree = shapely.STRtree(rings)
                for i, j in zip(*tree.query(rings, predicate="intersects")):
                    if i < j:
                        raise TankmjError("mesh", f"{name}: intersects itself (two loops of its cut at {where} cross)")
            polys = [Polygon(lp) for lp in sec.loops if len(lp) >= 3]
            areas = [_signed_area(lp) for lp in sec.loops if len(lp) >= 3]
            for i, (p, a) in enumerate(zip(polys, areas)):
                depth = sum(1 for j, q in enumerate(polys) if j != i and q.contains(p.representative_point())
                            and abs(areas[j]) > abs(a))
                if (a > 0) != (depth % 2 == 0):
                    raise TankmjError("mesh", f"{name}: intersects itself or holds an inverted shell (a loop of its cut "
                                              f"at {where} is oriented against its nesting)")


def _tank_origin(mesh: trimesh.Trimesh) -> np.ndarray:
    """The tank frame's origin in the mesh's coordinates: x the middle of the length, (y, z) the lowest point of
    the mid-length section (the middle of its lowest points)."""
    lo, hi = mesh.bounds
    x0 = 0.5 * (lo[0] + hi[0])
    sec = mesh_section(mesh, 0, x0)
    if not sec.loops:
        raise TankmjError("mesh", "has no section at mid-length (the mesh is not one body along x)")
    pts = np.concatenate(sec.loops)  # (y, z)
    z0 = float(pts[:, 1].min())
    tol = 1e-6 * max(float(np.max(mesh.extents)), 1e-9)
    low = pts[pts[:, 1] <= z0 + tol, 0]
    return np.array([x0, 0.5 * (low.min() + low.max()), z0])


@dataclass(frozen=True)
class MeshSource:
    """Where a mesh tank came from: the mesh file, its placement, a name and a provenance line."""

    file: Path
    placement: MeshPlacement = field(default_factory=MeshPlacement)
    name: str = ""
    source: str = ""


def mesh_source_from_dict(d: dict, base: Path, where: str = "mesh") -> MeshSource:
    """A :class:`MeshSource` from a ``[mesh]`` table (``file`` relative to ``base``)."""
    if not isinstance(d, dict):
        raise TankmjError(where, f"must be a table such as {{file = \"tank.stl\"}}, got {d!r:.60}")
    check_keys(d, MESH_KEYS, where)
    f = d.get("file")
    if not isinstance(f, str) or not f.lower().endswith(MESH_SUFFIXES):
        raise TankmjError(f"{where}.file", f"must be a mesh file ({', '.join(MESH_SUFFIXES)}), got {f!r}")
    p = Path(f)
    p = p if p.is_absolute() else base / p
    for k in ("name", "source"):
        if k in d and not isinstance(d[k], str):
            raise TankmjError(f"{where}.{k}", f"must be a string, got {d[k]!r}")
    return MeshSource(p, MeshPlacement.from_dict(d, where), d.get("name", ""), d.get("source", ""))


def sidecar(path: Path) -> Path:
    """The optional settings file of a mesh file: ``FILE.toml`` beside ``FILE`` (``tank.stl.toml``)."""
    return path.with_name(path.name + ".toml")


def load_mesh_tank(path: str | Path) -> MeshTank:
    """A tank from a mesh file (its sidecar ``FILE.toml``'s ``[mesh]`` settings, if there is one)."""
    path = Path(path)
    sc = sidecar(path)
    if sc.is_file():
        from ..io import read_toml

        data = read_toml(sc, "mesh settings")
        d = dict(data.get("mesh", data))
        d.setdefault("file", path.name)
        src = mesh_source_from_dict(d, path.parent, f"{sc.name}: mesh")
        if src.file.resolve() != path.resolve():
            raise TankmjError(f"{sc.name}: mesh.file", f"names {src.file}, not the mesh it sits beside ({path.name})")
    else:
        src = MeshSource(path)
    return mesh_tank(src)


def mesh_tank(src: MeshSource) -> MeshTank:
    """Read, check and place the mesh of ``src``."""
    path = src.file
    if not path.is_file():
        raise TankmjError("mesh", f"file {path} does not exist")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise TankmjError("mesh", f"file must end in {', '.join(MESH_SUFFIXES)}, got {path.name!r}")
    try:
        mesh = trimesh.load_mesh(path, process=True)
    except Exception as e:  # a damaged or foreign file: trimesh raises many kinds
        raise TankmjError("mesh", f"cannot read {path.name} as a triangle mesh ({type(e).__name__}: {e})") from None
    if isinstance(mesh, trimesh.Scene):
        geoms = list(mesh.geometry.values())
        if len(geoms) != 1:
            raise TankmjError("mesh", f"{path.name} holds {len(geoms)} meshes; a tank is one closed surface")
        mesh = geoms[0]
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise TankmjError("mesh", f"{path.name} holds no triangle faces")
    meta = {"mesh_file": str(path), "source": src.source or f"mesh file {path.name}"}
    return MeshTank(mesh, name=src.name or path.stem, placement=src.placement, meta=meta)


def is_mesh_path(spec: str) -> bool:
    return str(spec).lower().endswith(MESH_SUFFIXES)


def describe_roll(tank) -> str:
    """A short description of a tank's cross-section, for printing."""
    if isinstance(tank, MeshTank):
        return f"mesh, {len(tank.faces)} faces"
    return tank.roll.name
