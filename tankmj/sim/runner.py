"""Runs: one scenario (:func:`run_one`) or many (:func:`run_many`), each a run in a slot of the one compiled
slot loop (:mod:`tankmj.sim.kernel.loop`); a single run is a batch of one slot.

A run first settles for ``settle_s`` at constant speed with the suspension damping raised tenfold (the
springs start unloaded; without that the combination takes ~8 s to stop bouncing), then runs
``duration_s`` with its controllers (:mod:`tankmj.sim.kernel.control`: the scenario's open-loop steer and
brake, the speed hold). Brakes (thesis section 4.2.5): the chamber pressure follows the treadle pressure
after a transport lag with a first-order rise (63 % rise time), less the push-out pressure, times the
torque gain per wheel end (:func:`tankmj.sim.build.schedule`). A wheel lift-off (vertical force 0), a roll
angle beyond the limit, the speed falling below the limit or a divergence end the run with that status,
never with a crash.

The runs of a call of :func:`run_many` are grouped by vehicle file, time step and settling time; a group
has a fixed number of slots, and a slot whose run ends takes the group's next queued run at once, so runs
in one batch are at different times (memory: slots x the longest run, not runs x duration). The stepping
calls run on a worker thread (the compiled loop releases the GIL) while this thread makes the ended runs'
results (from copies of their records), hands a logged run's records to its log and builds the next
queued runs ahead, so that the cores do not wait for that Python. A run gives the same metrics to the last
digit whatever its slot and the runs beside it (``tests/test_batch.py``).

Deadlines (:class:`Deadline`): a run's wall-time limit starts when it takes its slot (a single run's: when
its caller made it) and is checked between the stepping calls (with deadlines a call takes at most 0.1 s
of simulated time); a batch run past it ends with the status ``timeout`` (no metrics), a single run raises
:class:`tankmj.errors.RunTimeout`. The first call (where a fresh process loads, or on a cold numba cache
compiles, the kernels) takes one step and is not counted.
"""

from __future__ import annotations

import gc
import sys
import time
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import RunTimeout
from .build import Built, build, mode_records
from .derive import LIQUID_FIELDS, derive, logged_vehicle_fields, one_run, slosh_fields, trailer_roll_plane
from .kernel.state import EndCode
from .layout import Layout
from .overload import apply_overload
from .results import static_tyre_metrics, summarize
from .scenario import Scenario
from .slots import Slots

RECORD_EVERY_S = 0.01  # record (and log) at 100 Hz
SETTLE_DAMPING_FACTOR = 10.0
#: records per slot per compiled call (0.5 s of a run's own time); with deadlines 0.1 s
CALL_RECORDS = 50
CALL_RECORDS_TIMED = 10
#: a run's status for each end code of the slot loop
STATUS = {EndCode.COMPLETED: "completed", EndCode.LAST: "completed", EndCode.WHEEL_LIFT_OFF: "wheel_lift_off",
          EndCode.ROLLED_OVER: "rolled_over", EndCode.STOPPED: "stopped", EndCode.FAILED: "diverged"}


class Deadline:
    """A run's wall-time limit, checked cooperatively between the stepping loop's compiled calls (every 0.1
    s of simulated time, one ``time.monotonic()`` call: nothing per step), never by a signal or a thread. A
    call that never returns (MuJoCo, the force kernel, a table build) is not seen until it does: for that
    the processes and dask engines stop the run from outside at a backstop
    (:func:`tankmj.sweep.job.backstop_s`)."""

    def __init__(self, limit_s: float, start: float | None = None):
        self.limit_s = float(limit_s)
        self.start = time.monotonic() if start is None else float(start)
        self.at = self.start + self.limit_s

    def excuse(self, seconds: float):
        """Not count ``seconds`` (a run's first step: where a fresh process loads, or on a cold numba cache
        compiles, the kernels: a cost of the process and not of the run)."""
        self.at += max(0.0, float(seconds))

    def check(self, simulated_s: float = 0.0, settling: bool = False):
        """Raise RunTimeout when the limit has passed."""
        if time.monotonic() > self.at:
            raise RunTimeout(self.limit_s, simulated_s, settling)


def end_message(code: EndCode, t_s: float, scn: Scenario) -> str:
    """What a run's end code says, at its own time ``t_s``."""
    if code == EndCode.WHEEL_LIFT_OFF:
        return f"a wheel lifted off at t = {t_s:.2f} s"
    if code == EndCode.ROLLED_OVER:
        return f"roll beyond {scn.end.max_roll_deg:g} deg at t = {t_s:.2f} s"
    if code == EndCode.STOPPED:
        return f"speed below {scn.end.min_speed_kmh:g} km/h at t = {t_s:.2f} s"
    return ""


class _Slot:
    """The run a slot holds: its index in the runner's scenarios, the built run, its deadline, the
    semitrailer's roll-plane state at the end of settling, its records taken and its log's callback."""

    __slots__ = ("j", "built", "deadline", "static_state", "on_records")

    def __init__(self, j, built, deadline, on_records=None):
        self.j, self.built, self.deadline, self.on_records = j, built, deadline, on_records
        self.static_state = None


class SlotRunner:
    """Runs ``scns`` (one vehicle file, time step and settling time) on ``nslot`` slots; see the module.

    ``on_result(j, result)`` for each run as it ends (``j``: its index in ``scns``), from this thread;
    ``may_start()`` is asked before a queued run takes a slot (False: stop; the runs not started and those
    in flight get no result). ``timeouts``: each run's wall-time limit in s (None: none); past it a run
    ends as a ``timeout`` result, or with ``raise_timeout`` raises :class:`tankmj.errors.RunTimeout`.
    ``built``: runs built by the caller ({j: Built}), ``deadlines``: their deadlines made by the caller
    ({j: Deadline}), ``on_records``: {j: callback(records, slot, k, final)} called (on this thread, while
    the next call steps) with each new count ``k`` of run j's records, and with ``final`` at its end (then
    ``records`` is the run's own copy, slot 0); ``wheel_poses``: the records hold the wheel bodies' poses
    (the log's 3D scene). ``records``: the results carry the 100 Hz columns. ``abort()``: asked before
    each call; True ends the loop there (the runs in flight get no result: a sweep that stops)."""

    def __init__(self, scns, nslot: int, nthread: int = 0, on_result=None, may_start=None, progress=None,
                 timeouts=None, built=None, deadlines=None, on_records=None, wheel_poses: bool = False,
                 records: bool = False, raise_timeout: bool = False, abort=None):
        self.scns = scns
        self.nslot = nslot
        self.on_result, self.may_start, self.progress = on_result, may_start, progress
        self.abort = abort
        self.timeouts = timeouts
        self.prebuilt = dict(built or {})
        self.deadlines = dict(deadlines or {})
        self.observers = dict(on_records or {})
        self.want_records = records
        self.raise_timeout = raise_timeout
        sc0 = scns[0]
        self.dt = sc0.timestep_s
        self.n_settle = int(round(sc0.settle_s / self.dt))
        self.every = max(1, int(round(RECORD_EVERY_S / self.dt)))
        self.queue = list(range(len(scns) - 1, -1, -1))  # pop(): scns order
        self._vehicles = {}  # the group's vehicle parameters, read once per file and tyre override
        self._tyres = {}  # run -> its static tyre load against FZMAX (results.static_tyre_metrics)
        self.ready = {}  # queued runs built ahead: run -> Built
        self.pending = []  # work for this thread while the next call steps (results, log chunks)
        self.stopped = False
        self.sim_steps = 0
        self.batch_steps = 0
        first = [self.queue.pop() for _ in range(nslot)]
        if first[0] not in self.prebuilt:  # (run_one started it before building its run)
            from ..warmup import start

            start(scns[first[0]], wheel_poses)  # on a cold cache the slot loop compiles in a worker meanwhile
        builds = [self._prepare(j) for j in first]
        self.slots = Slots([b.vehicle for b in builds], max(mode_records(sc) for sc in scns), nthread)
        self.lay = self.slots.layout
        n_max = max(int(round(sc.duration_s / self.dt)) for sc in scns)
        self.rec, self.picks = self.slots.records((n_max + self.every - 1) // self.every, wheel_poses)
        ncol = n_max + 2  # column 0: no input (the settling); column c: the run's step c - 1
        ol = self.slots.control.open_loop
        self.slots.control = self.slots.control._replace(open_loop=ol._replace(steer=np.zeros((nslot, ncol)),
                                                                                brake=np.zeros((nslot, ncol))))
        self.D0 = self.slots.kernel.params.damping.copy()
        self.held = [None] * nslot  # _Slot per slot, None: empty
        self.due_at = np.full(nslot, np.inf)  # each slot's run's Deadline.at (time.monotonic(); inf: none)
        self.t_loop = time.perf_counter()
        self.done_steps = 0
        for s, (j, b) in enumerate(zip(first, builds)):
            self._begin(s, j, b, fresh=True)

    # --- the runs in and out of slots ------------------------------------------------------------------
    def _start_clock(self, j):
        if j not in self.deadlines and self.timeouts is not None and self.timeouts[j] is not None:
            self.deadlines[j] = Deadline(self.timeouts[j])

    def _prepare(self, j, clock=True) -> Built:
        """Run ``j`` built and reset; ``clock``: its deadline starts now (the run takes a slot now; a run
        built ahead, while the slots step, starts its clock when it takes one)."""
        if clock:
            self._start_clock(j)
        b = self.prebuilt.pop(j, None)
        if b is None:
            sc = self.scns[j]
            key = (str(sc.vehicle), sc.tire_file)
            if key not in self._vehicles:
                self._vehicles[key] = sc.load_vehicle()
            b = build(sc, progress=self.progress, params=self._vehicles[key])
        self._tyres[j] = static_tyre_metrics(b.vehicle)
        return b

    def _begin(self, s, j, b: Built, fresh: bool):
        """Slot ``s`` takes run ``j``: its settling (zero inputs, raised damping) starts with the next call,
        then its own inputs."""
        sl, K, C = self.slots, self.slots.kernel, self.slots.control
        if not fresh:
            sl.load(s, b.vehicle)
            self.D0[s] = K.params.damping[s]
        sc = self.scns[j]
        self.held[s] = _Slot(j, b, self.deadlines.get(j), self.observers.get(j))
        n = b.schedule.n
        S = sl.slot
        S.n_own[s] = n
        ol = C.open_loop
        ol.steer[s], ol.brake[s] = 0.0, 0.0
        ol.steer[s, 1:n + 1], ol.brake[s, 1:n + 1] = b.schedule.steer, b.schedule.brake
        ol.on[s] = 1
        h = C.speed_hold
        h.on[s] = int(sc.hold_speed)
        h.v_target[s], h.e_int[s], h.mass[s], h.r0[s] = sc.speed_m_s, 0.0, sl.vehicle_mass[s], self.lay.r0
        h.sides[s], h.period[s] = self.lay.drive_sides, self.every
        K.inputs.drive[s] = 0.0
        # closed-loop driving: the slot's road (flat without one) and its driver (tankmj.sim.roads, .driving)
        sl.set_road(s, sc.road.arrays() if sc.road is not None else None)
        sl.set_driver(s, sc.driver, self.every, sc.speed_m_s)
        sl.set_abs(s, sc.abs, float(b.vehicle.p["brakes"]["pushout_pressure_Pa"]))
        sl.set_rsc(s, sc.rsc)
        K, C = sl.kernel, sl.control
        S.lift_off_ends[s], S.max_roll[s] = sc.end.wheel_lift_off, sc.end.max_roll_rad
        S.min_speed[s] = sc.min_speed_end_m_s if sc.min_speed_end_m_s is not None else -1.0
        S.kslot[s] = 0
        d = self.held[s].deadline
        self.due_at[s] = d.at if d is not None else np.inf
        S.own[s] = -self.n_settle
        K.state.active[s] = 1
        if self.n_settle:
            K.params.damping[s] = self.D0[s] * SETTLE_DAMPING_FACTOR
        else:  # no settling: the state as built (the slots' gathered state is current only once stepped)
            d = b.vehicle.data
            self.held[s].static_state = trailer_roll_plane(d.subtree_com, d.site_xpos, self.lay)

    def _finish(self, s, status, message, lift_state=None):
        """The run of slot ``s`` has ended: its records copied out, its result made later (while the next
        call steps), and the slot given the next queued run."""
        h = self.held[s]
        j = h.j
        own = int(self.slots.slot.own[s])
        steps = self.n_settle + max(own, 0)
        self.sim_steps += steps
        el = time.perf_counter() - self.t_loop
        timing = {"wall_s": el / max(self.done_steps, 1) * steps, "log": None,
                  "timing": {"loop_s": el, "steps": steps, "nsim": self.nslot,
                             "us_per_sim_step": el / max(self.done_steps, 1) * 1e6}}
        k_n = int(self.slots.slot.kslot[s])
        self.due_at[s] = np.inf
        if status == "timeout":  # no metrics: how far it got; its own wall time
            r = {"scenario": h.built.scn.name, "status": status, "message": message, "metrics": {},
                 "simulated_s": max(own, 0) * self.dt, **timing, "wall_s": time.monotonic() - h.deadline.start}
            self._tyres.pop(j, None)
            self.pending.append(lambda: self._emit(j, r))
        else:
            if h.on_records is not None:  # its chunks of the slot's records first: the slot is reused next
                self._drain()
            R = one_run(self.rec, s, k_n)  # the slot's records are the next run's from the next call on
            if h.on_records is not None:
                self.pending.append(lambda: h.on_records(R, 0, k_n, True))
            self.pending.append(lambda: self._result(h, R, k_n, status, message, lift_state, timing))
        self.held[s] = None
        self.slots.deactivate(s)
        if self.queue and not self.stopped:
            if self.may_start is not None and not self.may_start():
                self.stopped = True
                return
            jn = self.queue.pop()
            if jn in self.ready:
                self._start_clock(jn)
                self._begin(s, jn, self.ready.pop(jn), fresh=False)
            else:
                self._begin(s, jn, self._prepare(jn), fresh=False)

    def _result(self, h: _Slot, R, n, status, message, lift_state, timing):
        cols = derive(R, 0, 0, n, h.built, self.lay, self.every)
        r = summarize(h.built, cols, self.lay, status, message, h.static_state, lift_state, records=self.want_records)
        if r["metrics"]:
            r["metrics"].update(self._tyres.pop(h.j))
        if h.built.modes is not None:  # the modes the run used (per compartment for a tank with bulkheads)
            r["slosh"] = h.built.modes.to_dict()
        if h.built.body is not None:  # the liquid body it carried (the equivalent model at rest)
            r["liquid_body"] = h.built.body.to_dict()
        r.update(timing)
        self._emit(h.j, apply_overload(h.built.scn, r))  # overloaded at rest: its own status

    def _drain(self):
        while self.pending:
            self.pending.pop(0)()

    def _emit(self, j, r):
        if self.on_result is not None:
            self.on_result(j, r)

    # --- the loop --------------------------------------------------------------------------------------------
    def _work_while(self, fut, n_ended):
        """While a stepping call runs: the pending work (results, log chunks), then the next queued runs
        built ahead (as many as ended in the last call, at least two)."""
        while self.pending and not fut.done():
            self.pending.pop(0)()
        want = max(2, n_ended)
        while (not fut.done() and len(self.ready) < want and len(self.ready) < len(self.queue)
               and not self.stopped):
            jn = self.queue[-1 - len(self.ready)]  # the next runs, in the order they will take slots
            self.ready[jn] = self._prepare(jn, clock=False)

    def _occupied(self):
        return [s for s in range(self.nslot) if self.held[s] is not None]

    def run(self) -> dict:
        """Every run to its end (or until ``may_start`` says stop); returns {loop_s, sim_steps, stopped,
        batch_steps}."""
        sl, S = self.slots, self.slots.slot
        timed = bool(self.deadlines) or (self.timeouts is not None and any(t is not None for t in self.timeouts))
        t_first = time.monotonic()
        calls = n_ended = 0
        pool = ThreadPoolExecutor(1, thread_name_prefix="tankmj-slots")
        try:
            while self._occupied() and not self.stopped:
                if self.abort is not None and self.abort():
                    self.stopped = True
                    break
                if timed:  # the runs past their timeout: one clock read per call
                    now = time.monotonic()
                    for s in [s for s in self._occupied() if self.due_at[s] < now]:
                        self._timeout(s)
                    if self.stopped or not self._occupied():
                        break
                if timed:  # the first call takes one step (where the kernels load: excused), then 0.1 s at most
                    max_rec, max_steps = (1, 1) if calls == 0 else (CALL_RECORDS_TIMED, CALL_RECORDS_TIMED * self.every)
                else:  # a settling slot too in pieces of the budget: a free thread takes the next slot
                    max_rec, max_steps = CALL_RECORDS, CALL_RECORDS * self.every
                fut = pool.submit(sl.run, max_rec, max_steps, self.every, self.rec, self.picks)
                self._work_while(fut, n_ended)
                self.batch_steps += fut.result()
                calls += 1
                if calls == 1 and timed:  # the first step (the kernel loaded or compiled): not the runs'
                    excused = time.monotonic() - t_first
                    for h in self.held:
                        if h is not None and h.deadline is not None:
                            h.deadline.excuse(excused)
                    self.due_at += excused
                occupied = self._occupied()
                self.done_steps += int(S.moved[occupied].sum())
                n_ended = 0
                for s in occupied:
                    h = self.held[s]
                    if h.on_records is not None and S.code[s] == EndCode.RUNNING:
                        k = int(S.kslot[s])
                        self.pending.append(lambda h=h, s=s, k=k: h.on_records(self.rec, s, k, False))
                    if S.code[s] != EndCode.RUNNING:
                        n_ended += S.code[s] != EndCode.SETTLED
                        self._ended(s, EndCode(int(S.code[s])))
                if self.progress is not None:
                    self._say_progress()
        finally:
            # on an exception (an interrupt) the stepping call in flight is not waited for: on a cold cache it
            # compiles the slot loop (~30 s); the program exits without it (tankmj.cli.entry after an interrupt)
            pool.shutdown(wait=sys.exc_info()[0] is None, cancel_futures=True)
        self._drain()  # the last runs' results
        return {"loop_s": time.perf_counter() - self.t_loop, "sim_steps": self.sim_steps, "stopped": self.stopped,
                "batch_steps": self.batch_steps}

    def _ended(self, s, code: EndCode):
        """Slot ``s``'s call stopped with ``code`` (not RUNNING)."""
        sl, h = self.slots, self.held[s]
        sc = h.built.scn
        own = int(sl.slot.own[s])
        if code == EndCode.SETTLED:  # the run's inputs start with the next step
            sl.kernel.params.damping[s] = self.D0[s]
            h.static_state = trailer_roll_plane(sl.gathered.subtree_com[s], sl.gathered.site_xpos[s], self.lay)
            return
        if code == EndCode.FAILED:  # not finite (the kernel), or MuJoCo's divergence counters rose (it reset the state)
            if h.static_state is None:  # t from the settling's start
                why = f"{sl.failure(s)} at t = {(self.n_settle + own) * self.dt:.3f} s"
                self._finish(s, "diverged", f"diverged while settling (the first {sc.settle_s:g} s): {why}")
            else:  # t as the records count it, from the settling's end
                self._finish(s, "diverged", f"diverged: {sl.failure(s)} at t = {own * self.dt:.3f} s")
            return
        lift = None
        if code == EndCode.WHEEL_LIFT_OFF:
            lift = trailer_roll_plane(sl.gathered.subtree_com[s], sl.gathered.site_xpos[s], self.lay)
        t = (int(sl.slot.code_step[s]) + 1) * self.dt
        self._finish(s, STATUS[code], end_message(code, t, sc), lift)

    def _timeout(self, s):
        h = self.held[s]
        own = int(self.slots.slot.own[s])
        e = RunTimeout(h.deadline.limit_s, max(own, 0) * self.dt, own < 0)
        if self.raise_timeout:
            raise e
        self._finish(s, "timeout", str(e))

    def _say_progress(self):
        h = self.held[0] if self.nslot == 1 else None
        if h is None:
            return
        own = int(self.slots.slot.own[0])
        if own >= 0 and own // 2000 != getattr(self, "_said", -1):
            self._said = own // 2000
            if own >= 2000:
                self.progress(f"  t = {own * self.dt:5.1f} s")


def run_many(scns, nthread: int = 0, progress=None, slots: int | None = None, on_result=None, may_start=None,
             stats: dict | None = None, timeouts=None, abort=None) -> list[dict]:
    """Run scenarios on the slot loop, grouped by vehicle file, time step and settling time; results in the
    order of ``scns``, each as :func:`run_one` returns it (without a log).

    ``slots``: slots per group (default: all of the group's runs at once). ``on_result(k, result)`` gets
    each run's result as soon as it ends (``k``: its index in ``scns``); ``may_start()`` is asked before a
    queued run takes a slot (False: stop, the runs not started and those in flight get no result).
    ``stats`` (a dict) receives the loop's figures: loop_s, sim_steps (the steps the runs needed),
    batch_steps (the sum over calls of the most steps a slot took: sim_steps / batch_steps is the mean
    number of slots stepped together), groups, slots. ``timeouts``: each run's wall-time limit in s (in the
    order of ``scns``; None: none). ``abort()``: asked before each stepping call; True: stop there, the
    runs in flight get no result."""
    out = [None] * len(scns)

    def keep(k, r):
        out[k] = r
        if on_result is not None:
            on_result(k, r)

    groups = defaultdict(list)
    for k, sc in enumerate(scns):
        groups[(str(sc.vehicle), sc.timestep_s, sc.settle_s)].append(k)
    st = {"loop_s": 0.0, "sim_steps": 0, "batch_steps": 0, "groups": len(groups), "slots": 0}
    for idx in groups.values():
        n = len(idx) if slots is None else max(1, min(int(slots), len(idx)))
        g = SlotRunner([scns[k] for k in idx], n, nthread, lambda j, r, idx=idx: keep(idx[j], r), may_start, progress,
                       timeouts=None if timeouts is None else [timeouts[k] for k in idx], abort=abort).run()
        for key in ("loop_s", "sim_steps", "batch_steps"):
            st[key] += g[key]
        st["slots"] = max(st["slots"], n)
        if g["stopped"]:
            break
    if stats is not None:
        stats.update(st)
    return out


def run_one(scn: Scenario, out=None, progress=None, records: bool = False, deadline: Deadline | None = None) -> dict:
    """Run a scenario (a batch of one slot); the result holds status, metrics and timing, and with
    ``records`` the 100 Hz records as arrays (``t``, ``fz`` (n, w), the /vehicle and /liquid fields by
    name). ``out``: an MCAP log written as the run goes (:class:`tankmj.log.runwriter.RunWriter`), finalised
    whatever happens. ``deadline``: past it, :class:`tankmj.errors.RunTimeout` (checked after the build and
    between the stepping calls; the log, if any, is finalised with that exception)."""
    from ..log import RunLog  # the log's writer (matplotlib-free, but its protobuf schemas load in ~0.1 s)
    from ..log.runwriter import RunWriter

    t_wall = time.perf_counter()
    from ..warmup import log_encoders, start

    start(scn, wheel_poses=out is not None)  # on a cold cache the slot loop compiles in a worker meanwhile
    built = build(scn, progress)
    if deadline is not None:
        deadline.check()
    veh, table, tank = built.vehicle, built.table, built.tank
    log = writer = None
    res = result = None
    got = {}
    if out is not None:
        lay = Layout(veh)
        log = RunLog(out, metadata={"scenario": scn.as_dict(), "overrides": list(scn.overrides), "tank_volume_m3": tank.volume,
                                    "liquid_table": table.summary(), "vehicle": veh.p.name,
                                    "slosh": veh.slosh.to_dict() if veh.slosh is not None else None,
                                    "liquid_body": built.body.to_dict() if built.body is not None else None,
                                    "layout": lay.as_dict()})
        writer = RunWriter(log, scn.liquid, table, tank, lay, veh, (logged_vehicle_fields(scn), LIQUID_FIELDS + slosh_fields(veh.slosh)),
                           road=scn.road.drawing() if scn.road is not None else None)
        log_encoders(writer)  # while a worker compiles the slot loop: the log's encoders here (tankmj.warmup)
    # a logged run: the objects made so far (the modules, the tables, the vehicle) out of the collector's way
    # while the writer thread allocates; a full collection walked them all, ~75 ms holding the GIL (the
    # run's thread waits for it between its compiled calls), about one logged run in ten. Not when the
    # program has frozen objects of its own (then it manages the collector).
    frozen = log is not None and gc.get_freeze_count() == 0
    if frozen:
        gc.freeze()
    try:
        runner = SlotRunner([scn], 1, on_result=lambda j, r: got.setdefault("r", r), progress=progress,
                            built={0: built}, deadlines={0: deadline} if deadline is not None else None,
                            on_records={0: _logger(writer, built, lay)} if writer is not None else None,
                            wheel_poses=writer is not None, records=records, raise_timeout=True)
        result = runner.run()
        res = got["r"]
    finally:
        try:
            if log is not None:
                from ..interrupts import deferred

                with deferred():  # a second Ctrl-C / SIGTERM waits until the log is finalised, then acts
                    writer.close(raise_errors=result is not None)
                    if res is not None:
                        log.extra_status = {"simulation": res["status"], "simulation_message": res["message"],
                                            "simulated_s": res["simulated_s"]}
                        # the run's metrics (tankmj.sim.results): what the reports read back
                        log.extra_status["metrics"] = res["metrics"]
                    log.close(sys.exc_info()[1])
        finally:
            if frozen:
                gc.unfreeze()
    steps, loop_s = res["timing"]["steps"], result["loop_s"]
    res.update({"wall_s": time.perf_counter() - t_wall, "log": str(out) if out else None,
                "timing": {"loop_s": loop_s, "steps": steps, "us_per_step": loop_s / max(steps, 1) * 1e6}})
    return res


def _logger(writer, built: Built, lay):
    """The callback that hands a logged run's new records to its writer, a chunk (1 s) at a time (derived
    here, written on the writer's thread), the rest at the run's end."""
    from ..log.runwriter import LOG_CHUNK

    every = max(1, int(round(RECORD_EVERY_S / built.scn.timestep_s)))
    sent = [0]

    def on_records(R, s, k, final):
        if k - sent[0] >= LOG_CHUNK or (final and k > sent[0]):
            writer.submit(derive(R, s, sent[0], k, built, lay, every))
            sent[0] = k

    return on_records


def stderr_progress(msg):
    print(msg, file=sys.stderr, flush=True)
