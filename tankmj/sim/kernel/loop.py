"""The slot loop: every slot steps its own run, records it and checks its end conditions inside one
compiled call, the slots shared out between the threads that run the call at once (each thread takes the
next slot not yet taken, so runs that end early leave no thread idle), coming back to Python only for what Python decides: a run that
settled (its static roll-plane state, the damping reset), ended (its metrics, the slot's next run), failed,
or used up the call's budget (records or steps: the deadlines and the log are looked at between calls).

A single run is a batch of one slot. Slots are independent: each reads and writes only its own rows (its
MjModel/MjData, kernel and controller rows, record column), so a slot's run is the same steps in the same
order whatever the runs beside it and whichever thread steps it: its metrics are the same to the last
digit. A slot's own step ``SlotControl.own`` counts from ``-settle steps`` (the settling: no inputs,
raised damping) through 0 (the run's first input step) to ``n_own - 1``; a record is taken after every own
step that is a multiple of ``every`` (and the end conditions checked there), and the slot stops after its
last step.
"""

from __future__ import annotations

import math

from numba import njit

from ...vehicle.native import fetch_add, unmanaged
from ...vehicle.physics import D_FZ
from .state import EndCode
from .step import gather, steps

_RUNNING, _SETTLED, _LAST, _FAILED = int(EndCode.RUNNING), int(EndCode.SETTLED), int(EndCode.LAST), int(EndCode.FAILED)
_COMPLETED, _LIFT, _ROLLED, _STOPPED = (int(EndCode.COMPLETED), int(EndCode.WHEEL_LIFT_OFF), int(EndCode.ROLLED_OVER),
                                         int(EndCode.STOPPED))


@njit(inline="always")
def _copy(dst, src):
    """dst[:] = src for 1-D rows, as a loop (an array slice assignment compiles numba's broadcast checks
    and their error messages, ~3 s of a cold compile)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(inline="always")
def take(k, s, G, st, picks, R, u, C):
    """Record ``k`` of slot ``s`` (from its gathered state ``G``, kernel state ``st``, inputs ``u`` and
    controllers ``C``): the one definition of what a record holds."""
    _copy(R.qpos[k, s], G.qpos[s])
    _copy(R.qvel[k, s], G.qvel[s])
    for j in range(picks.bodies.shape[0]):
        _copy(R.xpos[k, s, j], G.xpos[s, picks.bodies[j]])
        _copy(R.xquat[k, s, j], G.xquat[s, picks.bodies[j]])
    for j in range(picks.sites_mat.shape[0]):
        _copy(R.site_mat[k, s, j], G.site_xmat[s, picks.sites_mat[j]])
    for j in range(picks.sites_pos.shape[0]):
        _copy(R.site_pos[k, s, j], G.site_xpos[s, picks.sites_pos[j]])
    _copy(R.sens[k, s], G.sensordata[s])
    for r in range(st.diag.shape[1]):
        _copy(R.diag[k, s, r], st.diag[s, r])
    _copy(R.liq[k, s], st.liq[s])
    for m in range(st.slosh.shape[1]):
        _copy(R.slosh[k, s, m], st.slosh[s, m])
    for j in range(picks.wheel_bodies.shape[0]):
        _copy(R.wheel_xpos[k, s, j], G.xpos[s, picks.wheel_bodies[j]])
        _copy(R.wheel_xquat[k, s, j], G.xquat[s, picks.wheel_bodies[j]])
    _copy(R.ctl[k, s], C.sig[s])
    _copy(R.brake[k, s], u.brake_p[s])


@njit(inline="always")
def _roll_of(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))


@njit(inline="always")
def end_code(s, i, S, st, G, trailer):
    """Slot ``s`` after its own step ``i`` (a record step): the first :class:`EndCode` that holds of
    COMPLETED (its last input step), WHEEL_LIFT_OFF (where the scenario ends there), ROLLED_OVER (the
    tractor's or the trailer's roll beyond the limit), STOPPED (the speed below the end speed), else
    RUNNING: the one definition of the end conditions."""
    if i + 1 >= S.n_own[s]:
        return _COMPLETED
    if S.lift_off_ends[s] and st.diag[s, D_FZ].min() <= 0.0:
        return _LIFT
    if max(abs(_roll_of(G.qpos[s, 3:7])), abs(_roll_of(G.xquat[s, trailer]))) > S.max_roll[s]:
        return _ROLLED
    if math.hypot(G.qvel[s, 0], G.qvel[s, 1]) < S.min_speed[s]:
        return _STOPPED
    return _RUNNING


@njit(cache=True, nogil=True)  # the GIL released: the caller's threads step slots side by side
def slot_loop(next_slot, max_rec, max_steps, every, K, C, G, R, S, picks):
    """The slots' work of one call, shared out between the threads that run this function at once: each
    takes the next slot not yet taken (``next_slot``: the address of an int64 counter, from 0) until none
    is left (:func:`run_slot`). Returns the slots this thread ran. The arguments' arrays are seen
    unmanaged (:func:`tankmj.vehicle.native.unmanaged`: no reference counting inside the loop; the caller
    keeps them alive)."""
    K, C, G, R, S, picks = unmanaged(K), unmanaged(C), unmanaged(G), unmanaged(R), unmanaged(S), unmanaged(picks)
    n = K.state.active.shape[0]
    done = 0
    while True:
        s = fetch_add(next_slot, 1)
        if s >= n:
            return done
        run_slot(s, max_rec, max_steps, every, K, C, G, R, S, picks)
        done += 1


@njit(inline="always")
def run_slot(s, max_rec, max_steps, every, K, C, G, R, S, picks):
    """Slot ``s``, if active, from its own step ``S.own[s]``: the steps to its next record step (a multiple
    of ``every``, or its last step; while settling, to the settling's end), there its record ``S.kslot[s]``
    and its end conditions; until it ends, fails, settles, or has taken ``max_rec`` records or ``max_steps``
    steps in this call. ``S.code[s]``: why it stopped (:class:`EndCode`), ``S.code_step[s]``: the own step of
    an end, ``S.moved[s]``: the steps it took. Its gathered state ``G`` is current when it stops."""
    st = K.state
    S.code[s] = _RUNNING
    S.moved[s] = 0
    if st.active[s] == 0 or st.failed[s] != 0:
        return
    nrec = 0
    nst = 0
    while True:
        o = S.own[s]
        r = 0
        if o < 0:
            n = min(-o, max_steps - nst)
        else:
            r = min(-(-o // every) * every, S.n_own[s] - 1)
            n = r - o + 1
        t = steps(s, n, o, K, C)
        S.own[s] = o + t
        nst += t
        if st.failed[s] != 0:
            st.active[s] = 0
            S.code[s] = _FAILED
            break
        if o < 0:
            if S.own[s] == 0:
                S.code[s] = _SETTLED
                break
            if nst >= max_steps:
                break
            continue
        gather(s, K, G)
        if r % every != 0:
            S.code[s] = _LAST
            break
        k = S.kslot[s]
        take(k, s, G, st, picks, R, K.inputs, C)
        S.kslot[s] = k + 1
        c = end_code(s, r, S, st, G, picks.trailer)
        if c != _RUNNING:
            S.code[s] = c
            S.code_step[s] = r
            break
        nrec += 1
        if nrec >= max_rec or nst >= max_steps:
            break
    gather(s, K, G)
    S.moved[s] = nst
