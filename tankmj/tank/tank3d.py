"""The 3D tank: a longitudinal section swept with a roll-plane section scaled along x.

Thesis section 3.4.3, eqs. 3.21-3.28. At longitudinal station x the tank's
cross-section is the reference roll-plane section, scaled by
eps(x) = (Z_x2 - Z_x1) / H_roll (eq. 3.28, the local height over the height
of the reference section) and placed with its bottom on the longitudinal
section's lower contour Z_x1(x) (eq. 3.21). With ``scaling = "similar"`` the
section is scaled in both directions (eq. 3.27: radii and centre coordinates
times eps); ``"height"`` scales only its height, the constant-width lateral
section of the 2D pitch-plane model (section 2.2.2).

Tank frame (DESIGN.md): origin at the lowest point of the mid-length section
(the thesis's point 1), x forward, y left, z up.

Integrals along x are Gauss-Legendre on panels between the section's
junctions. Next to the ends x = +-L/2 the contour has a vertical tangent
(z ~ sqrt(L/2 - x)); there the panel is mapped with x = L/2 - t^2, which
makes the integrand smooth in t.
"""

from __future__ import annotations

import hashlib
import json
from functools import cached_property

import numpy as np
import trimesh

from ..errors import TankmjError
from . import kernels
from .section import ConvexSection

_GL_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def gauss_legendre(n: int):
    """Nodes and weights of n-point Gauss-Legendre on [0, 1]."""
    if n not in _GL_CACHE:
        x, w = np.polynomial.legendre.leggauss(n)
        _GL_CACHE[n] = ((x + 1) / 2, w / 2)
    return _GL_CACHE[n]


class Tank:
    """A tank of longitudinal section ``long`` (x, z) and roll-plane section ``roll`` (y, z)."""

    def __init__(self, long: ConvexSection, roll: ConvexSection, *, scaling: str = "similar", name: str = "tank", meta=None):
        if scaling not in ("similar", "height"):
            raise TankmjError("scaling", f"must be 'similar' or 'height', got {scaling!r}")
        self.long = long
        self.roll = roll
        self.scaling = scaling
        self.name = name
        self.meta = dict(meta or {})
        self.L = long.width
        self.H = long.height
        xs = long.junction_h()
        xs = xs[(xs > -self.L / 2 + 1e-9) & (xs < self.L / 2 - 1e-9)]
        self.breaks = np.unique(np.concatenate([[-self.L / 2, 0.0, self.L / 2], xs]))
        # panels from here to the end are mapped x = L/2 - t^2: the contour pieces that reach the
        # end (where it has a vertical tangent) start here, on both chains
        start = long.end_piece_start()
        self.map_from = float(self.breaks[np.searchsorted(self.breaks, start - 1e-9)])
        # compartments: bulkhead and baffle stations (x, m, tank frame), and the x extent
        # this object integrates over (the whole tank, or one compartment: :meth:`compartment`)
        self.bulkheads: tuple = ()
        self.baffles: tuple = ()
        self.x_range = (-self.L / 2, self.L / 2)

    def set_partitions(self, bulkheads=(), baffles=()):
        """Bulkhead and transverse-baffle stations (x, m, tank frame, strictly inside the tank, increasing)."""
        for key, xs in (("bulkheads_m", bulkheads), ("baffles_m", baffles)):
            xs = [float(x) for x in xs]
            if any(not (-self.L / 2 < x < self.L / 2) for x in xs) or any(b <= a for a, b in zip(xs, xs[1:])):
                raise TankmjError(key, f"must be increasing stations strictly inside the tank, (-{self.L / 2:g}, "
                                       f"{self.L / 2:g}) m, got {xs}")
        self.bulkheads = tuple(float(x) for x in bulkheads)
        self.baffles = tuple(float(x) for x in baffles)
        for k in ("geometry_hash",):
            self.__dict__.pop(k, None)
        return self

    @property
    def compartment_ranges(self) -> list:
        """(x0, x1) of each compartment, rear (x < 0) to front."""
        xs = [-self.L / 2, *self.bulkheads, self.L / 2]
        return list(zip(xs[:-1], xs[1:]))

    def bays(self, x0: float, x1: float) -> list:
        """(x0, x1) of the baffled bays of the compartment [x0, x1]."""
        xs = [x0, *[b for b in self.baffles if x0 < b < x1], x1]
        return list(zip(xs[:-1], xs[1:]))

    def compartment(self, x0: float, x1: float) -> "Tank":
        """This tank restricted to x0 <= x <= x1 (a compartment between bulkheads): every integral over x
        (volume, liquid moments, the solver's sample grid) runs over [x0, x1] only."""
        import copy

        c = copy.copy(self)
        for k in [k for k in c.__dict__ if k in ("_full_moments", "volume", "centroid", "surface_area", "geometry_hash",
                                                  "dimensions")]:
            c.__dict__.pop(k)
        c.x_range = (float(x0), float(x1))
        b = self.breaks[(self.breaks > x0) & (self.breaks < x1)]
        c.breaks = np.unique(np.concatenate([[x0, x1], b]))
        c.bulkheads, c.baffles = (), tuple(x for x in self.baffles if x0 < x < x1)
        c.name = f"{self.name}[{x0:g},{x1:g}]"
        return c

    # --- the profile along x ----------------------------------------------------------
    def profile(self, x):
        """(z_lo, z_hi, sy, sz) at stations x: contour bottom and top, lateral and vertical scale."""
        x = np.asarray(x, float)
        zl = self.long.lower(x)
        zh = self.long.upper(x)
        sz = np.maximum(zh - zl, 0.0) / self.roll.height
        sy = sz if self.scaling == "similar" else np.ones_like(sz)
        return zl, zh, sy, sz

    def panel_nodes(self, breaks, n: int, singular=()):
        """Quadrature nodes/weights on [-L/2, L/2] split at ``breaks``.

        Panels in the end zones (|x| >= map_from) are integrated in t with
        x = +-(L/2 - t^2) (vertical tangent of the contour at the ends). A panel
        end listed in ``singular`` (the free surface starts to touch the top or
        bottom of the slices there: moments ~ (x - x0)^(3/2)) is approached with
        a further quadratic map, p = p0 + (p1 - p0) s^2, which makes the integrand
        smooth; a panel singular at both ends is halved first.
        """
        t, w = gauss_legendre(n)
        return kernels.panel_nodes(np.asarray(self.breaks, float), np.ascontiguousarray(breaks, float).ravel(),
                                   np.ascontiguousarray(singular, float).ravel(), float(self.x_range[0]),
                                   float(self.x_range[1]), float(self.map_from), float(self.L), t, w)

    # --- whole-tank properties -----------------------------------------------------------
    @cached_property
    def _full_moments(self):
        """Volume, first moments (3) and second moments about the origin (xx, yy, zz, xy, xz, yz)."""
        x, w = self.panel_nodes([], 24)
        zl, _, sy, sz = self.profile(x)
        m = np.broadcast_to(self.roll.full_moments(), (len(x), 6))
        return integrate_slices(x, w, zl, sy, sz, m)

    @property
    def volume(self) -> float:
        """Tank volume (m^3)."""
        return float(self._full_moments[0])

    @property
    def centroid(self) -> np.ndarray:
        return self._full_moments[1:4] / self._full_moments[0]

    @cached_property
    def surface_area(self) -> float:
        """Wetted-wall area of the closed tank (m^2): swept surface plus flat end caps."""
        x, w = self.panel_nodes([], 24)
        zl, dzl = self.long.lower(x, deriv=True)
        zh, dzh = self.long.upper(x, deriv=True)
        H = self.roll.height
        sz = (zh - zl) / H
        dsz = (dzh - dzl) / H
        if self.scaling == "similar":
            sy, dsy = sz, dsz
        else:
            sy, dsy = np.ones_like(sz), np.zeros_like(sz)
        # boundary of the roll section: points (y', z') and tangents per unit parameter
        yq, zq, dyq, dzq, wq = self._roll_boundary_quadrature()
        A2 = dsy[:, None] * yq[None]
        A3 = dzl[:, None] + dsz[:, None] * zq[None]
        B2 = sy[:, None] * dyq[None]
        B3 = sz[:, None] * dzq[None]
        cross = np.sqrt((A2 * B3 - A3 * B2) ** 2 + B3**2 + B2**2)
        # d x has a singular Jacobian near the ends; w already carries 2 s ds so the product is finite
        lateral = float(np.sum(w[:, None] * wq[None] * cross))
        ends = 0.0
        for xe in (-self.L / 2, self.L / 2):
            _, _, sye, sze = self.profile(np.array([xe * (1 - 1e-15)]))
            ends += float(sye[0] * sze[0] * self.roll.area)
        return lateral + ends

    def _roll_boundary_quadrature(self, n=24):
        t, w = gauss_legendre(n)
        ys, zs, dys, dzs, ws = [], [], [], [], []
        A = self.roll.arcs
        if A is not None:
            for i in range(len(A.r)):
                th = A.t0[i] + (A.t1[i] - A.t0[i]) * t
                ys.append(A.ch[i] + A.r[i] * np.cos(th))
                zs.append(A.cv[i] + A.r[i] * np.sin(th))
                dys.append(-A.r[i] * np.sin(th))
                dzs.append(A.r[i] * np.cos(th))
                ws.append(w * (A.t1[i] - A.t0[i]))
        for h0, v0, h1, v1 in self.roll.segs:
            ys.append(h0 + (h1 - h0) * t)
            zs.append(v0 + (v1 - v0) * t)
            dys.append(np.full(n, h1 - h0))
            dzs.append(np.full(n, v1 - v0))
            ws.append(w)
        return tuple(np.concatenate(a) for a in (ys, zs, dys, dzs, ws))

    @property
    def dimensions(self) -> dict:
        """Overall length, width and height (m)."""
        x = np.linspace(-self.L / 2, self.L / 2, 2001)
        _, _, sy, _ = self.profile(x)
        return {"length_m": self.L, "width_m": float(np.max(sy) * self.roll.width), "height_m": self.H}

    # --- mesh ------------------------------------------------------------------------------
    def mesh(self, n_around: int = 128, n_along: int = 160) -> trimesh.Trimesh:
        """Watertight triangle mesh of the tank wall in the tank frame."""
        ring = self.roll.polygon(n_around)
        m = len(ring)
        half = self.L / 2
        # stations: dense near the ends (x = +-(L/2 - s^2)), uniform in the middle
        s = np.linspace(0.0, 1.0, n_along // 2 + 1)
        xr = half * (1 - (1 - s) ** 2)  # 0 .. L/2, dense at L/2
        xs = np.unique(np.concatenate([-xr, xr]))
        zl, zh, sy, sz = self.profile(xs)
        verts, faces = [], []
        idx = 0
        ring_ids = []
        for k, x in enumerate(xs):
            if sz[k] < 1e-6 or (k not in (0, len(xs) - 1) and sz[k] < 1e-4):
                if k not in (0, len(xs) - 1):
                    continue
                verts.append([[x, 0.0, zl[k]]])
                ring_ids.append(np.array([idx]))
                idx += 1
            else:
                p = np.column_stack([np.full(m, x), sy[k] * ring[:, 0], zl[k] + sz[k] * ring[:, 1]])
                verts.append(p)
                ring_ids.append(np.arange(idx, idx + m))
                idx += m
        for a, b in zip(ring_ids[:-1], ring_ids[1:]):
            if len(a) == 1 and len(b) == 1:
                continue
            if len(a) == 1:
                for j in range(m):
                    faces.append([a[0], b[(j + 1) % m], b[j]])
            elif len(b) == 1:
                for j in range(m):
                    faces.append([a[j], a[(j + 1) % m], b[0]])
            else:
                for j in range(m):
                    j1 = (j + 1) % m
                    faces.append([a[j], a[j1], b[j1]])
                    faces.append([a[j], b[j1], b[j]])
        # flat end caps
        for ids, sign in ((ring_ids[0], -1), (ring_ids[-1], +1)):
            if len(ids) == 1:
                continue
            ring_pts = np.concatenate(verts)[ids]
            c = ring_pts.mean(0)
            verts.append(c[None])
            ci = idx
            idx += 1
            for j in range(m):
                j1 = (j + 1) % m
                faces.append([ci, ids[j], ids[j1]] if sign > 0 else [ci, ids[j1], ids[j]])
        V = np.concatenate(verts)
        mesh = trimesh.Trimesh(V, np.array(faces), process=True)
        if mesh.volume < 0:
            mesh.invert()
        return mesh

    def canonical(self) -> dict:
        """What defines the tank's shape, as plain data (exact floats): the two sections and the scaling.
        The name and ``meta`` (provenance) are left out: two tanks of one shape have one description."""
        d = {"long": self.long.canonical(), "roll": self.roll.canonical(), "scaling": self.scaling}
        if self.x_range != (-self.L / 2, self.L / 2):  # a compartment
            d["x_range"] = list(self.x_range)
        if self.bulkheads or self.baffles:
            d["bulkheads"], d["baffles"] = list(self.bulkheads), list(self.baffles)
        return d

    @cached_property
    def geometry_hash(self) -> str:
        """SHA-256 (hex) of :meth:`canonical`: stable across processes and sessions, changed by any change of shape."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"), allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def summary(self) -> dict:
        d = {"name": self.name, "volume_m3": self.volume, "surface_area_m2": self.surface_area}
        d.update(self.dimensions)
        d["roll_section"] = self.roll.name
        d.update(self.meta)
        return d


def integrate_slices(x, w, zl, sy, sz, m):
    """Integrate reference-section moments ``m`` (n, 6) of slices at x into 3D moments.

    A slice's section is the reference section scaled (sy, sz) and lifted by zl:
    y = sy y', z = zl + sz z'. Returns (V, Mx, My, Mz, Sxx, Syy, Szz, Sxy, Sxz, Syz)
    where S are integrals of products of coordinates over the volume.
    """
    out = np.zeros(10)
    m = np.asarray(m, float)
    # writable contiguous copies: the array types the kernel is also compiled for inside level_moments (a
    # broadcast view is read-only, which numba would compile it for once more)
    kernels.slice_moments(*(np.array(np.broadcast_to(a, np.shape(x)), float) for a in (x, w, zl, sy, sz)),
                          *(np.ascontiguousarray(m[:, k]) for k in range(6)), out)
    return out
