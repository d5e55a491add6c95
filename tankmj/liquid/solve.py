"""Kineto-static liquid in a partly filled tank: the exact plane free surface.

Thesis chapter 3 (eqs. 3.1-3.20). The liquid moves as a rigid body at rest
in the tank; its free surface is a plane normal to the body force per unit
mass f = g_tank - a_tank (eq. 3.5: F_lx x + F_ly y + F_lz z = c0). With
u = -f/|f| the liquid occupies {p in tank : u . p <= c}, and c follows from
the liquid volume (fill ratio beta times the tank volume).

Unlike the thesis's pattern-by-pattern integration limits (sections 2.3,
3.4.3), every pattern is handled by one computation: the tank is cut into
slices normal to x; in each slice the liquid is the roll-plane section below
a line, whose area and first and second moments are exact (Green's theorem,
:meth:`tankmj.tank.section.ConvexSection.clip`); the slices are integrated
along x with Gauss-Legendre on panels split wherever the integrand is not
smooth: the junctions of the longitudinal section, the stations where the
free surface starts or stops touching the top or bottom of the slice, and
those where it crosses a junction of the roll section. The level c is found
by safeguarded Newton iteration, dV/dc being the free-surface area.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from ..errors import TankmjError
from ..tank import kernels
from ..tank.tank3d import Tank, gauss_legendre
from ..units import G

DEFAULT_DENSITY = 1384.7  # kg/m^3, thesis section 5.3.5 (1.3847 t/m^3)


def body_force(ax_g: float = 0.0, ay_g: float = 0.0, roll_rad: float = 0.0, pitch_rad: float = 0.0) -> np.ndarray:
    """Body force per unit mass on the liquid, in g, in the tank frame (ISO 8855 axes).

    ``ax_g``, ``ay_g``: the tank's own acceleration in its frame (braking ax < 0,
    left turn ay > 0); ``roll_rad`` right-hand about x (left side up),
    ``pitch_rad`` right-hand about y (nose down). f = g_tank - a_tank with
    gravity rotated into the tank frame by roll and pitch.
    """
    sp, cp = np.sin(pitch_rad), np.cos(pitch_rad)
    sr, cr = np.sin(roll_rad), np.cos(roll_rad)
    return np.array([sp - ax_g, -sr * cp - ay_g, -cr * cp])


@dataclass
class LiquidState:
    """The liquid bulk for one fill and one body-force direction (tank frame, SI)."""

    fill: float
    volume_m3: float
    mass_kg: float
    cg_m: np.ndarray
    static_cg_m: np.ndarray
    inertia_cg_kgm2: np.ndarray
    normal: np.ndarray  # u = -f/|f|: the liquid is {p : normal . p <= level}
    level_m: float
    density_kg_m3: float
    free_surface_area_m2: float
    iterations: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def shift_m(self) -> np.ndarray:
        """cg shift from the static cg (eq. 3.19, taken for all three axes)."""
        return self.cg_m - self.static_cg_m

    def to_dict(self) -> dict:
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, np.ndarray):
                d[k] = v.tolist()
        d["shift_m"] = self.shift_m.tolist()
        d.pop("extra")
        return d


def inertia_from_moments(mom, density):
    """(V, cg, inertia about cg) from the 10 volume moments of :func:`integrate_slices`."""
    V = mom[0]
    if V <= 0:
        return 0.0, np.full(3, np.nan), np.zeros((3, 3))
    cg = mom[1:4] / V
    sxx, syy, szz, sxy, sxz, syz = mom[4:] / V
    S = np.array([[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]])
    C = S - np.outer(cg, cg)
    C = 0.5 * (C + C.T)
    I = density * V * (np.trace(C) * np.eye(3) - C)
    return V, cg, I


class SolverKey(NamedTuple):
    """What a liquid table built from a solver depends on besides the fill and the table's own settings
    (the persistent table cache's key, :mod:`tankmj.liquid.cache`)."""

    tank_geometry: str  #: SHA-256 of the tank's shape (``tank.geometry_hash``)
    density_kg_m3: float
    solver: dict  #: the solve's numerical settings (quadrature, method)
    extra: dict  #: anything else the liquid depends on (compartment fills); {} for none


@runtime_checkable
class TableSolver(Protocol):
    """The interface a :class:`~tankmj.liquid.table.LiquidTable` (and the table cache) builds from: a
    kineto-static solver of one tank (:class:`LiquidSolver`, :class:`~tankmj.liquid.compartments.CompartmentSolver`,
    :class:`~tankmj.liquid.meshsolve.MeshSolver`).

    ``tank`` has ``volume`` (m^3) and ``name``; ``asymmetric_x``: the liquid is not its own mirror image in x
    (the table is then not mirrored fore and aft); ``symmetric_y``: it is its own mirror image in y (the table
    mirrors the lateral half, so it needs this)."""

    tank: object
    density: float
    asymmetric_x: bool
    symmetric_y: bool

    def key(self) -> SolverKey: ...

    def static_cg(self, fill: float) -> np.ndarray: ...

    def solve_direction(self, f, fill: float, c0=None, with_static: bool = True) -> "LiquidState": ...


class PlaneSolver:
    """The kineto-static solve of any tank representation: the level of the plane free surface
    {u . p = c} that holds the fill (safeguarded Newton, dV/dc being the free-surface area), and the
    liquid's state from the ten volume moments below it.

    A subclass gives ``tank``, ``density``, ``V_tank`` and ``moments(u, c)`` -> (10 moments, dV/dc),
    ``level_bounds(u)`` and ``_lowest_point(u)``."""

    asymmetric_x = False
    symmetric_y = True

    def moments(self, u, c):  # pragma: no cover - the subclass's
        raise NotImplementedError

    def level_bounds(self, u):  # pragma: no cover - the subclass's
        raise NotImplementedError

    def _lowest_point(self, u):  # pragma: no cover - the subclass's
        raise NotImplementedError

    # --- solves -------------------------------------------------------------------------------
    def level(self, u, fill, c0=None, tol=1e-9, guess=True):
        """Level c of the free surface {u . p = c} that holds ``fill`` of the tank volume."""
        target = fill * self.V_tank
        lo, hi = self.level_bounds(u)
        if fill <= 0:
            return lo, self.moments(u, lo), 0
        if fill >= 1:
            return hi, self.moments(u, hi), 0
        if c0 is None and guess:
            c0 = self.initial_level(u, fill)
        c = c0 if (c0 is not None and lo < c0 < hi) else lo + fill * (hi - lo)
        tol_abs = tol * self.V_tank * max(min(fill, 1.0 - fill), 1e-4)  # relative to liquid (or ullage)
        for it in range(1, 80):
            out = self.moments(u, c)
            V, dV = out[0][0], out[1]
            err = V - target
            if abs(err) <= tol_abs or hi - lo < 1e-13:
                return c, out, it
            if err > 0:
                hi = c
            else:
                lo = c
            cn = c - err / dV if dV > 0 else None
            if cn is None or not (lo < cn < hi):
                cn = 0.5 * (lo + hi)
            c = cn
        raise TankmjError("fill", f"free-surface level did not converge for fill {fill} (internal)")

    def _static(self, fill):
        """Static solve for ``fill`` (cached): cg and the static free-surface height."""
        key = round(float(fill), 12)
        cache = self.__dict__.setdefault("_static_cache", {})
        if key not in cache:
            u = np.array([0.0, 0.0, 1.0])
            c, (mom, _), _ = self.level(u, fill, None, guess=False)
            V, cg, _ = inertia_from_moments(mom, self.density)
            if V <= 0:
                cg = self._lowest_point(u)
            cache[key] = (cg, c)
        return cache[key]

    def static_cg(self, fill):
        return self._static(fill)[0]

    def initial_level(self, u, fill):
        """Level guess: the plane through the static free surface's centre (x = y = 0).

        A plane pivoting about the centroid of the free surface keeps the
        volume to first order, so Newton starts close for moderate tilts.
        """
        h0 = self._static(fill)[1]
        return float(u[2] * h0)

    def solve_direction(self, f, fill, c0=None, with_static=True) -> LiquidState:
        """Liquid state for body force ``f`` (any magnitude; only its direction matters)."""
        fill = check_fill(fill)
        f = np.asarray(f, float)
        if not (f.shape == (3,) and np.all(np.isfinite(f)) and np.any(f != 0)):
            raise TankmjError("body force", f"must be a finite non-zero vector (3), got {f.tolist()}")
        f = f / np.max(np.abs(f))  # only the direction matters: scaled first, so that |f| cannot overflow
        u = -f / np.linalg.norm(f)
        c, (mom, dV), it = self.level(u, fill, c0)
        V, cg, I = inertia_from_moments(mom, self.density)
        if V <= 0:  # empty: the cg tends to the lowest point of the tank
            cg = self._lowest_point(u)
        static = self.static_cg(fill) if with_static else cg
        return LiquidState(
            fill=fill,
            volume_m3=float(V),
            mass_kg=float(self.density * V),
            cg_m=cg,
            static_cg_m=np.array(static, float),
            inertia_cg_kgm2=I,
            normal=u,
            level_m=float(c),
            density_kg_m3=self.density,
            free_surface_area_m2=float(dV),
            iterations=it,
        )

    def solve(self, fill, ax_g=0.0, ay_g=0.0, roll_rad=0.0, pitch_rad=0.0) -> LiquidState:
        """Liquid state for accelerations (g) and roll/pitch (rad), see :func:`body_force`."""
        for k, v in (("ax", ax_g), ("ay", ay_g), ("roll", roll_rad), ("pitch", pitch_rad)):
            if not np.isfinite(v):
                raise TankmjError(k, f"must be a finite number, got {v}")
        f = body_force(ax_g, ay_g, roll_rad, pitch_rad)
        if f[2] >= 0:
            raise TankmjError("body force", "must point downwards in the tank frame (|roll|, |pitch| < 90 deg)")
        return self.solve_direction(f, fill)


class LiquidSolver(PlaneSolver):
    """Exact kineto-static solves for one tank of sections (any fill, any body-force direction)."""

    def __init__(self, tank: Tank, density_kg_m3: float = DEFAULT_DENSITY, n_gauss: int = 14, n_sample: int = 24):
        if not isinstance(tank, Tank):
            raise TankmjError("tank", f"must be a Tank (e.g. tankmj.tank.configs.resolve('T3')), got "
                                      f"{type(tank).__name__} {tank!r:.40}")
        if isinstance(density_kg_m3, bool) or not isinstance(density_kg_m3, (int, float, np.number)):
            raise TankmjError("density", f"must be a number in kg/m^3, got {density_kg_m3!r:.40}")
        for k, v in (("n_gauss", n_gauss), ("n_sample", n_sample)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise TankmjError(k, f"must be an integer >= 1, got {v!r}")
        if not (np.isfinite(density_kg_m3) and density_kg_m3 > 0):
            raise TankmjError("density", f"must be a positive number in kg/m^3, got {density_kg_m3}")
        self.tank = tank
        self.density = float(density_kg_m3)
        self.n_gauss = n_gauss
        self.n_sample = n_sample
        self.roll = tank.roll
        self.V_tank = tank.volume
        # fixed sample grid per panel (for locating breakpoints); x and the panel parameter
        xs, pid = [], []
        tb = tank.breaks
        half = tank.L / 2
        u = np.linspace(0.0, 1.0, n_sample + 1)
        for k, (a, c) in enumerate(zip(tb[:-1], tb[1:])):
            if c <= -tank.map_from + 1e-12:  # end zones: x = -+(L/2 - s^2), as the quadrature
                s = np.sqrt(a + half) + (np.sqrt(c + half) - np.sqrt(a + half)) * u
                x = -half + s * s
            elif a >= tank.map_from - 1e-12:
                s = np.sqrt(half - a) + (np.sqrt(half - c) - np.sqrt(half - a)) * u
                x = half - s * s
            else:
                x = a + (c - a) * u
            xs.append(x)
            pid.append(np.full(len(x), k))
        self._xs = np.concatenate(xs)
        self._pid = np.concatenate(pid)
        self._prof = tank.profile(self._xs)
        self._junc = self.roll.junctions  # (J, 2) reference-section points where curvature jumps
        # the arrays of the compiled level work (tankmj.tank.kernels.level_moments), after u and c
        zl, _, sy, sz = self._prof
        t, w = gauss_legendre(n_gauss)
        c = lambda a: np.ascontiguousarray(a, float)  # noqa: E731
        self._kargs = (c(self._xs), np.ascontiguousarray(self._pid, np.int64), c(zl), c(sy), c(sz), c(self._junc),
                       tank.scaling == "similar", *self.roll._kclip, tank.long._lower, tank.long._upper,
                       float(self.roll.height), c(tank.breaks), float(tank.x_range[0]), float(tank.x_range[1]),
                       float(tank.map_from), float(tank.L), t, w)

    def key(self) -> SolverKey:
        return SolverKey(self.tank.geometry_hash, self.density, {"n_gauss": int(self.n_gauss), "n_sample": int(self.n_sample)},
                         {})

    # --- the liquid below one level --------------------------------------------------------------
    def _breakpoints(self, u, c):
        """Stations x where the free surface {u . p = c} starts or stops touching the top or bottom of the
        slices or crosses a junction of the roll section (:func:`tankmj.tank.kernels.breakpoints`): the
        roots of G_s(x) = b'(x) - sigma_s(x) for every special level s (support max, support min,
        junctions), bracketed on the fixed sample grid and refined by Illinois."""
        return kernels.breakpoints(np.asarray(u, float), float(c), *self._kargs[:7], self.roll._kclip[0],
                                   self.roll._kclip[1], self.tank.long._lower, self.tank.long._upper,
                                   float(self.roll.height))

    def moments(self, u, c):
        """Ten volume moments of the liquid {u . p <= c} and dV/dc.

        Compiled (:func:`tankmj.tank.kernels.level_moments`): the breakpoints, Gauss-Legendre panels split
        there, the roll section clipped in every slice, the slices integrated along x."""
        mom, dA = kernels.level_moments(np.asarray(u, float), float(c), *self._kargs)
        return mom, float(dA)

    def level_bounds(self, u):
        """Levels c below which the tank is empty and above which it is full (with margin)."""
        a = self._kargs
        lo, hi = kernels.level_range(np.asarray(u, float), a[0], a[2], a[3], a[4], self.roll._kclip[0],
                                     self.roll._kclip[1])
        margin = 0.02 * (hi - lo) + 1e-3
        return lo - margin, hi + margin

    def _lowest_point(self, u):
        """Point of the tank wall where u . p is least (the limit of the cg as fill -> 0).

        Among equal minima (a flat bottom or end) the one nearest the mid-length is taken.
        """
        zl, _, sy, sz = self._prof
        ah, av = u[1] * sy, u[2] * sz
        val = u[0] * self._xs + u[2] * zl - self.roll.support(-ah, -av)
        near = np.nonzero(val <= val.min() + 1e-12 * (1 + abs(val.min())))[0]
        i = int(near[np.argmin(np.abs(self._xs[near]))])
        ph, pv = self.roll.support_point(-ah[i], -av[i])
        return np.array([self._xs[i], sy[i] * ph, zl[i] + sz[i] * pv])


def check_fill(fill) -> float:
    try:
        fill = float(fill)
    except (TypeError, ValueError):
        raise TankmjError("fill", f"must be a number in [0, 1], got {fill!r}") from None
    if not (0.0 <= fill <= 1.0):
        raise TankmjError("fill", f"must be in [0, 1] (liquid volume / tank volume), got {fill:g}")
    return fill
