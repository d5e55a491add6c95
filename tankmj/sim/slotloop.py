"""The batch's slot loop in compiled code: every slot steps its own run, records it, holds its speed and
checks its end conditions inside one parallel call (numba ``prange`` over the slots, each slot taken by
whichever thread is free: ``parallel_chunksize(1)``), and comes back to Python only for what Python
decides: a run that settled (its static roll-plane state), ended (its metrics, the next queued run), failed,
or used up the call's budget (records; the deadlines are looked at between calls).

Slots are independent: each reads only its own rows (its MjModel/MjData, kernel records, input schedule
row, record column), so a slot's run is the same steps, in the same order, as a serial run's
(:func:`tankmj.sim.engine.simulate`), and gives its metrics to the last digit, whatever the runs beside it
and whichever thread steps it. What a step, a record, the speed hold and an end condition are is defined
once elsewhere: :func:`tankmj.vehicle.native.steps_one`, :func:`tankmj.sim.engine.take_one`,
:func:`tankmj.sim.engine.hold_drive` and :func:`tankmj.sim.engine.end_code`.

Before (up to issue 14's second pass) the slots were stepped in lockstep from one record step to the next
(five steps at 2 ms), and the records, the speed hold and the end checks were made in Python between
calls: ~1.1 us of serial Python per simulation step, while both cores waited.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from ..vehicle import native as N
from .engine import end_code, hold_drive, take_one

#: what a slot's call ended with (``code``): 1-4 are :func:`tankmj.sim.engine.end_code`'s (completed,
#: wheel lift-off, rolled over, stopped) at a record step; the rest:
SETTLED = 8  # the settling is over (own step 0 next): Python takes the static state and resets the damping
LAST = 9  # the run's last input step taken, not a record step: completed with the records it has
FAILED = 10  # not finite, or MuJoCo's divergence counters rose (``state.failed`` says which)


@njit(cache=True, parallel=True, nogil=True)
def slot_loop(max_rec, max_steps, every, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0,
              qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata, st_diag, st_liq, st_slosh,
              bodies, sites_mat, sites_pos, wheel_bodies, r_qpos, r_qvel, r_xpos, r_xquat, r_site_mat, r_site_pos,
              r_sens, r_diag, r_liq, r_slosh, r_wheel_xpos, r_wheel_xquat, own, kslot, n_own, hold, v_hold, e_int,
              mass, r0, drive_sides, wl, max_roll, min_speed, trailer, code, code_step, moved):
    """Every active slot ``s`` from its own step ``own[s]`` (< 0: settling, input column 0; >= 0: its run's
    step, input column own + 1): the steps to its next record step (a multiple of ``every``, or its last
    step), there its record ``kslot[s]`` (then kslot + 1), its speed hold and its end conditions; until it
    ends, fails, settles, or has taken ``max_rec`` records or ``max_steps`` steps in this call. ``code[s]``:
    why it stopped (0: the budget; see the module's constants), ``code_step[s]``: the own step of an end,
    ``moved[s]``: the steps it took. The slot's gathered state (``qpos`` ...) is current when it stops."""
    ns = st.shape[0]
    for s in prange(ns):
        code[s] = 0
        moved[s] = 0
        if st[s].active == 0 or st[s].failed != 0:
            continue
        nrec = 0
        nst = 0
        while True:
            o = own[s]
            r = 0
            if o < 0:
                n = min(-o, max_steps - nst)
            else:
                r = min(-(-o // every) * every, n_own[s] - 1)
                n = r - o + 1
            col0[s] = o + 1
            t = N.steps_one(s, n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0)
            own[s] = o + t
            nst += t
            if st[s].failed != 0:
                st[s].active = 0
                code[s] = FAILED
                break
            if o < 0:
                if own[s] == 0:
                    code[s] = SETTLED
                    break
                if nst >= max_steps:
                    break
                continue
            N.gather_one(s, addr, dm, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata)
            if r % every != 0:
                code[s] = LAST
                break
            k = kslot[s]
            take_one(k, s, qpos, qvel, xpos, xquat, site_xmat, site_xpos, sensordata, st_diag, st_liq, st_slosh,
                     bodies, sites_mat, sites_pos, wheel_bodies, r_qpos, r_qvel, r_xpos, r_xquat, r_site_mat,
                     r_site_pos, r_sens, r_diag, r_liq, r_slosh, r_wheel_xpos, r_wheel_xquat)
            kslot[s] = k + 1
            if hold[s]:
                hold_drive(s, every, prm[s].dt, v_hold, e_int, brake[s, r + 1], qvel, mass, r0, drive_sides,
                           inp[s].drive)
            c = end_code(s, r, n_own, wl, max_roll, min_speed, st_diag, qpos, qvel, xquat, trailer)
            if c != 0:
                code[s] = c
                code_step[s] = r
                break
            nrec += 1
            if nrec >= max_rec or nst >= max_steps:
                break
        N.gather_one(s, addr, dm, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata)
        moved[s] = nst


class SlotLoop:
    """:func:`slot_loop` on a :class:`~tankmj.sim.steppers.SlotStepper` and the slots' records, its arguments
    bound once (numba re-types every argument of a call; the stepper's tables may be replaced by a larger
    grid: :meth:`run` rebinds then)."""

    def __init__(self, stepper, rec, own, kslot, n_own, hold, v_hold, e_int, drive_sides, wl, max_roll, min_speed):
        nslot = stepper.nsim
        self.stepper, self.rec = stepper, rec
        self.code = np.zeros(nslot, dtype=np.int64)
        self.code_step = np.zeros(nslot, dtype=np.int64)
        self.moved = np.zeros(nslot, dtype=np.int64)
        self._fixed = (own, kslot, n_own, hold, v_hold, e_int, stepper.vehicle_mass, float(stepper.layout.r0),
                       drive_sides, wl, max_roll, min_speed, int(stepper.layout.trailer), self.code, self.code_step,
                       self.moved)
        self._tables = None
        self._call = None

    def _args(self):
        st, lay, rec = self.stepper, self.stepper.layout, self.rec
        return (st.index, st.params, st.inputs, st.state, st.tables, st.addr, st.dims, N.FUNCS, N._BAD, st.steer,
                st.brake, st.col0, st.qpos, st.qvel, st.xpos, st.xquat, st.site_xpos, st.site_xmat,
                st.subtree_com, st.sensordata, st.state["diag"], st.state["liq"], st.state["slosh"], lay.bodies,
                lay.sites_mat, lay.sites_pos, lay.wheel_bodies, rec.qpos, rec.qvel, rec.xpos, rec.xquat, rec.site_mat,
                rec.site_pos, rec.sens, rec.diag, rec.liq, rec.slosh, rec.wheel_xpos, rec.wheel_xquat, *self._fixed)

    def run(self, max_rec: int, max_steps: int, every: int) -> int:
        """One call (see :func:`slot_loop`); returns the most steps any slot took in it."""
        if self._call is None or self._tables is not self.stepper.tables:
            self._tables = self.stepper.tables
            self._bound = self._args()
            self._call = N.entry(slot_loop, (int(max_rec), int(max_steps), int(every), *self._bound))
        with numba.parallel_chunksize(1):  # a free thread takes the next slot: runs end at different times
            self._call(int(max_rec), int(max_steps), int(every), *self._bound)
        return int(self.moved.max()) if len(self.moved) else 0
