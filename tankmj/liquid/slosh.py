"""Linear sloshing modes of the liquid in a plane section, and their equivalent mechanical model.

**Problem.** Inviscid, incompressible, irrotational liquid at rest below the
level ``v = d`` in a convex section (coordinates (x, y) = (h, v) of
:class:`~tankmj.tank.section.ConvexSection`, y up). Small oscillations with
velocity potential ``phi(x, y) cos(omega t)`` satisfy

    laplace(phi) = 0                    in the liquid region Omega,
    d phi / dn   = 0                    on the wetted wall,
    d phi / dn   = lambda phi           on the free surface Gamma (y = d),
    lambda       = omega^2 / g,

the linear free-surface condition ``phi_tt + g phi_y = 0`` (a mixed Steklov
eigenproblem). Weak form: find phi with
``int_Omega grad phi . grad psi dA = lambda int_Gamma phi psi dx`` for all psi,
i.e. ``K phi = lambda M phi`` with the stiffness ``K`` and the free-surface
mass ``M`` (non-zero on Gamma only: a singular pencil). It is solved with
isoparametric P2 triangles (:mod:`tankmj.liquid.slosh_mesh`) and ARPACK in
shift-invert mode about a small negative shift (``K - sigma M`` is positive
definite there); the constant mode (lambda = 0) is dropped. Modes are
normalised so that ``int_Gamma phi_n^2 dx = 1``.

**Equivalent mechanical model** (Abramson, NASA SP-106, 1966, ch. 6; Ibrahim,
*Liquid Sloshing Dynamics*, 2005, ch. 6), per unit length of the section, for
a horizontal motion X(t) of the container along x. Expanding the surface
elevation eta = sum a_n phi_n gives, per mode,
``a_n'' + omega_n^2 a_n = -lambda_n c_n X''`` with the participation
``c_n = int_Gamma x phi_n dx``, and the horizontal force on the liquid
``F = rho A X'' + rho sum c_n a_n''``. A fixed mass m_0 plus spring-masses
m_n (displacement x_n = a_n / (lambda_n c_n) relative to the container,
``x_n'' + omega_n^2 x_n = -X''``) give the same force when

    m_n = rho lambda_n c_n^2,          m_0 = rho A - sum_n m_n,
    k_n = m_n omega_n^2,               l_n = g / omega_n^2 (pendulum length).

The moment of the wall pressure about the origin, matched with the model's
(spring force at height h_n plus the weight of m_n displaced by x_n, i.e. a
pendulum whose mass hangs at h_n from a hinge at h_n + l_n), gives the mass
height

    h_n = -int_Omega (x dphi_n/dy - y dphi_n/dx) dA / (lambda_n c_n)

(Green's identity turns the wall integral of phi_n (x n_y - y n_x) into this
area integral). For the rectangle this is h_n = h - (2/k) tanh(k h / 2), and
the hinge h_n + l_n = h - (cosh kh - 2) / (k sinh kh) (derived in docs/slosh.md). Symmetric modes have c_n = 0: no mass under
horizontal excitation (m_n = 0, h_n undefined). The fixed mass sits at
``h_0 = (rho S_y - sum m_n h_n) / m_0``, S_y the first moment of the liquid
area, so that m_0 + sum m_n = rho A and m_0 h_0 + sum m_n h_n = rho A y_cg
hold exactly for the truncated model (with all modes, h_0 is also the height
the moment balance gives; truncation moves it by rho (int x^2 - sum c_n^2)/m_0).

**Fill of a section.** :func:`section_modes` takes the level ``d`` (m above the
section bottom) or the area fraction of the section below it. For a 3D tank
(:func:`tank_modes`) the level is the static free surface of the tank at zero
acceleration for the tank's fill (volume fraction,
:class:`~tankmj.liquid.solve.LiquidSolver`); the roll-plane section at
mid-length (lateral modes) and the longitudinal centre-plane section
(longitudinal modes) are cut at that level. Both are 2D (strip) models: the
lateral one ignores the tank's ends, the longitudinal one its varying width.

:func:`solve_section` returns the modes with the mesh, assembly and mode shapes they were computed on
(the potential-flow inertias and the equivalent model's rigid part, :mod:`tankmj.liquid.slosh_equivalent`,
use them). :func:`axisymmetric_eigenvalues` runs the same elements on a meridian half-section
of a container of revolution (azimuthal order m >= 1); it exists to check the
solver against published 3D values (the half-full sphere), see docs/slosh.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

from ..errors import TankmjError
from ..tank.section import ConvexSection
from .slosh_mesh import P2Mesh, liquid_mesh, polygon_liquid_mesh
from .solve import DEFAULT_DENSITY, G, LiquidSolver, check_fill

DEFAULT_DIVISIONS = 16  # elements across the smaller of depth and free-surface width (docs/slosh.md)
MAX_TRIANGLES = 16000  # cap of the default mesh: very shallow or very narrow liquid (docs/slosh.md)
MIN_LAYERS = 2  # elements across the liquid's depth at least (check_resolvable)
MAX_FE_BAYS = 24  # distinct baffled bays solved by FE (bay_modes); the others: the rectangle's closed form

# 7-point degree-5 rule on the reference triangle (Strang & Fix), weights sum to 1/2
_A1, _B1 = 0.059715871789770, 0.470142064105115
_A2, _B2 = 0.797426985353087, 0.101286507323456
_QP = np.array([[1 / 3, 1 / 3], [_B1, _B1], [_A1, _B1], [_B1, _A1], [_B2, _B2], [_A2, _B2], [_B2, _A2]])
_QW = 0.5 * np.array([0.225] + [0.132394152788506] * 3 + [0.125939180544827] * 3)


def _p2_shape(xi, eta):
    """P2 shape functions (q, 6) and their reference gradients (q, 6, 2)."""
    L0, L1, L2 = 1 - xi - eta, xi, eta
    N = np.stack([L0 * (2 * L0 - 1), L1 * (2 * L1 - 1), L2 * (2 * L2 - 1), 4 * L0 * L1, 4 * L1 * L2, 4 * L2 * L0], -1)
    z = np.zeros_like(xi)
    dxi = np.stack([-(4 * L0 - 1), 4 * L1 - 1, z, 4 * (L0 - L1), 4 * L2, -4 * L2], -1)
    deta = np.stack([-(4 * L0 - 1), z, 4 * L2 - 1, -4 * L1, 4 * L1, 4 * (L0 - L2)], -1)
    return N, np.stack([dxi, deta], -1)


_N, _DN = _p2_shape(_QP[:, 0], _QP[:, 1])
_M1D = np.array([[4.0, 2.0, -1.0], [2.0, 16.0, 2.0], [-1.0, 2.0, 4.0]]) / 30.0  # P2 edge mass / length
_GL3_S, _GL3_W = (lambda x, w: ((x + 1) / 2, w / 2))(*np.polynomial.legendre.leggauss(3))


@dataclass(frozen=True)
class Assembly:
    K: sp.csr_matrix  # stiffness, int grad N_i . grad N_j dA
    M: sp.csr_matrix  # free-surface mass, int_Gamma N_i N_j dx
    rot: np.ndarray  # int (x dN_i/dy - y dN_i/dx) dA = oint N_i (x n_y - y n_x) ds (a rotation's wall flux)
    area: float  # of the mesh (checks the geometry)
    first_moment_y: float
    dx: np.ndarray | None = None  # int dN_i/dx dA = oint N_i n_x ds (a translation's wall flux)
    second_moment_x: float = 0.0  # int x^2 dA
    second_moment_y: float = 0.0  # int y^2 dA


def _geometry(mesh: P2Mesh):
    """Quadrature weights times |J| (e, q), physical shape gradients (e, q, 6, 2), points (e, q, 2)."""
    X = mesh.nodes[mesh.tris]  # (e, 6, 2)
    J = np.einsum("eia,qib->eqab", X, _DN)
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    if np.any(det <= 0):
        raise TankmjError("mesh", "internal: an element is inverted (mesh too coarse for the wall's curvature?)")
    inv = np.stack([np.stack([J[..., 1, 1], -J[..., 0, 1]], -1), np.stack([-J[..., 1, 0], J[..., 0, 0]], -1)], -2)
    inv /= det[..., None, None]  # inv[b, a] = d xi_b / d x_a
    g = np.einsum("qib,eqba->eqia", _DN, inv)
    return _QW[None] * det, g, np.einsum("qi,eia->eqa", _N, X)


def _sparse(mesh, Ke):
    n = mesh.n_nodes
    r = np.repeat(mesh.tris, 6, axis=1).ravel()
    c = np.tile(mesh.tris, (1, 6)).ravel()
    return sp.csr_matrix((Ke.ravel(), (r, c)), shape=(n, n))


def assemble(mesh: P2Mesh) -> Assembly:
    wd, g, xq = _geometry(mesh)
    Ke = np.einsum("eq,eqia,eqja->eij", wd, g, g)
    roll = np.einsum("eq,eqi->ei", wd, xq[..., 0:1] * g[..., 1] - xq[..., 1:2] * g[..., 0])
    n = mesh.n_nodes
    K = _sparse(mesh, Ke)
    fe = mesh.fs_edges
    L = mesh.nodes[fe[:, 2], 0] - mesh.nodes[fe[:, 0], 0]
    Me = L[:, None, None] * _M1D[None]
    M = sp.csr_matrix((Me.ravel(), (np.repeat(fe, 3, axis=1).ravel(), np.tile(fe, (1, 3)).ravel())), shape=(n, n))
    rot = np.bincount(mesh.tris.ravel(), roll.ravel(), minlength=n)
    dxe = np.einsum("eq,eqi->ei", wd, g[..., 0])
    dx = np.bincount(mesh.tris.ravel(), dxe.ravel(), minlength=n)
    return Assembly(K, M, rot, float(wd.sum()), float(np.sum(wd * xq[..., 1])), dx,
                    float(np.sum(wd * xq[..., 0] ** 2)), float(np.sum(wd * xq[..., 1] ** 2)))


@dataclass(frozen=True)
class SloshMode:
    """One sloshing mode and its spring-mass (pendulum) equivalent, per unit length of the section."""

    frequency_hz: float
    omega_rad_s: float
    symmetry: str  # "antisymmetric" (carries mass under horizontal excitation) or "symmetric"
    mass_per_m: float  # m_n (kg/m); 0 for symmetric modes
    mass_fraction: float  # m_n / (rho A)
    pendulum_length_m: float  # l_n = g / omega_n^2
    stiffness_per_m: float  # k_n = m_n omega_n^2 (N/m per m)
    height_m: float  # h_n, height of m_n above the section bottom (nan for symmetric modes)
    hinge_height_m: float  # h_n + l_n, the pendulum's hinge (nan for symmetric modes)


@dataclass(frozen=True)
class SectionSlosh:
    """Sloshing modes of the liquid below ``level_m`` in a section, lowest first (per unit length)."""

    section: str
    level_m: float  # free-surface height above the section bottom
    free_surface_width_m: float
    area_m2: float
    density_kg_m3: float
    liquid_mass_per_m: float
    cg_height_m: float
    modes: tuple
    fixed_mass_per_m: float  # m_0
    fixed_height_m: float  # h_0
    mesh_size_m: float
    n_triangles: int
    n_nodes: int
    mesh_area_m2: float

    @property
    def frequencies_hz(self) -> list:
        return [m.frequency_hz for m in self.modes]


def section_level(sec: ConvexSection, area_fraction: float) -> float:
    """Level (m above the bottom) below which ``area_fraction`` of the section's area lies."""
    f = check_fill(area_fraction)
    if not 0.0 < f < 1.0:
        raise TankmjError("fill", f"must be in (0, 1) for sloshing (an empty or full section has no free surface), got {f:g}")
    a, b = 0.0, sec.height
    for _ in range(80):
        m = 0.5 * (a + b)
        if sec.clip(0.0, 1.0, m)[0][0, 0] < f * sec.area:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def _section_mesh_size(sec: ConvexSection, level: float, n_modes: int, divisions: int = DEFAULT_DIVISIONS, size=None):
    """(free-surface width, liquid area, its first moment, element size) of the liquid below ``level`` in a
    convex section; the size :func:`_mesh_size`'s, refused by :func:`check_resolvable` if too coarse."""
    width = 2.0 * float(sec.half_width(level))
    mom, _ = sec.clip(0.0, 1.0, level)
    area, first_y = float(mom[0, 0]), float(mom[0, 2])
    size = _mesh_size(size, divisions, level, width, n_modes, area)
    check_resolvable(sec, level, width, size, n_modes)
    return width, area, first_y, size


def check_resolvable(sec: ConvexSection, level: float, width: float, size: float, n_modes: int):
    """Refuse (one clear error) a liquid the mesh cannot resolve: fewer than MIN_LAYERS elements of ``size``
    across its depth (a nearly empty section: a film, whose mesh would take hours or memory beyond the
    machine's at MAX_TRIANGLES elements) or fewer than two per half-wavelength of the highest mode across
    its free surface (a nearly full one: a free surface too narrow for the modes asked)."""
    depth = min(level, sec.height)
    if size > depth / MIN_LAYERS:
        raise TankmjError("fill", f"the liquid is {depth:.3g} m deep under a {width:.3g} m wide free surface in "
                                  f"{sec.name}: too shallow for its width to mesh for the slosh modes (at most "
                                  f"{MAX_TRIANGLES} elements, {MIN_LAYERS} across the depth)")
    if size > width / (2 * (n_modes + 1)):
        raise TankmjError("fill", f"the free surface is {width:.3g} m wide over {depth:.3g} m of liquid in {sec.name}: too "
                                  f"narrow to resolve {n_modes} slosh modes with the mesh (at most {MAX_TRIANGLES} elements)")


def _fs_trace(mesh, phi, x):
    """phi on the free surface at abscissae x (piecewise quadratic along the free-surface edges)."""
    fe = mesh.fs_edges
    xa, xb = mesh.nodes[fe[:, 0], 0], mesh.nodes[fe[:, 2], 0]
    i = np.clip(np.searchsorted(xa, x, side="right") - 1, 0, len(fe) - 1)
    s = (x - xa[i]) / (xb[i] - xa[i])
    N = np.stack([(1 - s) * (1 - 2 * s), 4 * s * (1 - s), s * (2 * s - 1)], -1)
    return np.einsum("...k,...k->...", N, phi[fe[i]])


def _eigen(asm: Assembly, k: int, width: float):
    """The k lowest eigenpairs of K phi = lambda M phi (M non-zero on the free-surface nodes F only).

    Small problems: condense onto F (phi_I = -K_II^-1 K_IF phi_F, the discrete harmonic extension),
    S = K_FF - K_FI K_II^-1 K_IF, a dense symmetric-definite pencil (S, M_FF). Large ones: ARPACK,
    shift-invert about sigma < 0, where K - sigma M is positive definite.
    """
    n = asm.K.shape[0]
    F = np.unique(asm.M.tocoo().row)
    if len(F) < k + 1:
        raise TankmjError("mesh", f"too coarse: {len(F)} free-surface nodes for {k - 1} modes")
    if n <= 2500:
        from scipy.linalg import eigh
        from scipy.sparse.linalg import splu

        I = np.setdiff1d(np.arange(n), F)
        K = asm.K.tocsc()
        KIF = K[I][:, F].toarray()
        X = splu(K[I][:, I].tocsc()).solve(KIF)
        S = K[F][:, F].toarray() - KIF.T @ X
        S = 0.5 * (S + S.T)
        lam, vF = eigh(S, asm.M.tocsc()[F][:, F].toarray(), subset_by_index=[0, k - 1])
        vec = np.zeros((n, k))
        vec[F] = vF
        vec[I] = -X @ vF
        return lam, vec
    sigma = -0.01 * np.pi / width
    # ARPACK's start vector fixed (by default it is random): the same section gives the same modes to the
    # last digit in every run (a seeded random vector: the constant one is the sloshing problem's null mode)
    v0 = np.random.default_rng(0).uniform(-1.0, 1.0, asm.K.shape[0])
    return eigsh(asm.K.tocsc(), k=k, M=asm.M.tocsc(), sigma=sigma, which="LM", mode="normal", v0=v0)


@dataclass(frozen=True)
class SectionSolution:
    """A section's modes with what they were computed on: the mesh, its assembly and the mode shapes
    ``phi`` (nodes x modes, the order of ``result.modes``, each normalised to int_Gamma phi^2 dx = 1)."""

    result: SectionSlosh
    mesh: P2Mesh
    assembly: Assembly
    phi: np.ndarray


def section_modes(sec: ConvexSection, level: float | None = None, *, fill: float | None = None, n_modes: int = 6,
                  density: float = DEFAULT_DENSITY, divisions: int = DEFAULT_DIVISIONS,
                  size: float | None = None) -> SectionSlosh:
    """The ``n_modes`` lowest sloshing modes below ``level`` (m), or below the area fraction ``fill``.

    The element size is ``size`` (m) or min(depth, free-surface width, the highest mode's
    half-wavelength 2 width / n_modes) / ``divisions``, enlarged if needed to keep about
    ``MAX_TRIANGLES`` elements.
    """
    return solve_section(sec, level, fill=fill, n_modes=n_modes, density=density, divisions=divisions,
                         size=size).result


def solve_section(sec: ConvexSection, level: float | None = None, *, fill: float | None = None, n_modes: int = 6,
                  density: float = DEFAULT_DENSITY, divisions: int = DEFAULT_DIVISIONS,
                  size: float | None = None) -> SectionSolution:
    """:func:`section_modes` with the mesh, assembly and mode shapes it used (the potential-flow
    inertias of :mod:`tankmj.liquid.slosh_equivalent` are computed on the same mesh)."""
    if (level is None) == (fill is None):
        raise TankmjError("level", "give exactly one of level (m) and fill (area fraction of the section)")
    if level is None:
        level = section_level(sec, fill)
    level = float(level)
    if not (np.isfinite(level) and 0.0 < level < sec.height):
        raise TankmjError("level", f"must be inside the section, in (0, {sec.height:g}) m, got {level:g}")
    if not (np.isfinite(density) and density > 0):
        raise TankmjError("density", f"must be a positive density in kg/m^3, got {density:g}")
    if not (isinstance(n_modes, (int, np.integer)) and 1 <= n_modes <= 50):
        raise TankmjError("modes", f"must be an integer in [1, 50], got {n_modes!r}")
    width, area, first_y, size = _section_mesh_size(sec, level, n_modes, divisions, size)
    mesh = liquid_mesh(sec, level, size)
    return _modes(mesh, sec.name, level, width, area, first_y, n_modes, density, size, symmetric=True)


def _mesh_size(size, divisions, depth, width, n_modes, area):
    """``size``, or min(depth, free-surface width, 2 width / n_modes) / ``divisions`` enlarged if needed to
    keep about ``MAX_TRIANGLES`` elements."""
    if size is not None:
        return size
    if not (isinstance(divisions, (int, np.integer)) and divisions >= 2):
        raise TankmjError("divisions", f"must be an integer >= 2, got {divisions!r}")
    size = min(depth, width, 2.0 * width / n_modes) / divisions
    # at most ~MAX_TRIANGLES elements (an equilateral triangle of side s has area 0.433 s^2)
    return max(size, math.sqrt(area / (0.433 * MAX_TRIANGLES)))


def _modes(mesh: P2Mesh, name: str, level: float, width: float, area: float, first_y: float, n_modes: int,
           density: float, size: float, symmetric: bool) -> SectionSolution:
    """The modes on ``mesh`` and their equivalent mechanical model (moments about h = 0). ``symmetric``: the
    region is its own mirror image in h = 0, so each mode is symmetric (no mass under horizontal excitation)
    or antisymmetric; otherwise every mode has its mass m_n = rho lambda_n c_n^2 (symmetry "none")."""
    asm = assemble(mesh)
    k = n_modes + 1
    if asm.M.nnz == 0 or mesh.n_nodes < k + 2:
        raise TankmjError("mesh", f"too coarse for {n_modes} modes (size {size:g} m)")
    lam, vec = _eigen(asm, k, width)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    if abs(lam[0]) > 1e-6 * abs(lam[1]):
        raise TankmjError("modes", f"internal: no zero (constant) mode found, lowest eigenvalue {lam[0]:g}")
    lam, vec = lam[1:], vec[:, 1:]
    xn = mesh.nodes[:, 0]
    fe = mesh.fs_edges
    xa, xb = mesh.nodes[fe[:, 0], 0], mesh.nodes[fe[:, 2], 0]
    xg = (xa[:, None] + (xb - xa)[:, None] * _GL3_S[None]).ravel()
    wg = ((xb - xa)[:, None] * _GL3_W[None]).ravel()
    rho = float(density)
    modes = []
    shapes = np.empty_like(vec)
    for j in range(len(lam)):
        phi = vec[:, j] / math.sqrt(vec[:, j] @ (asm.M @ vec[:, j]))
        shapes[:, j] = phi
        lj = float(lam[j])
        omega = math.sqrt(G * lj)
        if symmetric:
            parity = float(np.sum(wg * _fs_trace(mesh, phi, xg) * _fs_trace(mesh, phi, -xg)))
            kind = "antisymmetric" if parity < 0 else "symmetric"
        else:
            kind = "none"
        c = float(phi @ (asm.M @ xn))
        if kind != "symmetric" and abs(c) > 1e-12 * width ** 1.5:
            mn = rho * lj * c * c
            hn = -float(asm.rot @ phi) / (lj * c)
        else:
            mn, hn = 0.0, math.nan
        modes.append(SloshMode(
            frequency_hz=omega / (2 * math.pi), omega_rad_s=omega, symmetry=kind,
            mass_per_m=mn, mass_fraction=mn / (rho * area), pendulum_length_m=1.0 / lj,
            stiffness_per_m=mn * omega * omega, height_m=hn, hinge_height_m=hn + 1.0 / lj))
    ms = sum(m.mass_per_m for m in modes)
    msh = sum(m.mass_per_m * m.height_m for m in modes if m.mass_per_m > 0)
    m0 = rho * area - ms
    h0 = (rho * first_y - msh) / m0
    res = SectionSlosh(
        section=name, level_m=level, free_surface_width_m=width, area_m2=area, density_kg_m3=rho,
        liquid_mass_per_m=rho * area, cg_height_m=first_y / area, modes=tuple(modes), fixed_mass_per_m=m0,
        fixed_height_m=h0, mesh_size_m=size, n_triangles=mesh.n_triangles, n_nodes=mesh.n_nodes,
        mesh_area_m2=asm.area)
    return SectionSolution(result=res, mesh=mesh, assembly=asm, phi=shapes)


def polygon_modes(section, level: float, *, name: str = "polygon", n_modes: int = 6, density: float = DEFAULT_DENSITY,
                  divisions: int = DEFAULT_DIVISIONS, size: float | None = None) -> SectionSlosh:
    """The ``n_modes`` lowest sloshing modes of the liquid below ``level`` in a polygonal section
    (:func:`solve_polygon`, whose docstring says how)."""
    return solve_polygon(section, level, name=name, n_modes=n_modes, density=density, divisions=divisions,
                         size=size).result


def solve_polygon(section, level: float, *, name: str = "polygon", n_modes: int = 6, density: float = DEFAULT_DENSITY,
                  divisions: int = DEFAULT_DIVISIONS, size: float | None = None) -> SectionSolution:
    """The ``n_modes`` lowest sloshing modes of the liquid below ``level`` (m) in a polygonal ``section`` (a
    shapely Polygon or MultiPolygon in (h, v): a section of a mesh tank, convex or not), by
    :func:`~tankmj.liquid.slosh_mesh.polygon_liquid_mesh`.

    The liquid must be one region (a section whose liquid at rest is several pools is an error). The moments
    of the equivalent model (the masses' heights) are taken about the vertical through the centre of the
    free surface, which the results' h coordinates are relative to; a region not symmetric about it has
    modes that also push vertically, which the horizontal spring-mass model leaves out (docs/mesh_tanks.md)."""
    import shapely
    from shapely.geometry import box

    level = float(level)
    if not (isinstance(n_modes, (int, np.integer)) and 1 <= n_modes <= 50):
        raise TankmjError("modes", f"must be an integer in [1, 50], got {n_modes!r}")
    if not (np.isfinite(density) and density > 0):
        raise TankmjError("density", f"must be a positive density in kg/m^3, got {density:g}")
    x0, y0, x1, y1 = section.bounds
    if not (np.isfinite(level) and y0 < level < y1):
        raise TankmjError("level", f"must be inside the section {name}, in ({y0:g}, {y1:g}) m, got {level:g}")
    liquid = section.intersection(box(x0 - 1.0, y0 - 1.0, x1 + 1.0, level))
    parts = [g for g in getattr(liquid, "geoms", [liquid]) if g.geom_type == "Polygon" and g.area > 1e-12 * section.area]
    if len(parts) != 1:
        raise TankmjError("section", f"the liquid at rest in {name} below z = {level:g} m is {len(parts)} separate "
                                     f"pools; the slosh model needs one")
    region = parts[0]
    # the free surface: the region's boundary on v = level
    ring = np.concatenate([np.asarray(region.exterior.coords)] + [np.asarray(r.coords) for r in region.interiors])
    fs = shapely.intersection(region.boundary, box(x0 - 1.0, level - 1e-9 * (1 + abs(level)), x1 + 1.0, level + 1.0))
    width = float(fs.length)
    if width <= 1e-9 * (x1 - x0):
        raise TankmjError("level", f"{level:g} m leaves no free surface in {name}")
    xc = float(fs.centroid.x)
    region = shapely.affinity.translate(region, -xc, 0.0)
    mirror = shapely.affinity.scale(region, xfact=-1.0, origin=(0.0, 0.0))
    symmetric = float(region.symmetric_difference(mirror).area) <= 1e-6 * region.area
    area, first_y = float(region.area), float(region.centroid.y * region.area)
    size = _mesh_size(size, divisions, level - float(ring[:, 1].min()), width, n_modes, area)
    mesh = polygon_liquid_mesh(region, level, size)
    return _modes(mesh, name, level, width, area, first_y, n_modes, density, size, symmetric)


def axisymmetric_eigenvalues(sec: ConvexSection, level: float, m: int = 1, n: int = 3,
                             divisions: int = DEFAULT_DIVISIONS) -> np.ndarray:
    """lambda = omega^2 / g (1/m) of the container of revolution made by turning ``sec`` about h = 0.

    Modes phi = f(r, z) cos(m theta), m >= 1; weak form on the meridian half-section r = h >= 0:
    int (f_r g_r + f_z g_z + m^2 f g / r^2) r dA = lambda int_Gamma f g r dr, f = 0 on the axis.
    Used to check the solver on a circular section against published 3D values (the half-full
    sphere, Budiansky 1960); the tank model itself uses the plane problem.
    """
    if not (isinstance(m, (int, np.integer)) and m >= 1):
        raise TankmjError("m", f"must be an integer >= 1, got {m!r}")
    w = float(sec.half_width(level))
    mesh = liquid_mesh(sec, level, min(level, w) / divisions, half=True)
    wd, g, xq = _geometry(mesh)
    r = xq[..., 0]
    Ke = np.einsum("eq,eqia,eqja->eij", wd * r, g, g) + m * m * np.einsum("eq,qi,qj->eij", wd / r, _N, _N)
    fe = mesh.fs_edges
    xa, xb = mesh.nodes[fe[:, 0], 0], mesh.nodes[fe[:, 2], 0]
    s = _GL3_S
    Nq = np.stack([(1 - s) * (1 - 2 * s), 4 * s * (1 - s), s * (2 * s - 1)], -1)  # (3 points, 3 nodes)
    rq = xa[:, None] + (xb - xa)[:, None] * s[None]
    Me = np.einsum("eq,q,qa,qb->eab", rq * (xb - xa)[:, None], _GL3_W, Nq, Nq)
    nn = mesh.n_nodes
    M = sp.csr_matrix((Me.ravel(), (np.repeat(fe, 3, axis=1).ravel(), np.tile(fe, (1, 3)).ravel())), shape=(nn, nn))
    free = np.nonzero(mesh.nodes[:, 0] > 0)[0]  # f = 0 on the axis
    K = _sparse(mesh, Ke)[free][:, free]
    lam, _ = _eigen(Assembly(K.tocsr(), M[free][:, free].tocsr(), np.zeros(len(free)), 0.0, 0.0), n, 2 * w)
    return np.sort(lam)


def _scaled(res: SectionSlosh, s: float, z0: float) -> SectionSlosh:
    """Results for the section scaled by ``s`` in both directions and lifted by ``z0`` (omega^2 ~ 1/s)."""
    if s == 1.0 and z0 == 0.0:
        return res
    modes = tuple(replace(
        m, frequency_hz=m.frequency_hz / math.sqrt(s), omega_rad_s=m.omega_rad_s / math.sqrt(s), mass_per_m=m.mass_per_m * s * s,
        pendulum_length_m=m.pendulum_length_m * s, stiffness_per_m=m.stiffness_per_m * s, height_m=z0 + s * m.height_m,
        hinge_height_m=z0 + s * m.hinge_height_m) for m in res.modes)
    return replace(res, level_m=z0 + s * res.level_m, free_surface_width_m=s * res.free_surface_width_m,
                   area_m2=s * s * res.area_m2, liquid_mass_per_m=s * s * res.liquid_mass_per_m,
                   cg_height_m=z0 + s * res.cg_height_m, modes=modes, fixed_mass_per_m=s * s * res.fixed_mass_per_m,
                   fixed_height_m=z0 + s * res.fixed_height_m, mesh_size_m=s * res.mesh_size_m,
                   mesh_area_m2=s * s * res.mesh_area_m2)


@dataclass(frozen=True)
class TankSlosh:
    """Lateral (roll-plane section at mid-length) and longitudinal (centre-plane section) modes of a tank."""

    config: str
    fill: float
    level_m: float  # static free surface, tank frame z
    liquid_volume_m3: float
    liquid_mass_kg: float
    lateral: SectionSlosh  # heights in tank-frame z
    longitudinal: SectionSlosh


def tank_modes(tank, fill: float, n_modes: int = 6, density: float = DEFAULT_DENSITY,
               divisions: int = DEFAULT_DIVISIONS) -> TankSlosh:
    """Sloshing modes of ``tank`` at ``fill`` (volume fraction), cut at the static free-surface level."""
    fill = check_fill(fill)
    if not 0.0 < fill < 1.0:
        raise TankmjError("fill", f"must be in (0, 1) for sloshing (an empty or full tank has no free surface), got {fill:g}")
    from ..tank.meshtank import MeshTank

    if isinstance(tank, MeshTank):
        return mesh_tank_modes(tank, fill, n_modes, density, divisions)
    solver = LiquidSolver(tank, density)
    c, (mom, _), _ = solver.level(np.array([0.0, 0.0, 1.0]), fill, guess=False)
    zl, zh, sy, sz = (float(a[0]) for a in tank.profile(np.array([0.0])))
    if abs(sy - sz) > 1e-9 * max(sy, sz):
        raise TankmjError("scaling", f"the mid-length roll section of {tank.name} is not similar to the reference "
                                     f"section (sy {sy:g}, sz {sz:g}); only 'similar' scaling or an unscaled middle is supported")
    if not zl < c < zh:
        raise TankmjError("fill", f"the static level {c:g} m misses the mid-length section ({zl:g}..{zh:g} m)")
    for sec, lev in ((tank.roll, (c - zl) / sz), (tank.long, c)):  # both meshable, before either is solved
        if 0.0 < lev < sec.height:
            _section_mesh_size(sec, lev, n_modes, divisions)
    lat = _scaled(section_modes(tank.roll, (c - zl) / sz, n_modes=n_modes, density=density, divisions=divisions), sz, zl)
    lon = section_modes(tank.long, c, n_modes=n_modes, density=density, divisions=divisions)
    V = float(mom[0])
    return TankSlosh(config=tank.name, fill=fill, level_m=float(c), liquid_volume_m3=V, liquid_mass_kg=density * V,
                     lateral=lat, longitudinal=lon)


def mesh_tank_modes(tank, fill: float, n_modes: int = 6, density: float = DEFAULT_DENSITY,
                    divisions: int = DEFAULT_DIVISIONS) -> TankSlosh:
    """:func:`tank_modes` of a :class:`~tankmj.tank.meshtank.MeshTank`: its roll-plane section at mid-length
    and its centre-plane section (y = 0), polygons of the mesh's cut, below the static level
    (:func:`polygon_modes`)."""
    from .meshsolve import MeshSolver

    solver = MeshSolver(tank, density)
    c, (mom, _), _ = solver.level(np.array([0.0, 0.0, 1.0]), fill, guess=False)
    c = float(c)
    xm = 0.5 * (tank.x_range[0] + tank.x_range[1])
    lat = polygon_modes(tank.roll_section(xm), c, name=f"{tank.name} roll section at x = {xm:g} m", n_modes=n_modes,
                        density=density, divisions=divisions)
    lon = polygon_modes(tank.centre_section(0.0), c, name=f"{tank.name} centre-plane section", n_modes=n_modes,
                        density=density, divisions=divisions)
    V = float(mom[0])
    return TankSlosh(config=tank.name, fill=fill, level_m=c, liquid_volume_m3=V, liquid_mass_kg=density * V,
                     lateral=lat, longitudinal=lon)


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def section_dict(res: SectionSlosh, liquid_mass_kg: float | None = None) -> dict:
    """JSON-ready record of a section's modes (names in docs/slosh.md).

    With ``liquid_mass_kg`` (the 3D liquid), masses are also given in kg as the
    section's mass fractions times that mass (the strip model).
    """
    def kg(frac):
        return None if liquid_mass_kg is None else frac * liquid_mass_kg

    m0_frac = res.fixed_mass_per_m / res.liquid_mass_per_m
    return {
        "section": res.section,
        "level_m": res.level_m,
        "free_surface_width_m": res.free_surface_width_m,
        "area_m2": res.area_m2,
        "liquid_mass_per_m_kg_m": res.liquid_mass_per_m,
        "cg_height_m": res.cg_height_m,
        "modes": [{
            "frequency_hz": m.frequency_hz,
            "omega_rad_s": m.omega_rad_s,
            "symmetry": m.symmetry,
            "mass_fraction": m.mass_fraction,
            "mass_per_m_kg_m": m.mass_per_m,
            "mass_kg": kg(m.mass_fraction),
            "pendulum_length_m": m.pendulum_length_m,
            "stiffness_per_m_N_m2": m.stiffness_per_m,
            "height_m": _num(m.height_m),
            "hinge_height_m": _num(m.hinge_height_m),
        } for m in res.modes],
        "fixed": {"mass_fraction": m0_frac, "mass_per_m_kg_m": res.fixed_mass_per_m, "mass_kg": kg(m0_frac),
                  "height_m": res.fixed_height_m},
        "mesh": {"size_m": res.mesh_size_m, "triangles": res.n_triangles, "nodes": res.n_nodes},
    }


def tank_dict(res: TankSlosh) -> dict:
    return {
        "config": res.config,
        "fill": res.fill,
        "density_kg_m3": res.lateral.density_kg_m3,
        "free_surface_level_m": res.level_m,
        "liquid_volume_m3": res.liquid_volume_m3,
        "liquid_mass_kg": res.liquid_mass_kg,
        "lateral_hz": res.lateral.frequencies_hz,
        "longitudinal_hz": res.longitudinal.frequencies_hz,
        "lateral": section_dict(res.lateral, res.liquid_mass_kg),
        "longitudinal": section_dict(res.longitudinal, res.liquid_mass_kg),
    }


def _rectangle_hz(length: float, depth: float, n_modes: int) -> list:
    """The first ``n_modes`` frequencies (Hz) of a rectangle of ``length`` and liquid ``depth`` (m):
    omega_n^2 = g k_n tanh(k_n h), k_n = n pi / L (odd n antisymmetric, even n symmetric)."""
    return [math.sqrt(G * k * math.tanh(k * depth)) / (2 * math.pi) for k in (n * math.pi / length for n in range(1, n_modes + 1))]


def partitioned_modes(tank, fills, n_modes: int = 4, density: float = DEFAULT_DENSITY) -> dict:
    """Sloshing modes of a tank with bulkheads (each compartment filled on its own, ``fills`` rear to front)
    and / or transverse baffles, as a JSON-ready record (names in docs/slosh.md): per compartment its
    static level and liquid, its lateral modes (the roll section at its mid-station cut at its level) and
    per baffled bay the longitudinal modes of the bay's piece of the centre-plane section (FE; a piece not
    symmetric about its mid-station: the rectangle of its length and mean depth, ``closed_form``). The
    whole tank's ``lateral_hz`` / ``longitudinal_hz`` are those of the compartment and bay with the lowest
    first longitudinal frequency (the longest bay). An empty or full compartment has no free surface."""
    from .compartments import check_fills

    fills = check_fills(tank, fills)
    comps = []
    for (x0, x1), fl in zip(tank.compartment_ranges, fills):
        ct = tank.compartment(x0, x1)
        rec = {"x_range_m": [x0, x1], "fill": fl, "volume_m3": ct.volume, "liquid_mass_kg": density * fl * ct.volume,
               "baffles_m": list(ct.baffles)}
        if not 0.0 < fl < 1.0:
            rec.update({"free_surface": False, "lateral_hz": [], "longitudinal_hz": [], "bays": []})
            comps.append(rec)
            continue
        c = float(LiquidSolver(ct, density).level(np.array([0.0, 0.0, 1.0]), fl, guess=False)[0])
        xm = 0.5 * (x0 + x1)
        zl, zh, sy, sz = (float(a[0]) for a in tank.profile(np.array([xm])))
        if abs(sy - sz) > 1e-9 * max(sy, sz):
            raise TankmjError("scaling", f"the roll section of {tank.name} at x = {xm:g} m is not similar to the reference "
                                         f"section; only 'similar' scaling is supported for slosh")
        lat = _scaled(section_modes(tank.roll, (c - zl) / sz, n_modes=n_modes, density=density), sz, zl)
        bays = []
        for b in bay_modes(ct, c, density, n_modes):
            if b.modes is not None:
                hz, sec = b.modes.frequencies_hz, section_dict(b.modes, rec["liquid_mass_kg"])
            else:
                hz, sec = _rectangle_hz(b.x1 - b.x0, _mean_depth(ct, b.x0, b.x1, c), n_modes), None
            bays.append({"x_range_m": [b.x0, b.x1], "free_surface_length_m": b.width_m, "longitudinal_hz": hz,
                         "closed_form": b.closed_form, "longitudinal": sec})
        longest = min(bays, key=lambda r: r["longitudinal_hz"][0])
        rec.update({"free_surface": True, "free_surface_level_m": c, "lateral_hz": lat.frequencies_hz,
                    "longitudinal_hz": longest["longitudinal_hz"], "lateral": section_dict(lat, rec["liquid_mass_kg"]),
                    "bays": bays})
        comps.append(rec)
    wet = [r for r in comps if r["free_surface"]]
    low = min(wet, key=lambda r: r["longitudinal_hz"][0]) if wet else None
    return {"config": tank.name, "fills": list(fills), "density_kg_m3": density, "bulkheads_m": list(tank.bulkheads),
            "baffles_m": list(tank.baffles), "liquid_mass_kg": sum(r["liquid_mass_kg"] for r in comps),
            "lateral_hz": low["lateral_hz"] if low else [], "longitudinal_hz": low["longitudinal_hz"] if low else [],
            "compartments": comps}


# --- the dynamic liquid in the vehicle (docs/slosh.md, "In the vehicle") ------------------------------------

@dataclass(frozen=True)
class VehicleSlosh:
    """The slosh modes of a tank at a fill, as the vehicle kernel uses them: mode records in pairs (x: the
    first longitudinal mode, y: the first lateral one), one pair per compartment, rear to front (one pair
    for a tank without bulkheads).

    ``omega_rad_s``: the modes' circular frequencies (nan: a compartment without a free surface, an empty
    or full one: its records do nothing); ``share``: the first mode's share of its compartment's static cg
    shift, phi_1 = m_1 l_1 / (rho W^3 / 12) (the strip model's sum rule: sum_n m_n l_n = rho W^3 / 12 for
    a free surface of width W, the metacentric shift of the kineto-static liquid); ``height_m``: the
    tank-frame height of the mode's equivalent mass (where its spring force acts); ``dcg_dslope_m``:
    d cg_k / d slope_k of the compartment's liquid at rest (m per unit slope f_k / f_z); ``mass_kg``: the
    whole liquid. Per mode, for compartments: ``mode_mass_kg`` its compartment's liquid (default: the whole
    liquid), ``weight`` its weight in the effective slope at which the combined table is read (default:
    ``share``), ``compartments`` the compartments' labels and ``fills`` their fills.
    """

    fill: float
    omega_rad_s: tuple
    share: tuple
    height_m: tuple
    dcg_dslope_m: tuple
    mass_kg: float
    mode_mass_kg: tuple = ()
    weight: tuple = ()
    compartments: tuple = ()
    fills: tuple = ()

    @property
    def n_modes(self) -> int:
        return len(self.omega_rad_s)

    @property
    def frequency_hz(self) -> tuple:
        return tuple(w / (2 * math.pi) for w in self.omega_rad_s)

    @property
    def masses(self) -> tuple:
        return self.mode_mass_kg or (self.mass_kg,) * self.n_modes

    @property
    def weights(self) -> tuple:
        return self.weight or self.share

    @property
    def fractions(self) -> tuple:
        """Each mode's compartment's share of the liquid's mass (1 for a tank without bulkheads)."""
        return tuple(m / self.mass_kg if self.mass_kg > 0 else 0.0 for m in self.masses)

    @property
    def labels(self) -> tuple:
        """One label per compartment (``c1``, ``c2`` ... rear to front; ``()`` for one)."""
        return self.compartments

    def to_dict(self) -> dict:
        d = {"fill": self.fill, "frequency_hz": [_num(f) for f in self.frequency_hz], "share": list(self.share),
             "height_m": [_num(h) for h in self.height_m], "dcg_dslope_m": list(self.dcg_dslope_m), "mass_kg": self.mass_kg}
        if self.compartments:
            fr = self.frequency_hz
            d["compartments"] = [{"name": n, "fill": f, "mass_kg": self.masses[2 * j],
                                  "longitudinal_hz": _num(fr[2 * j]), "lateral_hz": _num(fr[2 * j + 1]),
                                  "share": list(self.share[2 * j:2 * j + 2]), "weight": list(self.weights[2 * j:2 * j + 2]),
                                  "height_m": [_num(h) for h in self.height_m[2 * j:2 * j + 2]],
                                  "dcg_dslope_m": list(self.dcg_dslope_m[2 * j:2 * j + 2])}
                                 for j, (n, f) in enumerate(zip(self.compartments, self.fills))]
        return d


def _first_antisymmetric(sec: SectionSlosh) -> SloshMode:
    return next(m for m in sec.modes if m.mass_per_m > 0)


@dataclass(frozen=True)
class BayMode:
    """The first longitudinal mode of one baffled bay [x0, x1] at the liquid's static level (tank frame):
    its free surface's length ``width_m``, its share phi of the bay's own static cg shift (strip model:
    m_1 l_1 / (rho W^3 / 12)), circular frequency and the height of its equivalent mass; ``closed_form``:
    the rectangle of the bay's length and mean depth (a bay not symmetric about its mid-station), else the
    FE mode of its piece of the centre-plane section."""

    x0: float
    x1: float
    width_m: float
    share: float
    omega_rad_s: float
    height_m: float
    closed_form: bool
    modes: SectionSlosh | None = None  # the FE modes of the bay's piece (None for the closed form)


def bay_modes(tank, level: float, density: float = DEFAULT_DENSITY, n_modes: int = 4) -> list[BayMode]:
    """The first longitudinal mode of each bay between the baffles of ``tank`` (or of a compartment of it:
    its own bays) at the static ``level`` (tank-frame z, m). The liquid passes the baffles' openings, so
    the statics stay the whole tank's; the sloshing is each bay's."""
    out = []
    bays = tank.bays(*tank.x_range)
    solved: dict = {}  # congruent pieces (equal bays of a straight tank) at the same depth: one FE solve
    for x0, x1 in bays:
        piece, _, z0 = longitudinal_piece(tank.long, x0, x1, name=f"{tank.long.name}[{x0:g},{x1:g}]")
        if piece is not None and z0 < level < z0 + piece.height:
            key = (np.round(np.array(piece.canonical()["segments"]), 9).tobytes(), round(level - z0, 9))
            if key not in solved and len(solved) < MAX_FE_BAYS:
                try:
                    solved[key] = section_modes(piece, level - z0, n_modes=n_modes, density=density)
                except TankmjError as e:
                    if e.field != "fill":  # (a bay too short for the mesh: its closed form below)
                        raise
                    solved[key] = None
            sec = solved.get(key)
            if sec is not None:
                m = _first_antisymmetric(sec)
                W = sec.free_surface_width_m
                out.append(BayMode(x0, x1, W, min(1.0, m.mass_per_m * m.pendulum_length_m / (density * W**3 / 12.0)),
                                   m.omega_rad_s, m.height_m + z0, False, sec))
                continue
        x = np.linspace(x0, x1, 401)
        zl, zh, _, _ = tank.profile(x)
        wet = (zl < level) & (zh > level)
        W = float((x1 - x0) * np.count_nonzero(wet) / len(x))
        hm = _mean_depth(tank, x0, x1, level)
        kk = math.pi / (x1 - x0)
        out.append(BayMode(x0, x1, W, 96.0 / math.pi**4, math.sqrt(G * kk * math.tanh(kk * hm)),
                           level - (2.0 / kk) * math.tanh(kk * hm / 2.0), True))
    return out


def baffled_longitudinal(tank, level: float, width_m: float, density: float = DEFAULT_DENSITY):
    """(omega, share, height) of the one longitudinal mode record of a baffled tank (or compartment) whose
    centre-plane free surface is ``width_m`` long at ``level``: the frequency and mass height of its
    longest bay, and the share of the tank's static cg shift the bays' modes carry together,
    phi = sum_b phi_b W_b^3 / W^3 (strip model: a bay's free surface of length W_b sloshes about its own
    centre; the parallel-axis part of the tank's shift, the liquid passing between bays through the
    openings, is slower and left to the kineto-static state). With the tank's own share in its place
    (phi ~ 0.99 at the bay's higher frequency) the mode's equivalent mass phi J omega^2 / g came to ~8
    times the liquid and the vehicle run diverged."""
    bays = bay_modes(tank, level, density)
    longest = max(bays, key=lambda b: b.x1 - b.x0)
    phi = sum(b.share * b.width_m**3 for b in bays) / width_m**3
    return longest.omega_rad_s, min(1.0, phi), longest.height_m


def vehicle_slosh(tank, fill: float, table, density: float = DEFAULT_DENSITY) -> VehicleSlosh:
    """The kernel's mode parameters for ``tank`` at ``fill`` with its liquid ``table`` (a
    :class:`~tankmj.liquid.table.LiquidTable` of the same tank, fill and density). A design with
    transverse baffles (``baffles_m``) gets one longitudinal record of its bays
    (:func:`baffled_longitudinal`: the longest bay's frequency, the bays' share); the lateral mode and the
    static state stay the tank's."""
    res = tank_modes(tank, fill, n_modes=4, density=density)
    om, share, h, J = [], [], [], []
    eps = 0.01
    for k, sec in enumerate((res.longitudinal, res.lateral)):
        m = _first_antisymmetric(sec)
        W = sec.free_surface_width_m
        if k == 0 and tank.baffles:
            w0, phi0, h0 = baffled_longitudinal(tank, res.level_m, W, density)
            om.append(w0)
            share.append(phi0)
            h.append(h0)
        else:
            om.append(m.omega_rad_s)
            share.append(min(1.0, m.mass_per_m * m.pendulum_length_m / (sec.density_kg_m3 * W**3 / 12.0)))
            h.append(m.height_m)
        f = np.zeros(3)
        f[2] = -1.0
        f[k] = -eps  # slope f_k / f_z = +eps
        hi = table.lookup(*f)[k]
        f[k] = eps
        lo = table.lookup(*f)[k]
        J.append(float((hi - lo) / (2 * eps)))
    return VehicleSlosh(fill=float(fill), omega_rad_s=tuple(om), share=tuple(share), height_m=tuple(h),
                        dcg_dslope_m=tuple(J), mass_kg=float(table.mass_kg))


def _mean_depth(tank, x0: float, x1: float, level: float) -> float:
    x = np.linspace(x0, x1, 401)
    zl, zh, _, _ = tank.profile(x)
    depth = np.clip(np.minimum(level, zh) - zl, 0.0, None)
    return float(np.trapezoid(depth, x) / (x1 - x0))


def longitudinal_piece(long: ConvexSection, x0: float, x1: float, name: str = "piece"):
    """The part x0 <= h <= x1 of the centre-plane section ``long`` as a section of its own, centred on
    h = 0 and with its bottom at v = 0: ``(section, xm, z0)`` (its mid-station and the tank-frame height of
    its bottom), or ``(None, xm, z0)`` when the piece is not symmetric about its mid-station (the FE modes
    are of symmetric sections). The curved pieces are polygons of ~1 cm chords (flat ones exact)."""
    xm = 0.5 * (x0 + x1)
    L = x1 - x0
    j = long.junction_h()
    h = np.unique(np.concatenate([[x0, x1], j[(j > x0) & (j < x1)], np.linspace(x0, x1, max(65, int(L / 0.01) + 1))]))
    lo, up = long.lower(h), long.upper(h)
    tol = 1e-9 * max(long.height, 1.0)
    sym = bool(np.all(np.abs(long.lower(2 * xm - h) - lo) <= tol) and np.all(np.abs(long.upper(2 * xm - h) - up) <= tol))
    z0 = float(lo.min())
    if not sym:
        return None, xm, z0

    def chain(px, pv):  # drop collinear interior points (flat walls stay one segment)
        keep = [0]
        for i in range(1, len(px) - 1):
            a, b = keep[-1], i + 1
            cr = (px[i] - px[a]) * (pv[b] - pv[a]) - (pv[i] - pv[a]) * (px[b] - px[a])
            if abs(cr) > 1e-12 * max(L, 1.0) ** 2:
                keep.append(i)
        keep.append(len(px) - 1)
        return px[keep], pv[keep]

    hh = h - xm
    pts = [chain(hh, lo - z0), chain(hh[::-1], up[::-1] - z0)]
    P = np.concatenate([np.stack(c, -1) for c in pts], 0)  # CCW: bottom left to right, top right to left
    segs = [(*P[i], *P[(i + 1) % len(P)]) for i in range(len(P))]
    return ConvexSection([], segs, name=name), xm, z0


def compartment_slosh(tank, fills, table, density: float = DEFAULT_DENSITY) -> VehicleSlosh:
    """The kernel's mode records for a tank with bulkheads (``tank.bulkheads``), one fill per compartment,
    and its combined liquid ``table`` (:class:`~tankmj.liquid.compartments.CompartmentSolver`'s). Each
    compartment [x0, x1] gets its own pair of modes (docs/slosh.md, "Compartments"):

    - its static level: the free surface that holds its own fill (its own solver);
    - lateral: the first antisymmetric mode of the roll-plane section at its mid-station cut at that level;
    - longitudinal: the first antisymmetric mode of its own piece of the centre-plane section (between its
      bulkheads) cut at that level; a piece not symmetric about its mid-station (an end compartment of a
      tank with shaped heads) is taken as the rectangle of its length and mean depth (the closed form);
      baffles inside it keep their treatment (:func:`baffled_longitudinal`: the frequency and mass height of
      its longest bay, the share of its bays);
    - share, height: as for a whole tank (:func:`vehicle_slosh`); dcg/dslope: of its own liquid at rest;
      its mass fraction frac = m_c / M; the mode's weight in the effective slope of the combined table
      w = frac phi J_c / J (J: the combined table's dcg/dslope), so that the combined cg moves by the sum of
      the compartments' modal offsets frac phi J_c (s - s_ks) to first order.

    An empty or full compartment (no free surface) gets records that do nothing (nan frequency)."""
    from .compartments import check_fills

    fills = check_fills(tank, fills)
    M = float(table.mass_kg)
    eps = 0.01
    J_tab = []
    for k in range(2):
        f = np.array([0.0, 0.0, -1.0])
        f[k] = -eps
        hi = table.lookup(*f)[k]
        f[k] = eps
        lo = table.lookup(*f)[k]
        J_tab.append(float((hi - lo) / (2 * eps)))
    om, share, h, J, mass, w, names = [], [], [], [], [], [], []
    for j, ((x0, x1), fl) in enumerate(zip(tank.compartment_ranges, fills)):
        names.append(f"c{j + 1}")
        ct = tank.compartment(x0, x1)
        solver = LiquidSolver(ct, density)
        m_c = density * fl * ct.volume
        if not 0.0 < fl < 1.0:
            om += [math.nan] * 2
            share += [0.0] * 2
            h += [math.nan] * 2
            J += [0.0] * 2
            mass += [0.0] * 2
            w += [0.0] * 2
            continue
        c, _, _ = solver.level(np.array([0.0, 0.0, 1.0]), fl, guess=False)
        c = float(c)
        xm = 0.5 * (x0 + x1)
        zl, zh, sy, sz = (float(a[0]) for a in tank.profile(np.array([xm])))
        if abs(sy - sz) > 1e-9 * max(sy, sz):
            raise TankmjError("scaling", f"the roll section of {tank.name} at x = {xm:g} m is not similar to the reference "
                                         f"section; only 'similar' scaling is supported for slosh")
        lat = _scaled(section_modes(tank.roll, (c - zl) / sz, n_modes=4, density=density), sz, zl)
        piece, _, z0 = longitudinal_piece(tank.long, x0, x1, name=f"{tank.long.name}[{x0:g},{x1:g}]")
        lon = section_modes(piece, c - z0, n_modes=4, density=density) if piece is not None else None
        for k in range(2):
            if k == 1 or lon is not None:
                sec = lat if k == 1 else lon
                m = _first_antisymmetric(sec)
                W = sec.free_surface_width_m
                omega, phi = m.omega_rad_s, min(1.0, m.mass_per_m * m.pendulum_length_m / (density * W**3 / 12.0))
                hk = m.height_m + (z0 if k == 0 else 0.0)
            else:  # the rectangle of the compartment's length and mean depth (its first mode, closed form)
                Lc = x1 - x0
                hm = _mean_depth(tank, x0, x1, c)
                kk = math.pi / Lc
                omega, phi = math.sqrt(G * kk * math.tanh(kk * hm)), min(1.0, 96.0 / math.pi**4)
                hk = c - (2.0 / kk) * math.tanh(kk * hm / 2.0)
                x = np.linspace(x0, x1, 401)
                zl, zh, _, _ = tank.profile(x)
                W = float(Lc * np.count_nonzero((zl < c) & (zh > c)) / len(x))
            if k == 0 and ct.baffles:  # its bays' record (baffled_longitudinal), of its own free surface
                omega, phi, hk = baffled_longitudinal(ct, c, W, density)
            f = np.zeros(3)
            f[2] = -1.0
            f[k] = -eps
            hi = solver.solve_direction(f, fl, with_static=False).cg_m[k]
            f[k] = eps
            lo = solver.solve_direction(f, fl, with_static=False).cg_m[k]
            Jc = float((hi - lo) / (2 * eps))
            om.append(float(omega))
            share.append(float(phi))
            h.append(float(hk))
            J.append(Jc)
            mass.append(float(m_c))
            w.append(float((m_c / M) * phi * Jc / J_tab[k]) if J_tab[k] != 0.0 else 0.0)
    return VehicleSlosh(fill=float(table.fill), omega_rad_s=tuple(om),
                        share=tuple(share), height_m=tuple(h), dcg_dslope_m=tuple(J), mass_kg=M, mode_mass_kg=tuple(mass),
                        weight=tuple(w), compartments=tuple(names), fills=tuple(float(x) for x in fills))
