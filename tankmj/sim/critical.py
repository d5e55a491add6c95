"""The critical speed of a scenario: the lowest entry speed (``speed_kmh``) at which a wheel lifts off or a
cone is hit, by bisection on runs (``tankmj critical-speed SCENARIO [--set ...] [--json]``, and a sweep's
``[critical_speed]`` table: one search per row, docs/sweeps.md).

A run "fails" when a wheel's vertical force reaches zero (the metrics' ``lift_off_wheel``; the scenario
should end there, ``[end] wheel_lift_off = true``, so a failing run is short), the vehicle rolls over, or
it touches a cone of its road (``cones_hit`` > 0, :mod:`tankmj.sim.course`).
The bisection starts from a bracket [``lo_kmh``, ``hi_kmh``] whose low end passes and high end fails
(checked first: a bracket that does not hold is reported as such, with no critical speed) and halves it
until it is at most ``tol_kmh`` wide; the critical speed is its high end (the lowest speed tried that
failed), the bracket and every run's speed and outcome are in the result. The speed is held by the
scenario's own means (``hold_speed`` or the driver's target speed at the scenario's speed).

:class:`Search` is the bisection as a state machine (the next speed to run, then that run's result), so
that the batch engine can advance many searches together, one run of each per batch."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import TankmjError

LO_KMH, HI_KMH, TOL_KMH = 20.0, 120.0, 0.5  # the default bracket and its final width


def check_bracket(lo_kmh, hi_kmh, tol_kmh, names=("--lo/--hi", "--tol")) -> tuple[float, float, float]:
    """The bracket as floats, or a one-line error naming ``names`` (the CLI's options or a sweep's keys)."""
    for v in (lo_kmh, hi_kmh, tol_kmh):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise TankmjError(names[0] if v is not tol_kmh else names[1], f"must be a number in km/h, got {v!r}")
    if not (0.0 <= lo_kmh < hi_kmh <= 150.0):
        raise TankmjError(names[0], f"must satisfy 0 <= lo < hi <= 150 km/h, got {lo_kmh:g}, {hi_kmh:g}")
    if not (0.0 < tol_kmh <= 50.0):
        raise TankmjError(names[1], f"must be in (0, 50] km/h, got {tol_kmh:g}")
    return float(lo_kmh), float(hi_kmh), float(tol_kmh)


def max_runs(lo_kmh: float, hi_kmh: float, tol_kmh: float) -> int:
    """The most runs a search takes: the bracket's two ends, then the halvings."""
    return 2 + max(0, int(math.ceil(math.log2((hi_kmh - lo_kmh) / tol_kmh))))


def fails(res: dict) -> bool:
    """A run's result counts as a failure (module docstring)."""
    m = res["metrics"]
    return (res["status"] in ("wheel_lift_off", "rolled_over") or m.get("lift_off_wheel") is not None
            or (m.get("cones_hit") or 0) > 0)


def _what(run: dict) -> str:
    """What made a failing run fail, in words."""
    if run["status"] == "rolled_over":
        return "the vehicle rolls over"
    if (run["cones_hit"] or 0) > 0 and run["lift_off_wheel"] is None:
        return f"a cone is hit ({run['cones_hit']})"
    return "a wheel lifts" + (f" and a cone is hit ({run['cones_hit']})" if (run["cones_hit"] or 0) > 0 else "")


class Search:
    """One critical-speed bisection: :meth:`next_speed` (None when done), then :meth:`record` with that
    run's result; :meth:`result` at the end."""

    def __init__(self, lo_kmh: float = LO_KMH, hi_kmh: float = HI_KMH, tol_kmh: float = TOL_KMH):
        self.lo0, self.hi0, self.tol = check_bracket(lo_kmh, hi_kmh, tol_kmh)
        self.lo, self.hi = self.lo0, self.hi0
        self.runs: list[dict] = []
        self.note = None
        self.failed_at_hi = None  # the failing run's summary at the bracket's high end (the critical speed)
        self._pending = self.lo0
        self._phase = "lo"  # "lo": the low end, "hi": the high end, "bisect", "done"

    def next_speed(self) -> float | None:
        return None if self._phase == "done" else self._pending

    def record(self, v: float, res: dict) -> bool:
        """The result of the run at ``v`` (the speed :meth:`next_speed` gave); whether it failed."""
        m = res["metrics"]
        f = fails(res)
        run = {"speed_kmh": v, "failed": f, "status": res["status"], "cones_hit": m.get("cones_hit"),
               "lift_off_wheel": m.get("lift_off_wheel"), "lift_off_cause": m.get("lift_off_cause"),
               "ay_peak_g": m.get("ay_trailer_peak_g"), "simulated_s": res.get("simulated_s", 0.0),
               "wall_s": res.get("wall_s", 0.0)}
        self.runs.append(run)
        if self._phase == "lo":
            if f:
                self.note = f"{_what(run)} already at {self.lo0:g} km/h (the bracket's low end)"
                self._phase = "done"
            else:
                self._phase, self._pending = "hi", self.hi0
            return f
        if self._phase == "hi":
            if not f:
                self.note = f"no wheel lifts, no cone is hit up to {self.hi0:g} km/h (the bracket's high end)"
                self._phase = "done"
                return f
            self.failed_at_hi, self._phase = run, "bisect"
        elif f:
            self.hi, self.failed_at_hi = v, run
        else:
            self.lo = v
        if self.hi - self.lo <= self.tol:
            self._phase = "done"
        else:
            self._pending = 0.5 * (self.lo + self.hi)
        return f

    @property
    def critical_kmh(self) -> float | None:
        return self.hi if self._phase == "done" and self.note is None else None

    def result(self) -> dict:
        """``critical_speed_kmh`` (None without a bracket, then ``note`` says why), ``bracket_kmh``, ``runs``."""
        out = {"tol_kmh": self.tol, "runs": self.runs}
        if self.note is not None:
            lo_failed = self.runs and self.runs[0]["failed"]
            return {**out, "critical_speed_kmh": None, "note": self.note,
                    "bracket_kmh": [None, self.lo0] if lo_failed else [self.hi0, None]}
        return {**out, "critical_speed_kmh": self.critical_kmh, "bracket_kmh": [self.lo, self.hi]}

    def metrics(self) -> dict:
        """The search as a sweep row's metrics: the critical speed, the bracket's low end, the runs it took,
        and the failing run at the critical speed (its wheel and the cause of its lift-off)."""
        at = self.failed_at_hi if self.critical_kmh is not None else None
        return {"critical_speed_kmh": self.critical_kmh,
                "critical_bracket_lo_kmh": self.lo if self.critical_kmh is not None else None,
                "critical_runs": len(self.runs),
                "critical_lift_off_wheel": at["lift_off_wheel"] if at else None,
                "critical_lift_off_cause": at["lift_off_cause"] if at else None,
                "critical_cones_hit": at["cones_hit"] if at else None}


def critical_speed(path: str | Path, overrides=(), lo_kmh: float = LO_KMH, hi_kmh: float = HI_KMH,
                   tol_kmh: float = TOL_KMH, progress=None) -> dict:
    """The critical speed of the scenario file ``path`` with ``overrides`` (module docstring); ``progress``
    is called with each run's (speed, failed)."""
    from .runner import run_one
    from .scenario import load_scenario

    search = Search(lo_kmh, hi_kmh, tol_kmh)
    overrides = tuple(overrides)
    load_scenario(path, overrides)  # a bad scenario or override: refused before any run
    while (v := search.next_speed()) is not None:
        f = search.record(v, run_one(load_scenario(path, (*overrides, f"speed_kmh={v:.6g}"))))
        if progress is not None:
            progress(v, f)
    return {"scenario": str(path), "overrides": list(overrides), **search.result()}
