"""One slot's steps: its controllers, the forces, MuJoCo's integration and the liquid, with no Python.

A step of slot ``s`` at its own step ``j`` (< 0: settling): the controllers write its inputs
(:mod:`.control`), the force kernel computes every force from the current kinematics (the tyres on the
slot's road, :mod:`tankmj.vehicle.road`)
(:func:`tankmj.vehicle.physics.sim_forces`; a state that is not finite fails the slot, unstepped), then
``mj_step2`` integrates, the liquid's cg and inertia follow the accelerometer ``mj_step2`` just computed
(:func:`tankmj.vehicle.liquid_step.liquid_after_step`), and ``mj_step1`` makes the position- and
velocity-dependent fields current at the new state. A rise of MuJoCo's divergence counters fails the
slot too (MuJoCo resets a diverged state and carries on with finite numbers: the counters are the only
sign, DESIGN.md), and so does a slosh mode outside the range the dynamic liquid follows
(:func:`tankmj.vehicle.liquid_step.slosh_out_of_range`).
"""

from __future__ import annotations

from numba import njit

from ...vehicle import liquid_step as L
from ...vehicle import native as N
from ...vehicle import physics as P
from . import control
from .state import Failure

_NOT_FINITE, _DIVERGED, _SLOSH = int(Failure.NOT_FINITE), int(Failure.DIVERGED), int(Failure.SLOSH)


@njit(inline="always")
def steps(s, n, j0, K, C):
    """Up to ``n`` steps of slot ``s`` from its own step ``j0``; the number taken (fewer when it failed:
    ``K.state.failed[s]`` says why, a :class:`~.state.Failure`)."""
    st = K.state
    if st.active[s] == 0 or st.failed[s] != 0:
        return 0
    a = K.mj.addr[s]
    mj = N.views(a, K.mj.dims)
    fns = K.mj.fns
    ix, p, u, tab = K.index, K.params, K.inputs, K.tables
    dt = p.dt[s]
    w0 = N.bad_count(a, K.mj.bad)
    for j in range(n):
        control.step(s, j0 + j, dt, u, C, mj, K)
        if not P.sim_forces(s, ix, p, u, st, mj, tab, K.road):
            st.failed[s] = _NOT_FINITE
            return j
        N.call_md(fns[N.F_STEP2], a[N.A_MODEL], a[N.A_DATA])
        L.liquid_after_step(s, ix, p, st, mj, tab)
        if p.liquid_model[s] == L.SLOSH and L.slosh_out_of_range(s, p, st):
            st.failed[s] = _SLOSH
            return j + 1
        N.call_md(fns[N.F_STEP1], a[N.A_MODEL], a[N.A_DATA])
        if N.bad_count(a, K.mj.bad) != w0:
            st.failed[s] = _DIVERGED
            return j + 1
    return n


@njit(inline="always")
def gather(s, K, G):
    """Slot ``s``'s MjData fields into its rows of ``G`` (:class:`~.state.Gathered`), as loops (array slice
    assignments compile numba's broadcast checks and their error messages, ~3 s of a cold compile)."""
    a = K.mj.addr[s]
    mj = N.views(a, K.mj.dims)
    xpos, xquat = N.body_poses(a, K.mj.dims)
    for i in range(mj.qpos.shape[0]):
        G.qpos[s, i] = mj.qpos[i]
    for i in range(mj.qvel.shape[0]):
        G.qvel[s, i] = mj.qvel[i]
    for i in range(mj.sensordata.shape[0]):
        G.sensordata[s, i] = mj.sensordata[i]
    for b in range(xpos.shape[0]):
        for c in range(3):
            G.xpos[s, b, c] = xpos[b, c]
            G.subtree_com[s, b, c] = mj.subtree_com[b, c]
        for c in range(4):
            G.xquat[s, b, c] = xquat[b, c]
    for i in range(mj.site_xpos.shape[0]):
        for c in range(3):
            G.site_xpos[s, i, c] = mj.site_xpos[i, c]
        for c in range(9):
            G.site_xmat[s, i, c] = mj.site_xmat[i, c]
