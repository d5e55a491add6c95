"""Running one planned job, in any process, and telling results from failures of the environment.

:func:`run_job` never raises for a run: a bad scenario is an ``invalid`` row, a deterministic error of
the run a ``failed`` (TankmjError) or ``error`` (anything else) row. A failure of the environment (disk
full, an I/O error writing the log, out of memory) is *not* a row: the result carries ``retry = True`` and
the run is left for a resume (see docs/sweeps.md, "What you can rely on").
"""

from __future__ import annotations

import time
import traceback
from pathlib import Path

from ..errors import TankmjError
from ..io import is_environment_error, os_error_text

#: the per-run timeout when none is given: generous against the measured ~3-4 s of wall time per
#: simulated second of one run on a busy 2-core machine (table builds included)
TIMEOUT_BASE_S = 120.0
TIMEOUT_PER_SIMULATED_S = 30.0
#: a run ends itself at its timeout (the stepping loop's Deadline); an engine that can stop a run from
#: outside (the processes engine kills its worker, the dask engine cancels the task) does so only this much
#: later, for a run stuck where the loop does not look (a call that never returns)
BACKSTOP_MIN_S = 5.0
BACKSTOP_FRACTION = 0.1


def default_timeout_s(data: dict) -> float:
    """A run's timeout from its simulated time (settling + duration) in its scenario table."""
    from ..sim.scenario import DEFAULTS

    sim = 0.0
    for k in ("settle_s", "duration_s"):
        v = data.get(k, DEFAULTS.get(k, 0.0))
        sim += float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else 0.0
    return TIMEOUT_BASE_S + TIMEOUT_PER_SIMULATED_S * sim


def backstop_s(timeout_s: float) -> float:
    """When an engine stops a run from outside: its timeout + max(5 s, 10 %)."""
    return timeout_s + max(BACKSTOP_MIN_S, BACKSTOP_FRACTION * timeout_s)


def job_timeout_s(job: dict) -> float:
    """A job's timeout: its run's (:func:`default_timeout_s`), times the most runs of its critical-speed
    search when it is one."""
    t = default_timeout_s(job["data"])
    c = job.get("critical")
    if c:
        from ..sim.critical import max_runs

        t *= max_runs(c["lo_kmh"], c["hi_kmh"], c["tol_kmh"])
    return t


def with_timeout(job: dict, timeout_s: float) -> dict:
    """The job with its timeout (``timeout_s``), which :func:`run_job` turns into the run's Deadline."""
    return {**job, "timeout_s": float(timeout_s)}


def blank_row(run_id: str, status: str, message: str, wall_s: float = 0.0) -> dict:
    return {"run_id": run_id, "status": status, "message": message, "wall_s": wall_s, "simulated_s": 0.0,
            "metrics": {}}


def retry_result(run_id: str, message: str) -> dict:
    """Not a row: the run did not finish for a reason outside it; a resume runs it again."""
    return {"run_id": run_id, "retry": True, "message": message}


def _why(e: BaseException) -> str:
    while e is not None:
        if isinstance(e, OSError):
            return f"{type(e).__name__}: {os_error_text(e)}"
        if e.__cause__ is None and e.__context__ is None:
            break
        e = e.__cause__ or e.__context__
    return f"{type(e).__name__}: {e}"


def search_row(search, row: dict) -> dict:
    """``row`` completed with a finished critical-speed search's result (its metrics; without a bracket
    the message says why)."""
    row.update(status="completed", message=search.note or "", metrics=search.metrics(),
               simulated_s=sum(r["simulated_s"] for r in search.runs), wall_s=sum(r["wall_s"] for r in search.runs))
    return row


def at_speed(job: dict, v_kmh: float):
    """The scenario of ``job`` at the entry speed ``v_kmh`` (a critical-speed search's run)."""
    from ..sim.scenario import scenario_from_dict

    return scenario_from_dict({**job["data"], "speed_kmh": v_kmh}, base_dir=job["base_dir"], name=job["name"])


def _search(job: dict, row: dict, deadline) -> dict:
    """The critical-speed search of ``job`` (:class:`tankmj.sim.critical.Search`), one run after another
    under the job's one deadline; a job with a log writes each run's there (the last one stays)."""
    from ..sim import runner
    from ..sim.critical import Search

    search = Search(**job["critical"])
    while (v := search.next_speed()) is not None:
        res = runner.run_one(at_speed(job, v), out=job.get("log"), deadline=deadline)
        search.record(v, res)
    return search_row(search, row)


def run_job(job: dict) -> dict:
    """Run one planned job (see :func:`tankmj.sweep.spec.plan`); returns a row or a retry result.
    ``job["timeout_s"]`` (optional): the run's wall-time limit from here (after the imports); past it the
    stepping loop stops the run and the row is a ``timeout`` (no metrics; ``simulated_s``: how far it got)."""
    t0 = time.perf_counter()
    row = blank_row(job["run_id"], "error", "")
    try:
        from ..errors import RunTimeout
        from ..sim import runner
        from ..sim.scenario import scenario_from_dict

        t = job.get("timeout_s")
        deadline = runner.Deadline(t) if t is not None else None

        try:
            scn = scenario_from_dict(job["data"], base_dir=job["base_dir"], name=job["name"])
        except TankmjError as e:
            if is_environment_error(e):
                return retry_result(job["run_id"], _why(e))
            row.update(status="invalid", message=str(e))
            return row
        try:
            if job.get("critical"):  # a critical-speed search: its runs one after the other, the row its result
                return _search(job, row, deadline)
            res = runner.run_one(scn, out=job.get("log"), deadline=deadline)
        except RunTimeout as e:
            row.update(status="timeout", message=str(e), simulated_s=e.simulated_s)
            return row
        except TankmjError as e:
            if is_environment_error(e):
                return retry_result(job["run_id"], _why(e))
            row.update(status="failed", message=str(e))
            return row
        row.update(status=res["status"], message=res["message"], wall_s=res["wall_s"],
                   simulated_s=res["simulated_s"], metrics=res["metrics"])
        return row
    except Exception as e:  # a crash in one run is a row, not a crashed sweep; the environment's is a retry
        if is_environment_error(e):
            return retry_result(job["run_id"], _why(e))
        tb = traceback.extract_tb(e.__traceback__)
        at = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        row.update(status="error", message=f"{type(e).__name__}: {e}{at}")
        return row
    finally:
        if not row["wall_s"]:
            row["wall_s"] = time.perf_counter() - t0
