"""Plane convex sections bounded by circular arcs and straight segments.

One type, :class:`ConvexSection`, serves every section of the thesis: the
generic longitudinal section of eight circular arcs (eqs. 2.1-2.18, built in
:mod:`tankmj.tank.arcs`), and the roll-plane sections (circular, modified oval,
Kang's generic arcs [30], rectangular). Coordinates are ``(h, v)``: ``h``
horizontal (x of the pitch plane or y of the roll plane), ``v`` vertical with
the bottom of the section at ``v = 0``; every section is symmetric about
``h = 0``. The boundary runs counter-clockwise.

The liquid model needs, for thousands of cutting lines at once, the area and
the first and second moments of the part of the section below a line
``a . p <= b`` (the free surface in one slice of the tank, chapter 3). They are
computed exactly with Green's theorem: the clipped boundary is a set of arc
pieces, segment pieces and one chord, and each moment is a contour integral
of a polynomial. Along an arc the integrand is a trigonometric polynomial of
degree <= 4 whose Fourier coefficients are fixed per arc, so a clipped arc
costs two evaluations of its antiderivative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import TankmjError
from . import kernels

TWO_PI = 2.0 * np.pi
# Moments returned by clip(): area, int h dA, int v dA, int h^2 dA, int v^2 dA, int h v dA.
MOMENT_NAMES = ("A", "Sh", "Sv", "Jhh", "Jvv", "Jhv")
_K = np.arange(1, 5)  # Fourier orders used along arcs (integrands have degree <= 4)


def _merge_arcs(arcs):
    """Join consecutive arcs of one circle (including across the start of the list)."""
    out = []
    for a in arcs:
        a = list(map(float, a))
        if out and _same_circle(out[-1], a) and abs(out[-1][4] - a[3]) < 1e-9:
            out[-1][4] = a[4]
        else:
            out.append(a)
    if len(out) > 1 and _same_circle(out[-1], out[0]):
        gap = np.mod(out[0][3] - out[-1][4], TWO_PI)
        if min(gap, TWO_PI - gap) < 1e-9:
            first = out.pop(0)
            out[-1][4] = out[-1][4] + (first[4] - first[3])
    return out


def _same_circle(a, b):
    return abs(a[0] - b[0]) < 1e-12 and abs(a[1] - b[1]) < 1e-12 and abs(a[2] - b[2]) < 1e-12


@dataclass(frozen=True)
class _Arcs:
    ch: np.ndarray
    cv: np.ndarray
    r: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    W: np.ndarray  # (m, 9, 6): antiderivative = trig_basis(theta) @ W[m]

    @classmethod
    def build(cls, arcs):
        a = np.array(arcs, float).reshape(-1, 5)
        ch, cv, r, t0, t1 = a.T
        n = 16
        f = kernels.arc_integrands(np.ascontiguousarray(a), n)  # (m, n, 6) at theta = 2 pi i / n
        F = np.fft.rfft(f, axis=1) / n
        coef0 = F[:, 0, :].real
        alpha = 2.0 * F[:, 1:5, :].real  # f = coef0 + sum alpha_k cos k t + beta_k sin k t
        beta = -2.0 * F[:, 1:5, :].imag
        k = _K[None, :, None]
        # antiderivative: coef0 t + sum alpha_k/k sin k t - beta_k/k cos k t
        W = np.concatenate([coef0[:, None, :], alpha / k, -beta / k], axis=1)
        return cls(ch, cv, r, t0, t1, W)


class ConvexSection:
    """A closed convex curve of arcs and segments, CCW, symmetric about h = 0, bottom at v = 0.

    ``arcs``: rows (ch, cv, R, theta0, theta1) with theta1 > theta0 (rad);
    ``segments``: rows (h0, v0, h1, v1). Arcs are split at multiples of pi/2 so
    that every piece is monotone in h and v. ``junctions`` are the points where
    the curvature of the boundary jumps (the liquid solver splits its
    integration there).
    """

    def __init__(self, arcs, segments, name: str = "section", junctions=None):
        self.name = name
        split = []
        for ch, cv, r, t0, t1 in arcs:
            if t1 - t0 <= 1e-15:
                continue
            cuts = np.arange(np.ceil(t0 / (np.pi / 2) + 1e-12), np.floor(t1 / (np.pi / 2) - 1e-12) + 1) * (np.pi / 2)
            edges = [t0, *[c for c in cuts if t0 < c < t1], t1]
            split += [(ch, cv, r, a, b) for a, b in zip(edges[:-1], edges[1:])]
        self.arcs = _Arcs.build(split) if split else None
        merged = _merge_arcs([a for a in arcs if a[4] - a[3] > 1e-15])
        segs = [s for s in segments if np.hypot(s[2] - s[0], s[3] - s[1]) > 1e-15]
        self.segs = np.array(segs, float).reshape(-1, 4)
        pts = []
        if self.arcs is not None:
            A = self.arcs
            for t in (A.t0, A.t1):
                pts.append(np.stack([A.ch + A.r * np.cos(t), A.cv + A.r * np.sin(t)], -1))
        pts.append(self.segs[:, :2])
        pts.append(self.segs[:, 2:])
        self._points = np.concatenate(pts, 0)
        self.junctions = np.zeros((0, 2)) if junctions is None else np.array(junctions, float).reshape(-1, 2)
        self.hmin, self.hmax = self._points[:, 0].min(), self._points[:, 0].max()
        self.vmin, self.vmax = self._points[:, 1].min(), self._points[:, 1].max()
        # Arcs for moments and clipping, merged where one circle continues. An arc of a huge radius
        # (a nearly flat bottom or top) is integrated by Gauss quadrature along its short span: its
        # Fourier antiderivative would carry terms of order R^4 that cancel to a small result.
        big = 20.0 * max(self.hmax - self.hmin, self.vmax - self.vmin)
        self._arc_groups = []
        for gauss in (False, True):
            grp = [a for a in merged if (a[2] > big) == gauss]
            if grp:
                self._arc_groups.append((_Arcs.build(grp), gauss))
        self.centroid = np.zeros(2)
        self._full = np.zeros(6)
        if abs(self.vmin) > 1e-9 or abs(self.hmin + self.hmax) > 1e-9:
            raise TankmjError(name, "internal: section must have its bottom at v = 0 and be symmetric about h = 0")
        # the arrays of the compiled clip and support (tankmj.tank.kernels)
        rows, W, gstart, ggauss = [], [], [0], []
        for A, gauss in self._arc_groups:
            rows.append(np.stack([A.ch, A.cv, A.r, A.t0, A.t1], -1))
            W.append(A.W)
            gstart.append(gstart[-1] + len(A.r))
            ggauss.append(int(gauss))
        self._karcs = np.ascontiguousarray(np.concatenate(rows, 0) if rows else np.zeros((0, 5)))
        self._kW = np.ascontiguousarray(np.concatenate(W, 0) if W else np.zeros((0, 9, 6)))
        gstart, ggauss, segs = np.array(gstart, np.int64), np.array(ggauss, np.int64), np.ascontiguousarray(self.segs)
        ends = kernels.arc_ends(self._karcs, self._kW, ggauss, gstart)
        full = kernels.full_moments(ends[1], segs)
        self.area = float(full[0])
        self.centroid = np.array([full[1], full[2]]) / full[0]
        self._full = full
        self._build_chains()
        self._kclip = (np.ascontiguousarray(self._points, float), self._karcs, self._kW, gstart, ggauss, segs,
                       np.array(self.centroid, float), np.array(self._full, float),
                       float(max(self.width, self.height))) + ends

    def canonical(self) -> dict:
        """The curve as plain data (exact floats), name left out: equal for equal geometry, in any process.
        Arcs are the pieces split at multiples of pi/2, rows (ch, cv, R, theta0, theta1)."""
        A = self.arcs
        arcs = [] if A is None else np.stack([A.ch, A.cv, A.r, A.t0, A.t1], -1).tolist()
        return {"arcs": arcs, "segments": self.segs.tolist(), "junctions": self.junctions.tolist()}

    # --- basic properties -------------------------------------------------
    @property
    def width(self) -> float:
        return float(self.hmax - self.hmin)

    @property
    def height(self) -> float:
        return float(self.vmax - self.vmin)

    @property
    def perimeter(self) -> float:
        p = 0.0
        if self.arcs is not None:
            p += float(np.sum(self.arcs.r * (self.arcs.t1 - self.arcs.t0)))
        d = self.segs[:, 2:] - self.segs[:, :2]
        return p + float(np.sum(np.hypot(d[:, 0], d[:, 1])))

    def full_moments(self) -> np.ndarray:
        """(A, Sh, Sv, Jhh, Jvv, Jhv) of the whole section."""
        return self._full.copy()

    def end_piece_start(self) -> float:
        """Where the boundary pieces that reach the section's right end (h max) begin, the earlier of the
        lower and the upper chain's (h, m)."""
        return float(min(self._lower[3][-1], self._upper[3][-1]))

    # --- profiles as functions ------------------------------------------------
    def _build_chains(self):
        """Sort the boundary pieces into lower/upper chains (functions of h) and right/left (of v)."""
        lower, upper, right = [], [], []
        if self.arcs is not None:
            A = self.arcs
            for i in range(len(A.r)):
                tm = 0.5 * (A.t0[i] + A.t1[i])
                h0, h1 = sorted(A.ch[i] + A.r[i] * np.cos([A.t0[i], A.t1[i]]))
                v0, v1 = sorted(A.cv[i] + A.r[i] * np.sin([A.t0[i], A.t1[i]]))
                rec = (0, A.ch[i], A.cv[i], A.r[i])
                if np.sin(tm) < 0:
                    lower.append((h0, h1, *rec))
                else:
                    upper.append((h0, h1, *rec))
                if np.cos(tm) > 0:
                    right.append((v0, v1, *rec))
        for h0, v0, h1, v1 in self.segs:
            rec = (1, h0, v0, h1, v1)
            if h1 > h0 + 1e-15:
                lower.append((h0, h1, *rec))
            elif h1 < h0 - 1e-15:
                upper.append((h1, h0, *rec))
            if v1 > v0 + 1e-15 and max(h0, h1) > 0:
                right.append((v0, v1, *rec))
        self._lower, self._upper, self._right = (self._chain_table(c) for c in (lower, upper, right))

    @staticmethod
    def _chain_table(chain):
        """A chain as arrays: elementary intervals between piece ends, each mapped to its piece."""
        lo = np.array([r[0] for r in chain])
        hi = np.array([r[1] for r in chain])
        kind = np.array([r[2] for r in chain])
        par = np.array([list(r[3:]) + [0.0] * (4 - len(r[3:])) for r in chain], float)
        edges = np.unique(np.concatenate([lo, hi]))
        keep = np.concatenate([[True], np.diff(edges) > 1e-9])
        edges = edges[keep]
        mids = 0.5 * (edges[:-1] + edges[1:]) if len(edges) > 1 else edges
        dist = np.maximum(np.maximum(lo - mids[:, None], mids[:, None] - hi), 0.0)
        length = hi - lo
        # the containing piece, among several (round-off overlaps) the longest; else the nearest
        contained = dist <= 1e-12
        owner = np.where(
            contained.any(axis=1),
            np.argmin(np.where(contained, -length, np.inf), axis=1),
            np.argmin(dist, axis=1),
        )
        return (np.ascontiguousarray(edges, float), np.ascontiguousarray(kind[owner], np.int64),
                np.ascontiguousarray(par[owner], float), np.ascontiguousarray(lo[owner], float),
                np.ascontiguousarray(hi[owner], float))

    @staticmethod
    def _eval_chain(table, x, sign, along_v=False):
        """Evaluate a chain (value and derivative) at ``x`` (compiled: :func:`tankmj.tank.kernels.chain_eval`)."""
        x = np.asarray(x, float)
        v, d = kernels.chain_eval(*table, np.ascontiguousarray(x).ravel(), float(sign), bool(along_v))
        return v.reshape(x.shape), d.reshape(x.shape)

    def lower(self, h, deriv=False):
        """Bottom of the section at horizontal coordinate(s) ``h`` (and dv/dh if ``deriv``)."""
        v, d = self._eval_chain(self._lower, h, -1.0)
        return (v, d) if deriv else v

    def upper(self, h, deriv=False):
        """Top of the section at ``h`` (and dv/dh if ``deriv``)."""
        v, d = self._eval_chain(self._upper, h, +1.0)
        return (v, d) if deriv else v

    def half_width(self, v):
        """Half-width of the section at height(s) ``v`` above its bottom (0 outside [0, height])."""
        v = np.asarray(v, float)
        w, _ = self._eval_chain(self._right, v, +1.0, along_v=True)
        w = np.where((v < 0) | (v > self.height), 0.0, w)
        return np.nan_to_num(np.maximum(w, 0.0))

    def junction_h(self) -> np.ndarray:
        """Horizontal coordinates of every piece end (for splitting integrals along h)."""
        return np.unique(np.round(self._points[:, 0], 9))

    def polygon(self, n: int = 256) -> np.ndarray:
        """About ``n`` boundary points, CCW, starting at the bottom centre (for meshes and plots)."""
        per = self.perimeter / n
        pieces = []
        if self.arcs is not None:
            A = self.arcs
            for i in range(len(A.r)):
                k = max(2, int(np.ceil(A.r[i] * (A.t1[i] - A.t0[i]) / per)) + 1)
                t = np.linspace(A.t0[i], A.t1[i], k)
                p = np.stack([A.ch[i] + A.r[i] * np.cos(t), A.cv[i] + A.r[i] * np.sin(t)], -1)
                pieces.append(p)
        for h0, v0, h1, v1 in self.segs:
            k = max(2, int(np.ceil(np.hypot(h1 - h0, v1 - v0) / per)) + 1)
            s = np.linspace(0, 1, k)[:, None]
            pieces.append(np.array([h0, v0]) * (1 - s) + np.array([h1, v1]) * s)
        pts = np.concatenate([p[:-1] for p in pieces], 0)
        ang = np.arctan2(pts[:, 1] - self.centroid[1], pts[:, 0] - self.centroid[0])
        ang = np.mod(ang + np.pi / 2, TWO_PI)  # start at the bottom, CCW
        order = np.argsort(ang, kind="stable")
        pts = pts[order]
        keep = np.ones(len(pts), bool)
        keep[1:] = np.hypot(*(np.diff(pts, axis=0).T)) > 1e-12
        return pts[keep]

    # --- support and clipping ---------------------------------------------------
    def support(self, ah, av):
        """max over the section of ah*h + av*v, vectorised (compiled: :func:`tankmj.tank.kernels.support`)."""
        ah, av = np.broadcast_arrays(np.asarray(ah, float), np.asarray(av, float))
        out = kernels.support(np.ascontiguousarray(ah).ravel(), np.ascontiguousarray(av).ravel(), self._kclip[0],
                              self._karcs)
        return out.reshape(ah.shape) if ah.ndim else out[0]

    def support_point(self, ah: float, av: float):
        """A point of the section where ah*h + av*v is largest (scalar direction)."""
        pts = [self._points]
        for A, _ in self._arc_groups:
            phi = np.arctan2(av, ah)
            inside = np.mod(phi - A.t0, TWO_PI) <= (A.t1 - A.t0)
            apex = np.stack([A.ch + A.r * np.cos(phi), A.cv + A.r * np.sin(phi)], -1)[inside]
            pts.append(apex)
        P = np.concatenate(pts, 0)
        val = ah * P[:, 0] + av * P[:, 1]
        near = np.nonzero(val >= val.max() - 1e-12 * (1 + abs(val.max())))[0]
        return P[near[np.argmin(np.abs(P[near, 0]))]]  # ties (a flat side): nearest the centre line

    def clip(self, ah, av, b):
        """Moments of {p in section : ah*h + av*v <= b}, vectorised over the line arrays.

        Returns ``(moments, chord)``: moments of shape (n, 6) in the order of
        ``MOMENT_NAMES`` and the chord length (n,), the length of the free-surface
        line inside the section (d area / d b = chord / |a|). Compiled:
        :func:`tankmj.tank.kernels.clip` (the clipped boundary's arc pieces by their
        antiderivatives, or Gauss quadrature for huge radii, segment pieces and the chord
        by 3-point Gauss, exact for the polynomial integrands).
        """
        ah, av, b = (np.ascontiguousarray(np.atleast_1d(x), float).ravel() for x in np.broadcast_arrays(ah, av, b))
        return kernels.clip(ah, av, b, *self._kclip)


# --- roll-plane sections -------------------------------------------------------


def circular(diameter: float) -> ConvexSection:
    """Circle of ``diameter`` (m), bottom at v = 0."""
    if not (np.isfinite(diameter) and diameter > 0):
        raise TankmjError("diameter", f"must be a positive length in m, got {diameter}")
    r = diameter / 2.0
    return ConvexSection([(0.0, r, r, -np.pi / 2, 3 * np.pi / 2)], [], name=f"circular D={diameter:g} m")


def rectangular(width: float, height: float) -> ConvexSection:
    """Rectangle ``width`` x ``height`` (m): the uniform lateral section of the 2D model (section 2.2.2)."""
    for f, x in (("width", width), ("height", height)):
        if not (np.isfinite(x) and x > 0):
            raise TankmjError(f, f"must be a positive length in m, got {x}")
    w = width / 2.0
    segs = [(0, 0, w, 0), (w, 0, w, height), (w, height, -w, height), (-w, height, -w, 0), (-w, 0, 0, 0)]
    pts = [(w, 0), (w, height), (-w, height), (-w, 0)]
    return ConvexSection([], segs, name=f"rectangular {width:g} x {height:g} m", junctions=pts)


def modified_oval(width: float, height: float, side_radius: float) -> ConvexSection:
    """Modified oval of four arcs: top and bottom of one radius, two sides of ``side_radius`` (m).

    The top/bottom radius follows from tangency:
    R_tb = ((W/2 - r)^2 + H^2/4 - r^2) / (H - 2 r).
    """
    W, H, r = float(width), float(height), float(side_radius)
    for f, x in (("width", W), ("height", H), ("side_radius", r)):
        if not (np.isfinite(x) and x > 0):
            raise TankmjError(f, f"must be a positive length in m, got {x}")
    if not r < H / 2:
        raise TankmjError("side_radius", f"must be below height/2 = {H / 2:g} m, got {r:g}")
    if not r <= W / 2:
        raise TankmjError("side_radius", f"must be at most width/2 = {W / 2:g} m, got {r:g}")
    R = ((W / 2 - r) ** 2 + H * H / 4 - r * r) / (H - 2 * r)
    if R <= r:
        raise TankmjError("side_radius", "gives a top/bottom radius smaller than the side radius (width < height?)")
    # bottom arc: centre (0, R); side arc: centre (W/2 - r, H/2)
    cs = W / 2 - r
    ang = np.arctan2(H / 2 - R, cs)  # direction from bottom centre to side centre
    t_b = ang  # bottom arc ends where its normal points at the side centre
    arcs = [
        (0.0, R, R, -np.pi / 2, t_b),  # bottom right
        (cs, H / 2, r, t_b, -t_b),  # right side
        (0.0, H - R, R, -t_b, np.pi + t_b),  # top
        (-cs, H / 2, r, np.pi + t_b, np.pi - t_b),  # left side
        (0.0, R, R, np.pi - t_b, 3 * np.pi / 2),  # bottom left
    ]
    pts = [(cs + r * np.cos(t), H / 2 + r * np.sin(t)) for t in (t_b, -t_b)]
    pts += [(-x, y) for x, y in pts]
    return ConvexSection(arcs, [], name=f"modified oval {W:g} x {H:g} m, r={r:g} m", junctions=pts)
