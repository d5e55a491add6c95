"""Multi-start SLSQP (scipy), the sequential quadratic programming the thesis used (section 2.4).

A problem supplies ``evaluate(x) -> Evaluation`` (objective, inequality
constraints g >= 0, one relative equality), ``bounds()``, ``starts(n, seed)``
and ``CONSTRAINT_NAMES``. Several starts guard against reporting a local
minimum as the optimum; an infeasible problem says which constraint the
starts could not meet.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from ..errors import TankmjError

FEAS_EQ = 1e-5  # relative equality residual accepted as feasible
FEAS_INEQ = -1e-6


@dataclass
class Evaluation:
    ok: bool
    objective: float
    cons: np.ndarray  # inequality constraints g >= 0
    eq: float  # the equality constraint, relative residual
    info: dict = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.ok and abs(self.eq) < FEAS_EQ and bool(np.all(self.cons >= FEAS_INEQ))


class Memoized:
    """A problem whose :meth:`evaluate` computes each design vector once (rounded to 1e-12: SLSQP asks for
    the same point again for the objective, its constraints and their gradients) with its own
    ``_evaluate(chi) -> Evaluation``; ``n_eval`` counts the designs computed."""

    def evaluate(self, chi) -> Evaluation:
        chi = np.asarray(chi, float)
        key = tuple(np.round(chi, 12))
        ev = self._cache.get(key)
        if ev is None:
            self.n_eval += 1
            ev = self._cache[key] = self._evaluate(chi)
        return ev


@dataclass
class OptimResult:
    x: np.ndarray
    evaluation: Evaluation
    runs: list  # (feasible, objective, x, scipy result) per start
    n_eval: int

    @property
    def feasible_starts(self) -> int:
        return sum(1 for r in self.runs if r[0])

    @property
    def spread(self) -> float:
        """Range of the objective over the feasible starts (how rugged the landscape is)."""
        v = [r[1] for r in self.runs if r[0]]
        return float(max(v) - min(v)) if v else float("nan")


def multistart(problem, n_starts=4, seed=0, maxiter=150, progress=None, x0=None) -> OptimResult:
    starts = ([np.asarray(x0, float)] if x0 is not None else []) + problem.starts(n_starts, seed)
    if not starts:
        raise TankmjError("constraints", "no feasible starting design found: the limits leave no room (check volume/area against the bounds)")
    n0 = problem.n_eval
    runs = []
    best = None
    for i, x in enumerate(starts):
        res = minimize(
            lambda v: problem.evaluate(v).objective,
            x,
            method="SLSQP",
            bounds=problem.bounds(),
            constraints=[
                {"type": "ineq", "fun": lambda v: problem.evaluate(v).cons},
                {"type": "eq", "fun": lambda v: problem.evaluate(v).eq * 100.0},
            ],
            options={"maxiter": maxiter, "ftol": 1e-8, "eps": getattr(problem, "fd_step", 1.49e-8)},
        )
        ev = problem.evaluate(res.x)
        runs.append((ev.feasible, ev.objective, res.x, res))
        if progress:
            progress(i + 1, len(starts), ev.objective, ev.feasible)
        if ev.feasible and (best is None or ev.objective < best[1]):
            best = (True, ev.objective, res.x)
    if best is None:
        raise TankmjError("constraints", f"no start converged to a feasible design; the constraint most often violated: {worst_violation(problem, runs)}")
    return OptimResult(best[2], problem.evaluate(best[2]), runs, problem.n_eval - n0)


def worst_violation(problem, runs) -> str:
    count = {}
    for _, _, x, _ in runs:
        ev = problem.evaluate(x)
        if not ev.ok:
            key = "geometry: " + ev.info.get("error", "?")
            count[key] = count.get(key, 0) + 1
            continue
        for name, v in zip(problem.CONSTRAINT_NAMES, ev.cons):
            if v < FEAS_INEQ:
                count[name] = count.get(name, 0) + 1
        if abs(ev.eq) >= FEAS_EQ:
            count[problem.EQUALITY_NAME] = count.get(problem.EQUALITY_NAME, 0) + 1
    return max(count, key=count.get) if count else "none (SLSQP did not converge)"
