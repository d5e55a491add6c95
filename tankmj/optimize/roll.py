"""Roll-plane optimisation of Kang's generic symmetric cross-section of eight arcs (thesis ref. [30]).

The section is the eight-arc construction of :mod:`tankmj.tank.arcs` with the
width W in place of L: chi = {H, W, R2, R3, R4, Z3, Z4, Zc3}. The liquid is
the cross-section below the free surface under a lateral acceleration a_y
(kineto-static, :mod:`tankmj.optimize.plane`). Objectives (the thesis's
nomenclature after Kang):

- ``dy``: lateral cg shift |dY| at one fill;
- ``mo``: overturning moment of the liquid about the bottom centre per unit
  weight, U_Mo = |Y| + a_y Z (the lateral shift plus the lever of the lateral
  force at the cg height);
- ``yz``: l1 |dY|/|dY*| + l2 Z/Z*, normalised by the circular section of the
  same area at the same fill and a_y;
- ``sum-dy`` (U_SigmaY) and ``sum-yz`` (U_SigmaYZ): those summed over fills
  spread evenly across a range.

Constraints: area = the reference tank's cross-section (T3's circle,
pi 1.02^2 = 3.2685 m^2, so that T5 can hold T3's volume), width <= 2.44 m,
height <= 2.04 m, perimeter <= 6.63 m (DOT 406), every radius >= 0.39 m.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import TankmjError
from ..tank.arcs import MIN_RADIUS_M, EightArc
from ..tank.section import ConvexSection, circular
from .core import Evaluation, Memoized, multistart
from .pitch import arc_constraints, radii_from_design
from .plane import plane_liquid

ROLL_VARS = ("H", "W", "R2", "R3", "R4", "Z3", "Z4", "Zc3")
ROLL_OBJECTIVES = ("dy", "mo", "yz", "sum-dy", "sum-yz")


class RollProblem(Memoized):
    EQUALITY_NAME = "cross-section area = reference"
    CONSTRAINT_NAMES = ("H <= H_max", "W <= W_max", "Z3 <= Zc3", "Zc3 <= Z4", "Zc3 - Z3 <= R3", "Z4 - Zc3 <= R3",
                        "Z4 <= H", "Z3 >= 0", "R1 >= r_min", "R1 > 0", "R5 >= r_min", "R5 > 0", "perimeter")

    def __init__(self, objective="sum-yz", fills=(0.5,), ay_g=0.3, weights=(0.5, 0.5), area_m2=None,
                 H_max=2.04, W_max=2.44, perimeter_max=6.63, r_min=MIN_RADIUS_M):
        if objective not in ROLL_OBJECTIVES:
            raise TankmjError("objective", f"unknown objective {objective!r}; allowed: {', '.join(ROLL_OBJECTIVES)}")
        fills = tuple(float(f) for f in fills)
        for f in fills:
            if not (0.0 < f < 1.0):
                raise TankmjError("fill", f"must be in (0, 1), got {f:g}")
        if not objective.startswith("sum") and len(fills) != 1:
            raise TankmjError("fill", f"objective {objective} takes one fill (use sum-dy or sum-yz for a range)")
        if not (math.isfinite(ay_g) and 0 < ay_g <= 1.0):
            raise TankmjError("ay", f"lateral acceleration must be in (0, 1] g, got {ay_g:g}")
        l1, l2 = weights
        if not (l1 >= 0 and l2 >= 0 and abs(l1 + l2 - 1) < 1e-9):
            raise TankmjError("weights", f"must be two non-negative numbers summing to 1, got {l1:g} {l2:g}")
        self.objective, self.fills, self.ay, self.weights = objective, fills, float(ay_g), (l1, l2)
        self.H_max, self.W_max, self.P_max, self.r_min = H_max, W_max, perimeter_max, r_min
        self.area = float(area_m2) if area_m2 else math.pi * (H_max / 2) ** 2
        if self.area >= H_max * W_max:
            raise TankmjError("area", f"{self.area:.4g} m^2 cannot fit in {W_max:g} x {H_max:g} m")
        self._cache = {}
        self._levels = {}
        self.n_eval = 0
        ref = circular(2 * math.sqrt(self.area / math.pi))
        self._ref = [self._measures(ref, f) for f in fills]

    def build(self, chi) -> ConvexSection:
        R1, R5 = radii_from_design(chi)
        H, W, R2, R3, R4, Z3, Z4, Zc3 = chi
        return EightArc.from_radii(H, W, R1, R2, R3, R4, R5, Zc3, name="Kang generic arcs (optimised)").section

    def _measures(self, sec, fill, key=None):
        """(|dY|, Z under a_y, static Z) of the liquid in ``sec`` at ``fill``."""
        c0, c1 = self._levels.get((key, fill), (None, None)) if key else (None, None)
        s0 = plane_liquid(sec, fill, 0.0, c0=c0)
        s1 = plane_liquid(sec, fill, self.ay, c0=c1)
        if key:
            self._levels[(key, fill)] = (s0.level, s1.level)
        return abs(s1.cg[0] - s0.cg[0]), s1.cg[1], s0.cg[1]

    def _evaluate(self, chi) -> Evaluation:
        """The design ``chi`` evaluated (:meth:`Memoized.evaluate` calls it once per design)."""
        g = arc_constraints(chi, self.H_max, self.W_max, self.r_min)
        try:
            sec = self.build(chi)
        except (TankmjError, ZeroDivisionError, ValueError) as e:
            ev = Evaluation(False, 1e3, np.array(g + [-1.0]), -1.0, {"error": str(e)})
            return ev
        g.append((self.P_max - sec.perimeter) / self.P_max)
        l1, l2 = self.weights
        total, dys, zs = 0.0, [], []
        for f, (dy_ref, z_ref, _) in zip(self.fills, self._ref):
            dy, z, z0 = self._measures(sec, f, key="run")
            dys.append(dy)
            zs.append(z)
            if self.objective in ("dy", "sum-dy"):
                total += dy
            elif self.objective == "mo":
                total += dy + self.ay * z
            else:
                total += l1 * dy / dy_ref + l2 * z / z_ref
        ev = Evaluation(True, float(total), np.array(g), (sec.area - self.area) / self.area,
                        {"dY_m": dys, "Z_m": zs, "area_m2": sec.area, "perimeter_m": sec.perimeter})
        return ev

    def bounds(self):
        r = self.r_min
        return [(1.0, self.H_max), (1.2, self.W_max), (r, 3.0), (r, 3.0), (r, 3.0), (0.0, self.H_max), (0.0, self.H_max), (0.0, self.H_max)]

    def starts(self, n, seed=0):
        """Random designs in the bounds with the area matched by scaling the width."""
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(400 * n):
            if len(out) >= n:
                break
            H = rng.uniform(1.6, self.H_max)
            W = rng.uniform(1.8, self.W_max)
            R2, R3, R4 = rng.uniform(self.r_min, 1.2, 3)
            Zc3 = rng.uniform(0.3, 0.7) * H
            Z3 = Zc3 - rng.uniform(0.1, 0.9) * min(R3, Zc3)
            Z4 = Zc3 + rng.uniform(0.1, 0.9) * min(R3, H - Zc3)
            chi = np.array([H, W, R2, R3, R4, Z3, Z4, Zc3])
            ev = self.evaluate(chi)
            if ev.ok and np.all(ev.cons[:-1] >= -1e-9) and abs(ev.eq) < 0.15:
                out.append(chi)
        return out

    def solve(self, n_starts=4, seed=0, maxiter=150, progress=None, x0=None):
        return multistart(self, n_starts, seed, maxiter, progress, x0)

    def record(self, chi) -> dict:
        ev = self.evaluate(chi)
        d = {k: float(v) for k, v in zip(ROLL_VARS, chi)}
        d["R1"], d["R5"] = radii_from_design(chi)
        d.update({"objective": ev.objective, "area_m2": ev.info["area_m2"], "perimeter_m": ev.info["perimeter_m"]})
        return d


def conicity(sec: ConvexSection) -> dict:
    """Half-widths at a quarter and three quarters of the height: a 'conical' section is wide low, narrow high."""
    H = sec.height
    w1, w3 = (float(sec.half_width(f * H)) for f in (0.25, 0.75))
    return {"half_width_at_25pc_m": w1, "half_width_at_75pc_m": w3, "taper": (w1 - w3) / max(w1, 1e-12),
            "centroid_height_fraction": float(sec.centroid[1] / H)}
