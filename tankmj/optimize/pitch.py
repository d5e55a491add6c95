"""Pitch-plane (and 3D) optimisation of the eight-arc longitudinal section: thesis sections 2.4 and 3.5.

Design vector chi = {H, L, R2, R3, R4, Z3, Z4, Zc3} (eqs. 2.11-2.18 give R1, R5).
Objectives at a fill ratio beta and a braking deceleration a_x (section 2.4):

- ``dx``: U_x, the longitudinal cg shift dX (eq. 2.38);
- ``dz``: U_z, the vertical cg shift dZ (eq. 2.39);
- ``zcg``: U_zcg, the cg height under the deceleration (eq. 2.40; a_x = 0 is Table 2.3's static case);
- ``xz``: U_xz = l1 dX/dX* + l2 dZ/dZ* (eq. 2.41), normalised by a uniform-section tank of the
  same volume, height and lateral section at the same fill and deceleration.

Constraints (section 2.4): H <= 2.04 m, width 2.44 m, volume = 47.674 m^3, wall area <= 103.52 m^2,
L <= 16.20 m, every radius >= 0.39 m, and the ordering Z3 <= Zc3 <= Z4 of section 2.2.1. The
perimeter limit of 6.63 m (the DOT 406 cross-section) is applied to the roll-plane section of a 3D
tank; the 2D model's 2.44 m wide rectangle has a perimeter of 2 (2.44 + H) > 6.63 m for any useful
height, so there it cannot apply (see docs/optimisation.md).

Lateral section: ``rectangular`` (the 2D model of section 2.2.2: width 2.44 m, liquid = longitudinal
section below the free surface times the width: solved in the plane, fast), ``circular`` (3D: a
circle of the local height, eqs. 3.27-3.28) or any roll section (3D, full kineto-static solve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TankmjError
from ..liquid.solve import LiquidSolver
from ..tank.arcs import FLAT_CURVATURE, MIN_RADIUS_M, EightArc, design_curvatures
from ..tank.section import ConvexSection, circular, rectangular
from ..tank.tank3d import Tank
from .core import Evaluation, Memoized, multistart
from .plane import plane_liquid

VARS = ("H", "L", "R2", "R3", "R4", "Z3", "Z4", "Zc3")
OBJECTIVES = ("dx", "dz", "zcg", "xz")


@dataclass
class Limits:
    """Section 2.4's constraints (sources in the field comments)."""

    H_max: float = 2.04  # m, overall height (section 2.4)
    width: float = 2.44  # m, overall width (section 2.4, ref. [78])
    volume: float = 47.674  # m^3, DOT 406 (section 2.2.1)
    area_max: float = 103.52  # m^2, DOT 406 wall area (section 2.2.1: 103.5168)
    perimeter_max: float = 6.63  # m, DOT 406 cross-section perimeter (section 2.2.1)
    L_max: float = 16.20  # m (section 2.4; section 3.5 says 16.02)
    r_min: float = MIN_RADIUS_M  # m (section 2.2.1, ref. [1])
    L_min: float = 6.0  # m, assumed search bound
    R_max: float = 8.0  # m, assumed search bound for R2, R3, R4


def arc_constraints(chi, H_max, size_max, r_min):
    """Inequalities g >= 0 of an eight-arc design vector {H, L (or W), R2, R3, R4, Z3, Z4, Zc3}:
    the bounds on H and L, the order Z3 <= Zc3 <= Z4 (section 2.2.1), points 3 and 4 on the end arc,
    and 0 <= 1/R1, 1/R5 <= 1/r_min."""
    H, S, R2, R3, R4, Z3, Z4, Zc3 = chi
    g = [H_max - H, size_max - S, Zc3 - Z3, Z4 - Zc3, R3 - (Zc3 - Z3), R3 - (Z4 - Zc3), H - Z4, Z3]
    try:
        k1, k5 = design_curvatures(chi)
    except (ZeroDivisionError, ValueError):
        k1 = k5 = -1.0
    return g + [1.0 / r_min - k1, k1, 1.0 / r_min - k5, k5]


def radii_from_design(chi):
    """(R1, R5) of a design vector, inf where the arc is flatter than FLAT_CURVATURE (or concave)."""
    k1, k5 = design_curvatures(chi)
    return (1.0 / k1 if k1 > FLAT_CURVATURE else math.inf, 1.0 / k5 if k5 > FLAT_CURVATURE else math.inf)


class PitchProblem(Memoized):
    def __init__(self, objective="dx", fill=0.5, ax_g=0.6, lateral="rectangular", weights=(0.5, 0.5), limits=None):
        if objective not in OBJECTIVES:
            raise TankmjError("objective", f"unknown objective {objective!r}; allowed: {', '.join(OBJECTIVES)}")
        if not (0.0 < fill < 1.0):
            raise TankmjError("fill", f"must be in (0, 1), got {fill:g}")
        if not (math.isfinite(ax_g) and 0.0 <= ax_g <= 1.5):
            raise TankmjError("ax", f"deceleration magnitude must be in [0, 1.5] g, got {ax_g:g}")
        if objective in ("dx", "dz", "xz") and ax_g == 0:
            raise TankmjError("ax", f"objective {objective} needs a deceleration > 0")
        l1, l2 = weights
        if not (l1 >= 0 and l2 >= 0 and abs(l1 + l2 - 1) < 1e-9):
            raise TankmjError("weights", f"must be two non-negative numbers summing to 1, got {l1:g} {l2:g}")
        self.objective, self.fill, self.ax, self.weights = objective, float(fill), float(ax_g), (l1, l2)
        self.lim = limits or Limits()
        self.lateral = lateral
        self.two_d = isinstance(lateral, str) and lateral == "rectangular"
        # finite-difference step of SLSQP's gradients: the plane solve is smooth to ~1e-12, the 3D
        # solve (quadrature panels that move with the free surface) to ~1e-9, so it needs a longer step
        self.fd_step = 1.49e-8 if self.two_d else 1e-5
        self._cache = {}
        self._levels = (None, None)
        self.n_eval = 0
        if self.objective == "xz":
            self._ref = self._reference_shifts()

    # --- one design ---------------------------------------------------------------------------
    def roll_section(self, H) -> ConvexSection:
        if self.two_d:
            return rectangular(self.lim.width, H)
        if isinstance(self.lateral, str) and self.lateral == "circular":
            return circular(H)
        return self.lateral  # a ConvexSection, scaled to the local height

    def build(self, chi) -> Tank:
        """The design's tank. R1 and R5 from eqs. 2.11-2.17 through their curvatures: a bottom or top
        that comes out flat or slightly concave is built flat, so the geometry (and the objective)
        stays continuous where SLSQP steps just past the constraint 1/R1 >= 0."""
        R1, R5 = radii_from_design(chi)
        H, L, R2, R3, R4, Z3, Z4, Zc3 = chi
        sec = EightArc.from_radii(H, L, R1, R2, R3, R4, R5, Zc3, name="optimised", min_radius=0.0)
        roll = self.roll_section(chi[0])
        return Tank(sec.section, roll, scaling="height" if self.two_d else "similar", name="optimised", meta={"eight_arc": sec})

    def shifts(self, tank: Tank):
        """(dX, dZ, Z under deceleration, static Z) for the problem's fill and deceleration."""
        if self.two_d:  # warm-started from the previous design's levels (finite-difference neighbours)
            c0, c1 = self._levels
            s0 = plane_liquid(tank.long, self.fill, 0.0, c0=c0)
            s1 = plane_liquid(tank.long, self.fill, -self.ax, c0=c1) if self.ax > 0 else s0
            self._levels = (s0.level, s1.level)
            return s1.cg[0] - s0.cg[0], s1.cg[1] - s0.cg[1], s1.cg[1], s0.cg[1]
        solver = LiquidSolver(tank)
        st = solver.solve(self.fill, ax_g=-self.ax)
        return st.shift_m[0], st.shift_m[2], st.cg_m[2], st.static_cg_m[2]

    def _reference_shifts(self):
        """dX*, dZ* of a uniform-section tank of the same volume (eq. 2.41's normalisation)."""
        H = self.lim.H_max
        roll = self.roll_section(H)
        area = roll.area if not self.two_d else self.lim.width * H
        L = self.lim.volume / area
        inf = math.inf
        sec = EightArc.from_radii(H, L, inf, inf, inf, inf, inf, None, name="uniform")
        tank = Tank(sec.section, roll, scaling="height" if self.two_d else "similar")
        dx, dz, _, _ = self.shifts(tank)
        return dx, dz

    def wall_area(self, tank: Tank) -> float:
        if self.two_d:  # two flat side walls + the band round the longitudinal section
            return 2 * tank.long.area + self.lim.width * tank.long.perimeter
        return tank.surface_area

    def _evaluate(self, chi) -> Evaluation:
        """The design ``chi`` evaluated (:meth:`Memoized.evaluate` calls it once per design)."""
        lim = self.lim
        H = chi[0]
        g = arc_constraints(chi, lim.H_max, lim.L_max, lim.r_min)
        try:
            tank = self.build(chi)
        except TankmjError as e:
            ev = Evaluation(False, 1e3, np.array(g + [-1.0, -1.0]), -1.0, {"error": str(e)})
            return ev
        vol = tank.volume
        area = self.wall_area(tank)
        # the cross-section's perimeter at the full height (the 2D model's 2.44 m x H rectangle too): what the
        # DOT 406 limit is about, applied to a 3D tank only (module docstring); the longitudinal section's own
        # perimeter (the one the design's figure shows) beside it
        perim = tank.roll.perimeter * (H / tank.roll.height)
        g += [(lim.area_max - area) / lim.area_max, (lim.perimeter_max - perim) / lim.perimeter_max if not self.two_d else 1.0]
        dx, dz, zcg, z0 = self.shifts(tank)
        if self.objective == "dx":
            obj = dx
        elif self.objective == "dz":
            obj = dz
        elif self.objective == "zcg":
            obj = zcg
        else:
            l1, l2 = self.weights
            obj = l1 * dx / self._ref[0] + l2 * dz / self._ref[1]
        ev = Evaluation(
            True,
            float(obj),
            np.array(g),
            (vol - lim.volume) / lim.volume,
            {"dX_m": dx, "dZ_m": dz, "Zcg_m": zcg, "Zcg0_m": z0, "volume_m3": vol, "wall_area_m2": area, "perimeter_m": perim,
             "long_perimeter_m": tank.long.perimeter},
        )
        return ev

    # --- the search --------------------------------------------------------------------------------
    def bounds(self):
        lim = self.lim
        return [(1.0, lim.H_max), (lim.L_min, lim.L_max), (lim.r_min, lim.R_max), (lim.r_min, lim.R_max),
                (lim.r_min, lim.R_max), (0.0, lim.H_max), (0.0, lim.H_max), (0.0, lim.H_max)]

    def record(self, chi) -> dict:
        """Design vector, derived radii and the evaluation, for tables and design files."""
        ev = self.evaluate(chi)
        e = self.build(chi).meta["eight_arc"]
        d = {k: float(v) for k, v in zip(VARS, chi)}
        d.update({"R1": e.R1, "R5": e.R5})
        d.update({k: float(v) for k, v in ev.info.items()})
        d["objective"] = ev.objective
        return d

    def starts(self, n, seed=0):
        """Feasible-ish starting designs: random in the bounds, volume matched by the length."""
        rng = np.random.default_rng(seed)
        out = []
        tries = 0
        while len(out) < n and tries < 200 * n:
            tries += 1
            # low, long tanks too (the cg-height optimum, Table 2.3); a 3D tank's section shrinks with H^2,
            # so only nearly full-height starts can hold the volume within L_max
            H = rng.uniform(1.1 if self.two_d else 0.85 * self.lim.H_max, self.lim.H_max)
            R2, R3, R4 = rng.uniform(self.lim.r_min, 1.5, 3)
            Zc3 = rng.uniform(0.3, 0.7) * H
            Z3 = Zc3 - rng.uniform(0.1, 0.9) * min(R3, Zc3)
            Z4 = Zc3 + rng.uniform(0.1, 0.9) * min(R3, H - Zc3)
            for L in np.linspace(self.lim.L_min + 1, self.lim.L_max, 12):
                chi = np.array([H, L, R2, R3, R4, Z3, Z4, Zc3])
                ev = self.evaluate(chi)
                if ev.ok and np.all(ev.cons[:-2] >= -1e-9) and ev.eq > -0.05:
                    # scale L to meet the volume (volume is nearly linear in L)
                    for _ in range(3):
                        ev = self.evaluate(chi)
                        if not ev.ok:
                            break
                        chi[1] = min(self.lim.L_max, chi[1] * (1.0 - ev.eq))  # volume ~ proportional to L
                    ev = self.evaluate(chi)
                    if ev.ok and abs(ev.eq) < 0.02:
                        out.append(chi.copy())
                    break
        return out

    EQUALITY_NAME = "volume = 47.674 m3"
    CONSTRAINT_NAMES = ("H <= H_max", "L <= L_max", "Z3 <= Zc3", "Zc3 <= Z4", "Zc3 - Z3 <= R3", "Z4 - Zc3 <= R3",
                        "Z4 <= H", "Z3 >= 0", "R1 >= r_min", "R1 > 0", "R5 >= r_min", "R5 > 0", "wall area", "perimeter")

    def solve(self, n_starts=4, seed=0, maxiter=150, progress=None, x0=None):
        return multistart(self, n_starts, seed, maxiter, progress, x0)
