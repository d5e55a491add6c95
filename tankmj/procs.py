"""The worker processes tankmj starts: how they start, how they run jobs, how they stop.

Every pool of the package goes through here: the sweep's processes engine (:mod:`tankmj.sweep.engines`), the
liquid tables built before a sweep (:func:`tankmj.liquid.cache.prebuild`), ``tankmj optimize table-2-*``
and ``tankmj validate``; the dask LocalCluster's workers are started from :func:`context`'s fork server too.

**Which tankmj a worker imports.** :func:`context` is ``forkserver`` where the platform has it (the server
imports the simulation and sets up numba once, :data:`PRELOAD`, and each worker forks from it), else
``spawn``. A worker must import the tankmj this process imported, whatever the current folder: otherwise, run
from the repository root after a non-editable install, it imports the ``tankmj/`` source tree there, whose
numba kernels have another cache (numba keys it by the source file's path), and compiles every kernel again.
``spawn`` gives the child this process's ``sys.path`` before it imports anything of ours. The fork server of
Python before 3.12.8 / 3.13.1 does not (CPython gh-117378): it imports its preload modules with its own
``sys.path``, whose first entry is its current folder. So the server is started with this process's
``sys.path`` as ``PYTHONPATH`` and ``PYTHONSAFEPATH=1`` (no current folder; the workaround the CPython issue
names), and its first preload module (:mod:`tankmj._quiet_signals`) puts both variables back as they were, so
that the workers' environment is this process's.

**Signals.** A worker ignores SIGINT and SIGTERM (a terminal's Ctrl-C reaches the whole process group, a
scheduler's SIGTERM maybe the whole cgroup): this process decides, and kills the workers it no longer
wants. A new interpreter (the fork server; a ``spawn`` worker) starts with both blocked (:func:`held_signals`)
and ignores them before it unblocks them (:mod:`tankmj._quiet_signals`, :func:`worker_main`); a worker
forked from the server inherits the server's ignoring, so no worker can be stopped by them from its first
instruction. A fork server interrupted while it still imports its preload (no worker forked from it yet) is
killed by this process (:func:`ensure_forkserver`, :class:`Worker`): it would otherwise run on, deaf to
signals, until its imports end (seconds). Each worker watches a pipe from this process and exits as soon as
it closes, so a parent killed by SIGKILL (or the OOM killer) leaves no worker behind.

**Running jobs.** :class:`Worker` is one process that runs one job at a time over a pipe (the sweep's
engine schedules its own, with timeouts and retries); :func:`imap_unordered` runs a function over a list
of jobs on a few of them and yields each result as it comes. When the caller stops (an exception, a
KeyboardInterrupt, a closed generator) the workers are killed at once: no job keeps running behind the
caller's back, and the call returns within about a second.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import signal
import sys
import threading
import time
import traceback

#: imported once by the fork server (each worker forks from it): the signal setting first, then the simulation,
#: then numba's one-time set-up (:mod:`tankmj._numba_ready`: not counted in a fresh worker's first run)
PRELOAD = ("tankmj._quiet_signals", "tankmj.sim.runner", "tankmj._numba_ready")
#: set while the fork server starts: the variables it must put back (JSON: name -> value, null = unset)
RESTORE_ENV = "_TANKMJ_FORKSERVER_RESTORE_ENV"
#: set while the fork server starts when this process has the compile notice (JSON:
#: :func:`tankmj.compilenote.armed`): the workers have it too (:mod:`tankmj._numba_ready`)
NOTICE_ENV = "_TANKMJ_FORKSERVER_COMPILE_NOTICE"
#: in the fork server: the compile notice handed over by its parent (None: no notice)
notice: dict | None = None
MAX_ATTEMPTS = 3  # worker deaths in one job (imap_unordered) before the job fails

_lock = threading.Lock()
#: the pid of the fork server :func:`ensure_forkserver` started that no worker has come from yet (still
#: importing its preload, or just done), else None
_unserved: int | None = None
_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def held_signals():
    """SIGINT and SIGTERM held for the block: blocked in this thread, so that an interpreter started in it
    (the fork server, a ``spawn`` worker) inherits them blocked and starts (Python's own start-up, before any
    module of ours can ignore them) deaf to them; and, in the main thread, noted rather than acted on
    (:func:`tankmj.interrupts.deferred`: the process's other threads do not block them, so the kernel hands
    one to another thread, and Python would raise its KeyboardInterrupt in the main thread inside the block,
    e.g. between the fork server's start and multiprocessing noting its pid). Either way one that comes
    during the block acts when it ends. multiprocessing's resource tracker is started first: its own start
    blocks the two and then *unblocks* them (``multiprocessing.resource_tracker.ensure_running``,
    ``SIG_UNBLOCK`` after its spawn), which inside the block would let the next interpreter start with them
    deliverable; a process's first fork server started that way, and a Ctrl-C in its first milliseconds
    printed Python's fatal "init_import_site" error or a KeyboardInterrupt traceback from its preload."""
    from multiprocessing import resource_tracker

    from .interrupts import deferred

    with deferred():
        resource_tracker.ensure_running()  # a no-op while it runs: the block below stays a block
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _server_pid() -> int | None:
    """The pid of this process's multiprocessing fork server (None: none started; another Python's layout)."""
    from multiprocessing import forkserver

    return getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)


def _kill_unserved_server() -> None:
    """Kill (and reap) the fork server :func:`ensure_forkserver` started when no worker has come from it yet:
    this process was interrupted while the server imported its preload, where it ignores signals and does not
    yet watch whether this process lives. The next :func:`ensure_forkserver` starts another."""
    global _unserved
    from multiprocessing import forkserver

    pid, _unserved = _unserved, None
    fs = getattr(forkserver, "_forkserver", None)
    if pid is None or fs is None or getattr(fs, "_forkserver_pid", None) != pid:
        return
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except OSError:
        pass
    # what ForkServer.ensure_running does when it finds its server dead
    try:
        os.close(fs._forkserver_alive_fd)
    except (OSError, TypeError, AttributeError):
        pass
    fs._forkserver_address = fs._forkserver_alive_fd = fs._forkserver_pid = None


def parent_path() -> list[str]:
    """This process's ``sys.path`` as a child must see it: the current folder (``''``) and relative entries
    made absolute (as multiprocessing's spawn does for ``''``)."""
    from multiprocessing import process

    base = getattr(process, "ORIGINAL_DIR", None) or os.getcwd()
    return [os.path.join(base, p) if not os.path.isabs(p) else p for p in sys.path]


def context():
    """The multiprocessing context every process pool of tankmj uses (see the module's docstring): the fork
    server, started if needed with this process's ``sys.path``; ``spawn`` where there is no fork server or
    where the environment cannot reach it (``python -E``)."""
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods() or (sys.flags.ignore_environment and not sys.flags.safe_path):
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(PRELOAD))
    ensure_forkserver()
    return ctx


def ensure_forkserver() -> None:
    """Start multiprocessing's fork server (one per process) if it is not running, with this process's
    ``sys.path`` (see the module's docstring) and SIGINT / SIGTERM blocked (:func:`held_signals`); a no-op while
    it runs. Interrupted once the server is started (a signal held while it started acts as the block ends),
    the server is killed: it is still importing its preload."""
    global _unserved
    from multiprocessing import forkserver

    from .compilenote import armed

    names = ("PYTHONPATH", "PYTHONSAFEPATH", NOTICE_ENV, RESTORE_ENV)
    with _lock:
        before = _server_pid()
        try:
            with held_signals():
                old = {k: os.environ.get(k) for k in names}
                try:
                    os.environ[RESTORE_ENV] = json.dumps({k: old[k] for k in names[:3]})
                    os.environ["PYTHONPATH"] = os.pathsep.join(parent_path())
                    os.environ["PYTHONSAFEPATH"] = "1"
                    note = armed()
                    if note is None:
                        os.environ.pop(NOTICE_ENV, None)
                    else:
                        os.environ[NOTICE_ENV] = json.dumps(note)
                    forkserver.ensure_running()
                finally:
                    for k, v in old.items():  # (still blocked: a signal cannot cut this short)
                        if v is None:
                            os.environ.pop(k, None)
                        else:
                            os.environ[k] = v
                    now = _server_pid()
                    if now is not None and now != before:
                        _unserved = now
        except BaseException:
            _kill_unserved_server()
            raise


def restore_env() -> None:
    """In the fork server (from :mod:`tankmj._quiet_signals`): put back what :func:`ensure_forkserver` set
    (the compile notice kept in :data:`notice`)."""
    global notice
    saved = os.environ.pop(RESTORE_ENV, None)
    if saved is None:
        return
    try:
        notice = json.loads(os.environ[NOTICE_ENV]) if NOTICE_ENV in os.environ else None
    except ValueError:
        notice = None
    for k, v in json.loads(saved).items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def ignore_signals() -> None:
    """SIGINT and SIGTERM ignored (in a worker: the parent decides), and no longer blocked (the fork server
    starts with them blocked, :func:`ensure_forkserver`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


# --- one worker ------------------------------------------------------------------------------------


class JobError:
    """What a worker sends back when its function raised: the exception (when it survives pickling) and
    its traceback as text."""

    def __init__(self, exc: BaseException):
        self.text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self.summary = f"{type(exc).__name__}: {exc}"
        try:
            self.exc = pickle.loads(pickle.dumps(exc))
        except Exception:
            self.exc = None

    def exception(self) -> BaseException:
        return self.exc if self.exc is not None else RuntimeError(f"in a worker process: {self.summary}")


def _watch_parent(alive):
    """In a worker: exit as soon as the parent's end of ``alive`` closes (the parent died or gave up on us)."""
    try:
        alive.recv()
    except (EOFError, OSError):
        pass
    os._exit(70)


def worker_main(conn, alive, target, env=None):
    """A worker: ``target(job)`` for each job sent on ``conn`` (its result, or a :class:`JobError`, sent
    back) until None or the parent goes away. ``env``: the parent's environment when it started the worker
    (a worker forked from the fork server has the server's, from when the server started)."""
    ignore_signals()
    if env is not None:
        os.environ.clear()
        os.environ.update(env)
    threading.Thread(target=_watch_parent, args=(alive,), daemon=True).start()
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            res = target(job)
        except Exception as e:
            res = JobError(e)
        try:
            conn.send(res)
        except (BrokenPipeError, OSError):
            return


class Worker:
    """One worker process (:func:`worker_main`) that runs ``target`` on one job at a time: :meth:`send` a
    job, then wait on :attr:`conn` (a result) and :attr:`proc` ``.sentinel`` (it died)."""

    def __init__(self, ctx, target):
        self.conn, child = ctx.Pipe(duplex=True)
        alive_r, self.alive_w = ctx.Pipe(duplex=False)
        # this process's environment now (TANKMJ_CACHE_DIR, TANKMJ_NO_CACHE, ... as a spawned child would have it)
        self.proc = ctx.Process(target=worker_main, args=(child, alive_r, target, dict(os.environ)), daemon=True)
        self.job = None  # what the caller sent and has not had back (the caller's bookkeeping)
        self.deadline = None
        global _unserved
        try:
            # a spawned worker is a new interpreter: it starts with the signals blocked (worker_main ignores
            # them, then unblocks them); a forked one has the fork server's ignoring from its first instruction
            with held_signals() if ctx.get_start_method() == "spawn" else contextlib.nullcontext():
                self.proc.start()
            if ctx.get_start_method() == "forkserver":
                _unserved = None  # a worker came from it: it is past its preload, and watches this process
        except BaseException:  # (a Ctrl-C while the fork server still imports: the server is ended too)
            if self.proc.pid is not None:
                self.kill()
            else:
                self.close()
                if ctx.get_start_method() == "forkserver":
                    _kill_unserved_server()
            for c in (child, alive_r):
                c.close()
            raise
        child.close()
        alive_r.close()

    def send(self, job):
        self.conn.send(job)

    def kill(self):
        try:
            self.proc.kill()
        except Exception:
            pass
        self.proc.join(5)
        self.close()

    def close(self):
        for c in (self.conn, self.alive_w):
            try:
                c.close()
            except Exception:
                pass

    def stop(self):
        """Ask the worker to end after its job; killed if it has not within 5 s."""
        try:
            self.conn.send(None)
        except Exception:
            pass
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
        self.close()

    def exit_text(self) -> str:
        code = self.proc.exitcode
        return f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"


class WorkerDied(RuntimeError):
    """A job's worker process died :data:`MAX_ATTEMPTS` times (a signal, the OOM killer)."""


def imap_unordered(fn, jobs, workers: int, return_exceptions: bool = False, ctx=None):
    """Yield ``(index, result)`` for ``fn(job)`` over ``jobs`` as each finishes, on ``workers`` processes of
    :func:`context` (in this process when ``workers`` <= 1 or there is one job). ``fn`` must be importable
    (a module-level function). A job whose function raised re-raises its exception here (``return_exceptions``:
    yields it as the result instead); a job whose worker died is run again by a fresh worker, and after
    :data:`MAX_ATTEMPTS` deaths fails with :class:`WorkerDied`. Stopping early (an exception in the caller,
    Ctrl-C, ``close()``) kills the workers at once."""
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        for i, j in enumerate(jobs):
            try:
                res = fn(j)
            except Exception as e:
                if not return_exceptions:
                    raise
                res = e
            yield i, res
        return
    from multiprocessing.connection import wait

    ctx = ctx or context()
    queue = list(reversed(range(len(jobs))))
    deaths: dict[int, int] = {}
    pool: list[Worker] = []
    try:
        for _ in range(min(workers, len(jobs))):
            pool.append(Worker(ctx, fn))
        while True:
            for w in pool:
                if w.job is None and queue:
                    w.job = queue.pop()
                    w.send(jobs[w.job])
            busy = [w for w in pool if w.job is not None]
            if not busy:
                return
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=1.0)
            for k, w in enumerate(pool):
                if w.job is None:
                    continue
                i, res, got = w.job, None, False
                if w.conn in ready:
                    try:
                        res, got = w.conn.recv(), True
                    except (EOFError, OSError):
                        pass
                if got:
                    w.job = None
                    if isinstance(res, JobError):
                        if not return_exceptions:
                            raise res.exception()
                        res = res.exception()
                    yield i, res
                elif w.proc.sentinel in ready or not w.proc.is_alive():
                    how = w.exit_text()
                    w.kill()
                    pool[k] = Worker(ctx, fn)
                    deaths[i] = deaths.get(i, 0) + 1
                    if deaths[i] < MAX_ATTEMPTS:
                        queue.append(i)
                        continue
                    err = WorkerDied(f"the worker process died in job {i + 1} of {len(jobs)} {deaths[i]} times "
                                     f"(last: {how})")
                    if not return_exceptions:
                        raise err
                    yield i, err
    finally:
        for w in pool:
            if w.job is not None:
                w.kill()
            else:
                w.stop()


def kill_all(pool, timeout_s: float = 5.0) -> None:
    """Kill the worker processes ``pool`` (multiprocessing Process objects) and reap them."""
    for p in pool:
        try:
            p.kill()
        except Exception:
            pass
    t_end = time.monotonic() + timeout_s
    for p in pool:
        try:
            p.join(max(0.0, t_end - time.monotonic()))
        except Exception:
            pass
