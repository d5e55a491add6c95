"""Running a sweep: the lock, the manifest, interrupts, progress, and the engines put to work.

:func:`run_sweep` appends one row per finished run to ``OUT/results.csv`` (flushed at once), records what
was swept in ``OUT/sweep.json`` and, rerun on the same ``OUT``, runs only the runs without a row; a changed
base scenario, set, axes, design file or tankmj code is refused unless ``restart=True``.

Interrupts: SIGINT (Ctrl-C) and SIGTERM stop the queue at once; runs in flight get a few seconds to
finish (their rows are kept) and are then aborted (no row: a resume runs them); :class:`SweepInterrupted`
is raised after the manifest is written. A second signal aborts at once. A design file edited during the
sweep stops it the same way and raises a TankmjError saying which file (results after the edit are not
rows). Failures of the environment (disk full, a log that cannot be written, a killed worker) are not
rows; the sweep ends with a TankmjError listing them, and a resume retries them.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from ..errors import TankmjError
from ..io import FolderLock, ensure_dir, os_error_text, remove_stale_temps
from ..interrupts import cause as interrupt_cause
from . import engines, identity
from .engines import Control
from .spec import load_sweep, plan
from .store import (LEAD_COLUMNS, LOCK, LOGS, MANIFEST, MANIFEST_FORMAT, RAN_STATUSES, RESULTS, STATUS_COLUMNS,
                    Results, StoreError, check_manifest, clear, flatten, has_rows, metric_columns, write_json)

ENGINES = ("auto", "serial", "processes", "dask", "batch")
AUTO_BATCH_MIN_RUNS = 16  # auto: the batch engine from this many runs of one group (fewer: processes)
STOP_GRACE_S = 3.0  # after an interrupt: how long runs in flight may take to finish before they are aborted


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by SIGINT / SIGTERM; ``summary`` is :func:`run_sweep`'s summary so far."""

    def __init__(self, signum: int, summary: dict):
        super().__init__(signum)
        self.signum, self.summary = signum, summary


def build_tables(jobs, n_workers, engine, dask, say):
    """Build what the runs share before the engines start: the liquid tables the cache lacks, over the
    cores (:func:`tankmj.liquid.cache.prebuild`), so that the runs only load them. Not for a remote dask
    cluster, whose machines have their own caches."""
    if engine == "dask" and dask != "local":
        return
    from ..liquid.cache import prebuild
    from ..sim.scenario import scenario_from_dict

    scns = (scenario_from_dict(j["data"], base_dir=j["base_dir"], name=j["name"]) for j in jobs)
    # (a compartmented tank's combined table is built by its first run: prebuild knows one fill)
    prebuild([(s.tank, s.density_kg_m3, s.fill) for s in scns if s.fills is None], n_workers, say=say)


def choose_engine(jobs, workers=None, keep_logs=False) -> tuple[str, str]:
    """The fastest engine the sweep allows, and why: ``batch`` when every valid run shares one vehicle file,
    time step and settling time (one batch group) and there are at least AUTO_BATCH_MIN_RUNS of them (or
    they are critical-speed searches: each takes ~10 runs, advanced together in rounds);
    ``serial`` for one run (or one core); else ``processes`` on the cores. ``keep_logs`` rules the batch out
    (it writes no logs)."""
    ok = [j for j in jobs if not j["error"]]
    cores = workers or os.cpu_count() or 1
    if len(ok) <= 1:
        return "serial", f"{len(ok)} run to run"
    groups = {(str(j["base_dir"]), str(j["data"].get("vehicle")), j["data"].get("timestep_s"), j["data"].get("settle_s"))
              for j in ok}
    if keep_logs:
        why = "--keep-logs: the batch engine writes no logs"
    elif len(groups) > 1:
        why = f"the runs need {len(groups)} batch groups (vehicle file, time step or settling time differ)"
    elif ok[0].get("critical"):  # searches advance in rounds, one run of each per batch
        return "batch", (f"{len(ok)} critical-speed searches share one vehicle file, time step and settling "
                         "time: one run of each per batch, in rounds")
    elif len(ok) < AUTO_BATCH_MIN_RUNS:
        why = f"{len(ok)} runs (< {AUTO_BATCH_MIN_RUNS}: too few to fill a batch)"
    else:
        return "batch", (f"{len(ok)} runs share one vehicle file, time step and settling time: "
                         f"stepped together, {engines.BATCH_SIZE} at a time")
    if cores <= 1:
        return "serial", why + "; one core"
    return "processes", why + f"; {cores} worker processes"


def _hms(s: float) -> str:
    s = int(round(s))
    h, m, sec = s // 3600, s % 3600 // 60, s % 60
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class _Progress:
    def __init__(self, progress, total, before, failed_before):
        if callable(progress):
            self.emit, self.tty = progress, False
        elif progress:
            self.tty = sys.stderr.isatty()
            self.emit = self._stderr
        else:
            self.emit, self.tty = None, False
        self.total, self.before, self.failed = total, before, failed_before
        self.ran = 0
        self.t0 = self.t_runs = time.perf_counter()
        self.ran0 = 0

    def runs_start(self):
        """The runs start now (the liquid tables are built): the ETA is from the rate since then."""
        self.t_runs = time.perf_counter()
        self.ran0 = self.ran  # rows before the runs (invalid runs): not in the rate

    def _stderr(self, msg, end="\n"):
        print(msg, end=end, file=sys.stderr, flush=True)

    def say(self, msg):
        if self.emit is not None:
            if self.tty:
                self._stderr("\r\033[K" + msg)
            else:
                self.emit(msg)

    def update(self, row):
        self.ran += 1
        if row["status"] not in RAN_STATUSES:
            self.failed += 1
        if self.emit is None:
            return
        done = self.before + self.ran
        now = time.perf_counter()
        el = now - self.t0
        left = self.total - done
        rate_n = self.ran - self.ran0
        eta = (_hms((now - self.t_runs) / rate_n * left) if rate_n > 0 else "?") if left else "0:00"
        msg = (f"sweep: {done}/{self.total} runs done, {self.failed} failed, elapsed {_hms(el)}, ETA {eta}"
               f"  [{row['run_id']} {row['status']} {row['wall_s']:.1f} s]")
        if self.tty:
            self._stderr("\r\033[K" + msg, end="" if left else "\n")
        else:
            self.emit(msg)


def run_sweep(sweep_path, out_dir, workers=None, engine="processes", dask=None, keep_logs=False,
              progress=True, restart=False, run_timeout_s=None, runner=None) -> dict:
    """Run (or resume) the sweep ``sweep_path`` into ``out_dir``; returns a summary dict.

    ``engine``: ``"auto"`` (:func:`choose_engine`: batch, processes or serial, said on the progress output),
    ``"serial"`` (this process), ``"processes"`` (``workers`` worker processes, default
    ``os.cpu_count()``), ``"dask"`` (with ``dask="local"``, the default, a LocalCluster of ``workers``
    single-threaded processes; else ``dask`` is a scheduler address) or ``"batch"`` (:mod:`tankmj.sim.runner`,
    up to BATCH_SIZE runs stepped together on ``workers`` threads). Giving ``dask`` selects the dask
    engine. ``keep_logs`` writes ``out_dir/logs/RUN.mcap``. ``progress``: True prints a progress line on
    stderr, a callable gets each line, False is quiet. ``restart`` discards the results in ``out_dir``
    first. ``run_timeout_s``: a run's wall-time limit, in every engine (default from its simulated time,
    :func:`tankmj.sweep.job.default_timeout_s`); a run past it is a ``timeout`` row (docs/sweeps.md,
    "Timeouts": the run's stepping loop ends it; the processes and dask engines also stop a run stuck in a
    call at a backstop). Runs already in
    ``results.csv`` are not rerun; the manifest must match (same base scenario, design files, set, axes and
    tankmj code). Raises :class:`SweepInterrupted` on SIGINT / SIGTERM (after the rows and the manifest are
    written) and TankmjError when a design file changed or runs failed for reasons of the environment.
    ``runner``: the function that runs one job in the serial, processes and dask engines and the batch
    engine's one-by-one fallback (default :func:`tankmj.sweep.job.run_job`; tests pass one that injects
    faults; it gets the job with its ``timeout_s``).
    """
    if engine not in ENGINES:
        raise TankmjError("engine", f"must be one of {', '.join(ENGINES)}, got {engine!r}")
    if dask is not None:
        if engine in ("serial", "batch"):
            raise TankmjError("dask", f"a dask scheduler cannot be combined with engine {engine!r}")
        engine = "dask"
    elif engine == "dask":
        dask = "local"
    if engine == "batch" and keep_logs:
        raise TankmjError("keep_logs", "the batch engine writes no per-run logs; use --engine processes for --keep-logs")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise TankmjError("workers", f"must be an integer >= 1, got {workers!r}")
    if dask is not None and (not isinstance(dask, str) or not dask.strip()):
        raise TankmjError("dask", f'must be "local" or a scheduler address like tcp://host:8786, got {dask!r}')
    if run_timeout_s is not None and (isinstance(run_timeout_s, bool) or not isinstance(run_timeout_s, (int, float))
                                      or not run_timeout_s > 0 or run_timeout_s == float("inf")):
        raise TankmjError("run_timeout_s", f"must be a finite number of seconds > 0, got {run_timeout_s!r}")
    sweep = load_sweep(sweep_path)
    jobs = plan(sweep)
    why = ""
    if engine == "auto":
        engine, why = choose_engine(jobs, workers, keep_logs)
    n_workers = 1 if engine == "serial" else (workers or os.cpu_count() or 1)
    files0 = identity.design_files(sweep)
    ident = identity.identity(sweep, files0)
    out = ensure_dir(out_dir, "out")
    t0 = time.perf_counter()
    ctl = Control(grace_s=STOP_GRACE_S, timeout_s=run_timeout_s, runner=runner)
    state = {"signum": None, "changed": [], "retry": {}}
    with FolderLock(out / LOCK, "out", f"another sweep is writing to {out}"):
        for folder in (out, out / LOGS):  # what writers killed in an earlier session left (their processes gone)
            remove_stale_temps(folder)
        if restart:
            clear(out)
        header = list(LEAD_COLUMNS) + sweep.axis_keys + list(STATUS_COLUMNS) + metric_columns()
        rows_there = has_rows(out / RESULTS)
        old = check_manifest(out, ident, rows_there)
        if not rows_there:  # a fresh start (or a folder whose results were emptied): stale files go
            clear(out)
        manifest = {
            "format": MANIFEST_FORMAT, "sweep": sweep.name, "sweep_file": str(sweep.path),
            "base": str(sweep.base_path), "description": sweep.description,
            **json.loads(identity.canon(ident)), "axis_keys": sweep.axis_keys, "runs": len(jobs),
            "run_ids": {"first": jobs[0]["run_id"], "last": jobs[-1]["run_id"]} if jobs else {},
            "base_tank": sweep.base_data.get("tank"), "created": (old or {}).get("created") or time.strftime("%Y-%m-%dT%H:%M:%S"),
            "sessions": (old or {}).get("sessions", []),
        }
        results = Results(out / RESULTS, header)
        done = set(results.rows) & {j["run_id"] for j in jobs}
        todo = [j for j in jobs if j["run_id"] not in done]
        failed_before = sum(1 for r in done if results.rows[r].get("status") not in RAN_STATUSES)
        session = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "engine": engine, "workers": n_workers,
                   "dask": dask, "to_run": len(todo)}
        manifest["sessions"].append(session)
        write_json(out / MANIFEST, manifest)
        if keep_logs:
            try:
                (out / LOGS).mkdir(exist_ok=True)
            except OSError as e:
                raise StoreError("out", f"cannot create {out / LOGS}: {os_error_text(e)}") from None
        for j in todo:
            j["log"] = str((out / LOGS / f"{j['run_id']}.mcap").resolve()) if keep_logs else None

        prog = _Progress(progress, len(jobs), len(done), failed_before)
        by_id = {j["run_id"]: j["values"] for j in jobs}

        def design_changed() -> bool:
            if not state["changed"]:
                state["changed"] = identity.changed_design_files(sweep, files0)
                if state["changed"]:
                    ctl.stop(f"design file {', '.join(state['changed'])} changed during the sweep")
            return bool(state["changed"])

        ctl.before_job = lambda c: design_changed()

        def on_result(res):
            if res.get("retry"):  # not a row: the environment failed, not the run; a resume retries it
                state["retry"][res["run_id"]] = res["message"]
                return
            if design_changed():  # the run may have read the edited file: not a row
                state["retry"][res["run_id"]] = ctl.reason
                return
            row = {"run_id": res["run_id"]}
            vals = by_id[res["run_id"]]
            row.update({k: vals[k] for k in sweep.axis_keys})
            row.update({k: res[k] for k in STATUS_COLUMNS})
            row.update(flatten(res["metrics"]))
            results.append(row)
            prog.update(res)

        invalid = [j for j in todo if j["error"]]
        runnable = [j for j in todo if not j["error"]]
        for j in invalid:  # known before running: a row at once
            on_result({"run_id": j["run_id"], "status": "invalid", "message": j["error"], "wall_s": 0.0,
                       "simulated_s": 0.0, "metrics": {}})
        searches = " (each row a critical-speed search)" if sweep.critical else ""
        prog.say(f"sweep {sweep.name}: {len(jobs)} runs{searches}, {len(done)} done before, {len(runnable)} to run "
                 f"({engine}{'' if engine == 'serial' else f', {n_workers} workers'}) -> {out / RESULTS}")
        if why:
            prog.say(f"sweep: engine {engine} (auto: {why})")
        in_process = engine in ("serial", "batch")
        state["phase"] = "tables"

        def on_signal(signum, frame):
            first = state["signum"] is None
            state["signum"] = state["signum"] or signum
            ctl.stop(f"interrupted by {signal.Signals(signum).name}")
            # the run is in this process, or nothing is worth waiting for (the tables: a table in flight is
            # only lost, the cache's writes are atomic), or a second signal: abort now
            if in_process or state["phase"] == "tables" or not first:
                raise KeyboardInterrupt

        old_handlers = _install(on_signal)
        store_error = None
        try:
            if runnable and not ctl.stopping:
                build_tables(runnable, n_workers, engine, dask, prog.say)
                state["phase"] = "runs"
                prog.runs_start()
                run_engine = {"serial": engines.serial, "processes": engines.processes,
                              "batch": engines.batch}.get(engine) or engines.dask(dask, say=prog.say)
                run_engine(runnable, on_result, n_workers, ctl)
        except KeyboardInterrupt:
            state["signum"] = state["signum"] or signal.SIGINT
            ctl.stop("interrupted by SIGINT")
        except StoreError as e:
            store_error = e
        except Exception as e:  # the interrupt, turned into another error (one during an extension's import)
            if not (state["signum"] and interrupt_cause(e) is not None):
                raise
            ctl.stop(f"interrupted by {signal.Signals(state['signum']).name}")
        finally:
            _restore(old_handlers)
        design_changed()
        complete = len(results.rows.keys() & by_id.keys()) == len(jobs)
        wall = time.perf_counter() - t0
        session.update(finished=time.strftime("%Y-%m-%dT%H:%M:%S"), ran=prog.ran, wall_s=round(wall, 3),
                       not_rows=len(state["retry"]))
        if state["signum"]:
            session["interrupted"] = signal.Signals(state["signum"]).name
        if state["changed"]:
            session["design_files_changed"] = state["changed"]
        if store_error is None:
            if complete:
                results.sort([j["run_id"] for j in jobs])
            write_json(out / MANIFEST, manifest)
    all_counts: dict[str, int] = {}
    for r in results.rows.values():
        if r["run_id"] in by_id:
            all_counts[r["status"]] = all_counts.get(r["status"], 0) + 1
    summary = {
        "sweep": sweep.name, "out_dir": str(out), "results": str(out / RESULTS), "total": len(jobs),
        "done_before": len(done), "ran": prog.ran, "failed": sum(v for k, v in all_counts.items() if k not in RAN_STATUSES),
        "statuses": all_counts, "complete": complete, "engine": engine, "workers": n_workers, "wall_s": wall,
        "logs": str(out / LOGS) if keep_logs else None, "not_rows": dict(state["retry"]),
    }
    if store_error is not None:
        raise store_error
    prog.say(f"sweep {sweep.name}: {sum(all_counts.values())}/{len(jobs)} runs in {out / RESULTS} "
             f"({', '.join(f'{v} {k}' for k, v in sorted(all_counts.items()))}); this session {prog.ran} runs in {_hms(wall)}")
    if state["changed"]:
        raise TankmjError("sweep", f"design file {', '.join(state['changed'])} changed during the sweep; the "
                                   f"{sum(all_counts.values())} rows in {out / RESULTS} are of the old file. Restore it "
                                   "to resume, or run again with --restart (or a new --out) for the new one")
    if state["signum"]:
        raise SweepInterrupted(state["signum"], summary)
    if state["retry"]:
        rid, why = next(iter(state["retry"].items()))
        raise TankmjError("sweep", f"{len(state['retry'])} runs did not finish for reasons outside the run "
                                   f"(e.g. {rid}: {why}); they are not rows: rerun the same command to retry them")
    return summary


def _install(handler) -> dict | None:
    """SIGINT and SIGTERM -> ``handler`` (only in the main thread: signals are delivered there)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        old[s] = signal.signal(s, handler)
    return old


def _restore(old):
    for s, h in (old or {}).items():
        signal.signal(s, h)
