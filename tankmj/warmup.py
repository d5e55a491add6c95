"""The slot loop compiled in another process while this one builds the run: on a cold numba cache the first
run's two big independent pieces of compilation, side by side on two cores.

A first run after an install compiles two groups of kernels that do not depend on each other: the tank and
liquid kernels (the liquid table's build, then the log encoders) and the vehicle kernels with the slot loop
that links them (:func:`tankmj.sim.kernel.loop.slot_loop`, most of the compile). The types the slot loop is
compiled for depend on the vehicle file and the records only, not on the cargo: a vehicle carrying solid
cargo (no liquid table needed) gives the same signature as the run's liquid-carrying one. So
:func:`start` (before the run is built: :func:`~tankmj.sim.runner.run_one`, and the batch engine before
its first runs) makes that stand-in vehicle's slots, and when the slot loop for their types is not in
numba's cache yet, hands the compilation to a worker process (:mod:`tankmj.procs`; it compiles into the
same cache, ``NUMBA_CACHE_DIR``).
This process goes on building the run (the table, the log: :func:`log_encoders`), and :func:`wait`, at its
first call of the slot loop, waits for the worker and then loads the slot loop from the cache instead of
compiling it.

A worker that compiled other types than the run's (``wait`` compares them), failed, or died is not waited
for (or no longer): this process compiles the slot loop itself, as without a worker. On by default in the
``tankmj`` program's own process only (not a worker of a pool, not the Python API, not under pytest), one
worker at a time; ``TANKMJ_WARMUP=0`` turns it off (:func:`enabled`). The worker cannot be stopped by a
terminal's Ctrl-C or a group's SIGTERM from its first instruction: it is forked from the fork server of
:mod:`tankmj.procs`, which starts with both signals blocked and ignores them before it unblocks them; this
process ends it: at its first slot-loop call (:func:`wait`, after the worker's answer or at once when it is
of no use), at the interpreter's exit (:func:`stop`), and after an interrupt (``os._exit``) through the
pipe the worker watches. The compile notice (:mod:`tankmj.compilenote`) says "compiling the vehicle
kernels" from the worker, once.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass

#: the environment variable that turns the worker off ("0"), or on anywhere ("always"; :func:`enabled`)
ENV = "TANKMJ_WARMUP"


@dataclass(frozen=True)
class SlotLoopJob:
    """What a worker needs to make the stand-in vehicle's slots (picklable): the vehicle's parameters (the
    scenario's ``load_vehicle()``), its time step and speed, the slosh mode records per slot and whether the
    records hold the wheels' poses (a logged run)."""

    params: object
    timestep_s: float
    speed_m_s: float
    n_modes: int
    wheel_poses: bool


class _Pending:
    """The one worker compiling the slot loop for ``sig`` (numba's argument types)."""

    def __init__(self, sig, worker):
        self.sig, self.worker = sig, worker


_lock = threading.Lock()
_pending: _Pending | None = None
_started: set = set()  # signatures handed to a worker in this process (one worker per signature)
_done: list = []  # what the workers waited for returned (compile_slot_loop)


def finished() -> list[dict]:
    """What each worker this process waited for returned: ``{"sig": the types compiled, "cpu_s": its CPU
    time}`` (benchmarks/compile_cost.py adds the CPU to the command's)."""
    return list(_done)


def enabled() -> bool:
    """Whether :func:`start` may start a worker: in the ``tankmj`` program's own process (a compile notice
    armed, :func:`tankmj.compilenote.armed`), not in a worker process of a pool (it has its own pool's
    compile) nor on a machine with one core; never with ``TANKMJ_WARMUP=0`` (or ``off``, ``no``, ``false``);
    ``TANKMJ_WARMUP=always`` anywhere (the tests)."""
    v = (os.environ.get(ENV) or "").strip().lower()
    if v == "always":
        return True
    if v in ("0", "off", "no", "false"):
        return False
    if (os.cpu_count() or 1) < 2:
        return False
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        return False
    from .compilenote import armed

    return armed() is not None


def job_of(scn, wheel_poses: bool = False) -> SlotLoopJob:
    """The :class:`SlotLoopJob` of a scenario's run (``wheel_poses``: it is logged)."""
    from .sim.build import mode_records

    return SlotLoopJob(params=scn.load_vehicle(), timestep_s=float(scn.timestep_s), speed_m_s=float(scn.speed_m_s),
                       n_modes=int(mode_records(scn)), wheel_poses=bool(wheel_poses))


def stand_in(job: SlotLoopJob):
    """The slot loop's arguments for the job's vehicle with solid cargo (its slots, records and picks: the
    argument tuple :meth:`tankmj.sim.slots.Slots.run` passes, all slots inactive)."""
    from .sim.slots import Slots
    from .vehicle.model import Vehicle

    veh = Vehicle(job.params, liquid=None, timestep_s=job.timestep_s)
    veh.reset(job.speed_m_s)
    sl = Slots([veh], job.n_modes, nthread=1)
    rec, picks = sl.records(1, job.wheel_poses)
    return sl, sl.arguments(0, 0, 1, rec, picks)


def signature(dispatcher, args) -> tuple:
    """numba's argument types of ``dispatcher`` called with ``args``."""
    return tuple(dispatcher.typeof_pyval(a) for a in args)


def cached(dispatcher, sig) -> bool | None:
    """Whether numba's cache holds ``dispatcher`` compiled for ``sig`` (None: cannot tell; numba's index of
    the function's cache file, the key :meth:`numba.core.caching.Cache.load_overload` looks up)."""
    if tuple(sig) in dispatcher.overloads:
        return True
    try:
        cache = dispatcher._cache
        key = cache._index_key(tuple(sig), dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # another numba's internals: cannot tell
        return None


def compile_slot_loop(job: SlotLoopJob) -> dict:
    """In the worker: the slot loop compiled (into numba's cache) for the job's stand-in slots; returns the
    signature compiled (as text) and the worker's CPU time on it (s)."""
    import time

    c0 = time.process_time()
    from .sim.kernel.loop import slot_loop

    sl, args = stand_in(job)
    sig = signature(slot_loop, args)
    slot_loop.compile(sig)
    sl.close()
    return {"sig": str(sig), "cpu_s": time.process_time() - c0}


def start(scn, wheel_poses: bool = False) -> bool:
    """Before a run of ``scn`` is built: when the slot loop for its vehicle's types is neither loaded nor in
    numba's cache, a worker compiles it (see the module). Returns whether a worker was started."""
    global _pending
    if not enabled():
        return False
    try:
        from .sim.kernel.loop import slot_loop

        job = job_of(scn, wheel_poses)
        sl, args = stand_in(job)
        sig = signature(slot_loop, args)
        sl.close()
    except Exception:  # a bad input: the run's own build says what (one line), not this
        return False
    with _lock:
        if _pending is not None or sig in _started or cached(slot_loop, sig) is not False:
            return False  # (one worker at a time: another is still compiling, not yet waited for)
        _started.add(sig)
        from . import compilenote, procs

        _stop_at_exit()
        worker = None
        try:
            worker = procs.Worker(procs.context(), compile_slot_loop)
            worker.send(job)
            _pending = _Pending(sig, worker)
        except BaseException:  # a Ctrl-C while it starts (procs ends a half-started one): none left behind
            if _pending is None:
                if worker is not None:
                    worker.kill()
                _started.discard(sig)
            raise
        n = compilenote.installed()
        if n is not None:  # the worker says it (one line): this process does not repeat it
            n.said.add(compilenote.GROUPS["vehicle"][0])
    return True


_at_exit = False


def _stop_at_exit() -> None:
    """:func:`stop` at the interpreter's exit, registered once, before the first worker starts and after
    multiprocessing's own exit handler (so run before it), which would join the daemon worker (it ignores
    SIGTERM) until it had compiled: a program that ends without running the slot loop (a bad input found by
    the build, an error) ends at once. (A program that leaves by ``os._exit``, as ``tankmj`` does after an
    interrupt, runs no exit handler: its worker sees its pipe from this process close and exits,
    :func:`tankmj.procs.worker_main`.)"""
    global _at_exit
    if not _at_exit:
        import atexit
        import multiprocessing.util  # noqa: F401  (its exit handler registered first, so run last)

        atexit.register(stop)
        _at_exit = True


def pending() -> bool:
    """Whether a worker compiles the slot loop for this process now (not yet waited for)."""
    return _pending is not None


def log_encoders(writer) -> None:
    """:func:`warm_log` when a worker compiles the slot loop now, else nothing (the encoders compile, or load,
    at the run's first chunk)."""
    if _pending is None:
        return
    try:
        warm_log(writer)
    except Exception:  # a warm-up only: the run's own chunks say what is wrong, if anything
        pass


def warm_log(writer) -> None:
    """While a worker compiles the slot loop: the run log's compiled encoders (the plot rows, /tf, the
    wheels' scene; :mod:`tankmj.log.wire`) compiled here by encoding one made-up record with ``writer``'s
    encoders (a :class:`tankmj.log.runwriter.RunWriter`), which they would otherwise compile at the run's
    first chunk, after the wait. Nothing is written; the messages are dropped."""
    import numpy as np

    nw = len(writer.lay.wheel_names)
    t = np.zeros(1)
    values = [np.zeros((1, 1 + len(writer.vehicle_fields))), np.ones((1, 2 * nw)),
              np.zeros((1, len(writer.liquid_fields))), np.zeros((1, 4 * nw))]
    writer.rows(t, values)
    writer.wheel_scene.bytes_many([0], np.ones((1, nw)), np.zeros((1, nw)), np.zeros((1, nw)))
    # /tf: the tractor, trailer, tank and liquid cg, then each wheel body (RunWriter.__init__'s frame pairs)
    pose = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    writer.frames(t, np.tile(pose, (1, 4 + len(writer.wheel_shapes))))


def wait(dispatcher, args) -> None:
    """Before ``dispatcher`` (the slot loop) is first called with ``args``: when a worker compiles it for
    these types, wait until it has finished (then the call loads it from numba's cache); a worker for other
    types is stopped. Ctrl-C while waiting stops the worker too."""
    global _pending
    with _lock:
        p, _pending = _pending, None
    if p is None:
        return
    from multiprocessing.connection import wait as mp_wait

    w = p.worker
    try:
        if signature(dispatcher, args) != p.sig:
            return
        while True:
            ready = mp_wait([w.conn, w.proc.sentinel], timeout=1.0)
            if w.conn in ready:
                try:
                    res = w.conn.recv()
                except (EOFError, OSError):
                    res = None
                if isinstance(res, dict):
                    _done.append(res)
                return
            if w.proc.sentinel in ready or not w.proc.is_alive():
                return
    finally:
        w.kill()


def stop() -> None:
    """Stop a worker not waited for (the program ends without running the slot loop)."""
    global _pending
    with _lock:
        p, _pending = _pending, None
    if p is not None:
        p.worker.kill()
