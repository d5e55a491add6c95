"""The engines that run a sweep's jobs: ``serial`` (this process), ``processes`` (worker processes of
our own, see below), ``dask`` (a cluster: chunks of batch groups on the batch engine in its workers,
:mod:`tankmj.sweep.dask_chunks`) and ``batch`` (slots stepped together in compiled code, :mod:`tankmj.sim.runner`, through an adapter that
validates each run first so one bad run is only its own row).

Every engine has the signature ``engine(jobs, on_result, workers, ctl)``: ``on_result`` gets each row
(or retry result, see :mod:`tankmj.sweep.job`) as soon as it exists; ``ctl`` (a :class:`Control`) says
when to stop taking new jobs (an interrupt, an edited design file) and each job's timeout.

Timeouts: every engine hands each job its timeout (``job["timeout_s"]``, :func:`timed`); the run's
stepping loop ends it there (:class:`tankmj.sim.runner.Deadline`: a ``timeout`` row from the run itself;
the batch checks its slots the same way). The processes and dask engines also stop a run from outside at
the backstop (:func:`tankmj.sweep.job.backstop_s`), for a run stuck in a call that never returns; the
serial and batch engines cannot (docs/sweeps.md, "Timeouts").

The processes engine keeps one pipe per worker and:

- stops handing out jobs at once when ``ctl.stopping``; runs in flight get ``ctl.grace_s`` to finish and
  are then killed (not rows: a resume runs them);
- kills the worker of a run past its backstop (the run did not end itself at its timeout) and records a
  ``timeout`` row;
- when a worker dies in a run, starts a new worker and retries the run; after ``MAX_ATTEMPTS`` deaths the
  run is a ``failed`` row;
- its workers are :class:`tankmj.procs.Worker` processes: they import this process's tankmj whatever the
  current folder, ignore SIGINT and SIGTERM (the parent decides) and watch a pipe from the parent: when
  the parent dies (SIGKILL) the pipe closes and they exit within a second, and with them the fork server
  and the resource tracker.
"""

from __future__ import annotations

import os
import time

from ..errors import TankmjError
from .job import backstop_s, blank_row, retry_result, run_job, with_timeout

BATCH_SIZE = 64  # simulations stepped together by the batch engine
MAX_ATTEMPTS = 3  # worker deaths in one run before the run is a failed row


class Control:
    """What an engine asks of the orchestration: stop?, the job's timeout, may the next job start?"""

    def __init__(self, grace_s: float = 3.0, timeout_s=None, before_job=None, runner=None):
        self.runner = runner or run_job  # what a worker calls per job (a test may inject faults here)
        self.stopping = False
        self.stopped_at = None  # time.monotonic() of the stop
        self.reason = ""
        self.grace_s = grace_s
        self._timeout = timeout_s
        self.before_job = before_job  # called with this Control before each job (may call stop())

    def stop(self, reason: str):
        if not self.stopping:
            self.stopping, self.reason, self.stopped_at = True, reason, time.monotonic()

    def past_grace(self) -> bool:
        """Stopping for longer than ``grace_s``: the runs still in flight are dropped (not rows)."""
        return self.stopping and time.monotonic() - self.stopped_at > self.grace_s

    def timeout(self, job) -> float:
        from .job import job_timeout_s

        t = self._timeout
        if callable(t):
            return t(job)
        return job_timeout_s(job) if t is None else float(t)

    def may_start(self) -> bool:
        """Before each job: False once stopping (e.g. a design file changed: checked here)."""
        if not self.stopping and self.before_job is not None:
            self.before_job(self)
        return not self.stopping


# --- serial ----------------------------------------------------------------------------------------


def serial(jobs, on_result, workers, ctl: Control):
    for j in jobs:
        if not ctl.may_start():
            return
        on_result(ctl.runner(timed(j, ctl)))


def timed(job, ctl: Control) -> dict:
    """The job with its timeout (``Control.timeout``), for :func:`tankmj.sweep.job.run_job`'s Deadline."""
    return with_timeout(job, ctl.timeout(job))


# --- batch -----------------------------------------------------------------------------------------


def _validate_for_batch(job):
    """(scenario, None) or (None, row): the checks a batch would otherwise fail on as a whole (the scenario,
    its vehicle and tank files), per run."""
    from ..io import is_environment_error
    from ..sim.scenario import scenario_from_dict

    try:
        scn = scenario_from_dict(job["data"], base_dir=job["base_dir"], name=job["name"])
    except TankmjError as e:
        return None, (retry_result(job["run_id"], str(e)) if is_environment_error(e)
                      else blank_row(job["run_id"], "invalid", str(e)))
    try:
        scn.load_vehicle()
        scn.load_tank()
    except TankmjError as e:
        return None, (retry_result(job["run_id"], str(e)) if is_environment_error(e)
                      else blank_row(job["run_id"], "failed", str(e)))
    except Exception as e:
        return None, blank_row(job["run_id"], "error", f"{type(e).__name__}: {e}")
    return scn, None


def batch(jobs, on_result, workers, ctl: Control):
    """The batch engine in this process (``workers`` threads): BATCH_SIZE slots per group of runs that
    share a vehicle file, time step and settling time; a slot whose run ends takes the next queued run
    (:func:`tankmj.sim.runner.run_many`), and each run's row is written as soon as it ends. Each run is
    validated first; if the batch still fails as a whole, the runs without a row are run again one by one,
    so a failure is only the failing run's row. Critical-speed searches (a sweep's ``[critical_speed]``)
    run in rounds, one run of each search per batch (:func:`_search_rounds`). Once ``ctl.stopping`` no
    queued run takes a slot, and the runs in flight get ``ctl.grace_s`` to finish (their rows) before they are dropped (not rows: a resume
    runs them): a stop that comes without an interrupt (an edited design file) ends the batch too."""
    from ..sim.runner import run_many

    scns = []
    for j in jobs:
        if not ctl.may_start():
            return
        sc, bad = _validate_for_batch(j)
        if bad is not None:
            on_result(bad)
        else:
            scns.append((j, sc))
    searches = [j for j, _ in scns if j.get("critical")]
    scns = [(j, sc) for j, sc in scns if not j.get("critical")]
    if searches:
        _search_rounds(searches, on_result, workers, ctl)
    if not scns or ctl.stopping:
        return
    emitted = set()

    def emit(k, r):
        j, _ = scns[k]
        emitted.add(k)
        on_result({"run_id": j["run_id"], "status": r["status"], "message": r["message"], "wall_s": r["wall_s"],
                   "simulated_s": r["simulated_s"], "metrics": r["metrics"]})

    try:
        run_many([sc for _, sc in scns], nthread=workers, slots=BATCH_SIZE, on_result=emit, may_start=ctl.may_start,
                  timeouts=[ctl.timeout(j) for j, _ in scns], abort=ctl.past_grace)
    except Exception:
        if not emitted and len(scns) == 1:
            on_result(ctl.runner(timed(scns[0][0], ctl)))
            return
        for k, (j, _) in enumerate(scns):  # the batch failed: find the run(s) at fault, one by one
            if k in emitted:
                continue
            if not ctl.may_start():
                return
            on_result(ctl.runner(timed(j, ctl)))


def _search_rounds(jobs, on_result, workers, ctl: Control):
    """Critical-speed searches (:class:`tankmj.sim.critical.Search`) advanced together: each round runs the
    next speed of every unfinished search as one batch, so a sweep of N searches takes the rounds of one
    (about ten) instead of N times as many runs one after the other. A search ends as its row as soon as
    it is done; a run past its timeout makes its search a ``timeout`` row; a stop (``ctl``) leaves the
    unfinished searches without rows (a resume runs them again)."""
    from ..sim.critical import Search
    from ..sim.runner import run_many
    from .job import at_speed, default_timeout_s, search_row

    live = [(j, Search(**j["critical"])) for j in jobs]
    while live and ctl.may_start():
        speeds = [s.next_speed() for _, s in live]
        try:
            res = run_many([at_speed(j, v) for (j, _), v in zip(live, speeds)], nthread=workers, slots=BATCH_SIZE,
                           may_start=ctl.may_start, abort=ctl.past_grace,
                           timeouts=[default_timeout_s(j["data"]) for j, _ in live])
        except Exception:  # the round failed as a whole: each unfinished search on its own (its row says why)
            for j, _ in live:
                if not ctl.may_start():
                    return
                on_result(ctl.runner(timed(j, ctl)))
            return
        if any(r is None for r in res):  # stopped in the round: the searches in flight are not rows
            return
        still = []
        for (j, s), v, r in zip(live, speeds, res):
            if r["status"] == "timeout":
                wall = sum(x["wall_s"] for x in s.runs) + r["wall_s"]
                on_result(blank_row(j["run_id"], "timeout", f"the run at {v:g} km/h: {r['message']}", wall))
                continue
            s.record(v, r)
            if s.next_speed() is None:
                on_result(search_row(s, blank_row(j["run_id"], "error", "")))
            else:
                still.append((j, s))
        live = still


# --- processes -------------------------------------------------------------------------------------


def _mp_context():
    """The context of the sweep's worker processes: :func:`tankmj.procs.context` (they import this
    process's tankmj, whatever the current folder)."""
    from .. import procs

    return procs.context()


def _send(w, job, timeout_s):
    """The run ends itself at ``timeout_s`` (its Deadline); the worker is killed only at the backstop."""
    w.job = job
    w.deadline = time.monotonic() + backstop_s(timeout_s)
    w.send(with_timeout(job, timeout_s))


def processes(jobs, on_result, workers, ctl: Control):
    from multiprocessing.connection import wait

    from .. import procs

    ctx = _mp_context()
    queue = list(reversed(jobs))  # pop() from the end: product order
    deaths: dict[str, int] = {}
    pool: list[procs.Worker] = []
    n = max(1, min(workers, len(jobs)))
    stop_at = None

    def spawn():
        """A new worker; None when it cannot start because we are stopping (an interrupt during the fork
        server's start-up kills it: the start then fails with EOFError)."""
        try:
            return procs.Worker(ctx, ctl.runner)
        except (EOFError, OSError) as e:
            if ctl.stopping:
                return None
            raise TankmjError("workers", f"cannot start a worker process ({type(e).__name__}: {e})") from None

    try:
        for _ in range(n):
            w = spawn()
            if w is None:
                return
            pool.append(w)
        while True:
            for w in pool:  # hand out jobs
                if w is not None and w.job is None and queue and ctl.may_start():
                    job = queue.pop()
                    _send(w, job, ctl.timeout(job))
            busy = [w for w in pool if w is not None and w.job is not None]
            if not busy:
                break
            if ctl.stopping and stop_at is None:
                stop_at = time.monotonic() + ctl.grace_s
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=0.2)
            now = time.monotonic()
            for i, w in enumerate(pool):
                if w is None or w.job is None:
                    continue
                job = w.job
                res = None
                if w.conn in ready:
                    try:
                        res = w.conn.recv()
                    except (EOFError, OSError):
                        res = None
                if isinstance(res, procs.JobError):  # the runner raised (run_job never does): an error row
                    res = blank_row(job["run_id"], "error", res.summary)
                if res is not None:
                    w.job = None
                    on_result(res)
                    continue
                died = w.proc.sentinel in ready or not w.proc.is_alive()
                if died:
                    how = w.exit_text()
                    w.kill()
                    pool[i] = spawn()
                    rid = job["run_id"]
                    deaths[rid] = deaths.get(rid, 0) + 1
                    if deaths[rid] >= MAX_ATTEMPTS:
                        on_result(blank_row(rid, "failed", f"the worker process died in this run {deaths[rid]} "
                                                           f"times (last: {how})"))
                    elif not ctl.stopping:
                        queue.append(job)  # retried next, by a fresh worker
                    else:
                        on_result(retry_result(rid, f"the worker process died ({how})"))
                    continue
                if now > w.deadline:  # the run did not end itself at its timeout: stuck where the loop does not look
                    w.kill()
                    pool[i] = spawn()
                    t = ctl.timeout(job)
                    on_result(blank_row(job["run_id"], "timeout", f"no result within {t:g} s of wall time (the run's "
                                                                  f"timeout) nor {backstop_s(t):g} s; the worker was "
                                                                  "killed", wall_s=backstop_s(t)))
                    continue
                if stop_at is not None and now > stop_at:  # interrupted: abort what is still running
                    w.kill()
                    w.job = None
                    on_result(retry_result(job["run_id"], f"aborted ({ctl.reason})"))
            if ctl.stopping:
                queue.clear()
    finally:
        for w in pool:
            if w is None:
                continue
            if w.job is not None or not w.proc.is_alive():
                w.kill()
            else:
                w.stop()


# --- dask ------------------------------------------------------------------------------------------


#: after an interrupt, how long the LocalCluster may take to close: a worker still running an aborted task
#: (dask cannot stop the thread) is waited for 4 s by its nanny before it is killed; past this the close goes
#: on in dask's loop thread, and the workers exit with this process anyway (each watches its nanny here)
CLOSE_AFTER_INTERRUPT_S = 1.5


class _OwnCluster:
    """The LocalCluster a ``--dask local`` sweep starts, with the dask setting its workers start under
    (the fork server of :func:`tankmj.procs.context`, also for a worker its nanny restarts): :meth:`close`
    closes the cluster, within :data:`CLOSE_AFTER_INTERRUPT_S` after an interrupt, and puts the setting back."""

    def __init__(self, n_workers):
        import dask
        from distributed import LocalCluster

        from .. import procs

        method = procs.context().get_start_method()
        self.setting = dask.config.set({"distributed.worker.multiprocessing-method": method})
        try:
            self.cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                        dashboard_address=":0",
                                        env=dict(os.environ))  # this process's environment, as a spawned worker had it
        except BaseException:
            self.setting.__exit__(None, None, None)
            raise

    def close(self, interrupted=False):
        try:
            if not interrupted:
                self.cluster.close()
            else:
                try:
                    self.cluster.close(timeout=CLOSE_AFTER_INTERRUPT_S)
                except Exception:  # the close's timeout: it goes on in the background
                    pass
        finally:
            self.setting.__exit__(None, None, None)


def _dask_client(address, workers):
    try:
        from distributed import Client
    except ImportError:
        raise TankmjError("dask", "dask.distributed is not installed: pip install 'tankmj[dask]'") from None
    if address == "local":
        # its worker processes fork from the sweep's fork server (tankmj.procs.context): they import this
        # process's tankmj whatever the current folder, and ignore SIGINT / SIGTERM like every worker of ours
        # (no tracebacks on a terminal's Ctrl-C: the sweep stops the cluster)
        cluster = _OwnCluster(workers)
        return Client(cluster.cluster), cluster
    try:
        return Client(address, timeout=30), None
    except (OSError, TimeoutError) as e:
        raise TankmjError("dask", f"cannot reach the dask scheduler at {address!r}: {e}") from None


def _warm():
    """On a dask worker: import the simulation (mujoco, numba and the compiled kernels) before any run, so
    that it does not count against the first run's timeout."""
    import tankmj.sim.runner  # noqa: F401

    return True


def dask(address, say=None):
    """The dask engine: each task a chunk of a batch group on the batch engine in its worker, its rows
    streamed back as its runs end (:mod:`tankmj.sweep.dask_chunks`: chunking, a lost worker's runs rerun
    elsewhere, backstops, interrupts); at most as many tasks in flight as the cluster has threads, so an
    interrupt or an edited design file stops the queue at once. Dask cannot stop Python code running in a
    worker thread: for the cluster this engine started (``local``) the worker holding a task stuck past its
    backstop is restarted (its nanny kills the process); on a cluster of your own the thread stays busy until
    the call returns. ``say``: progress lines (a task started again after its worker was lost, ...)."""

    def engine(jobs, on_result, workers, ctl: Control):
        from . import dask_chunks, identity

        client, cluster = _dask_client(address, workers)
        try:
            mine = identity.code_version()
            for addr, theirs in client.run(identity.code_version).items():
                if theirs != mine:
                    raise TankmjError("dask", f"worker {addr} runs other tankmj code ({theirs}, here {mine}); "
                                              "install the same tankmj on every worker")
            client.run(_warm)
            dask_chunks.run(client, jobs, on_result, ctl, restart=cluster is not None, say=say)
        finally:
            client.close()
            if cluster is not None:
                cluster.close(interrupted=ctl.stopping)

    return engine


def _cancel_stuck(client, fut, restart: bool) -> str:
    """Cancel a task past its backstop; with ``restart`` (our own LocalCluster) restart the worker running
    it, since dask cannot stop a running task. Says what was done (for the row's message)."""
    where = []
    try:
        where = [w for w, keys in client.processing().items() if fut.key in keys]
    except Exception:
        pass
    client.cancel([fut])
    if not where:
        return "the dask task was cancelled"
    if not restart:
        return f"the dask task was cancelled (its worker {where[0]} may stay busy until the call returns)"
    try:
        client.restart_workers(where, timeout=30)
        return "the dask task was cancelled and its worker restarted"
    except Exception as e:
        return f"the dask task was cancelled; restarting its worker failed ({type(e).__name__}: {e})"
