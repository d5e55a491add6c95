"""One step of the liquid for the FMU, compiled: the vehicle kernel's own liquid laws on one tank.

:func:`liquid_step` advances the slosh modes over a communication step as the vehicle kernel does, each at the
body force at its mass's height (:func:`tankmj.vehicle.liquid_step.drive_modes`, the exact transition with the
drive held: the FMU's inputs are held over a step), reads the
liquid table at the effective slopes (:func:`tankmj.liquid.lookup.lookup_into`) and computes the modes'
reaction on the liquid (the vehicle kernel's ``slosh_reaction``, on a one-body view whose tank frame is the
world). It then sums what the liquid does to the tank in the tank frame: the liquid's weight less its
inertia force, m f at the cg (f = g - a, the body force per unit mass at the tank origin: the liquid moves
with the tank), plus the modes' reaction at the heights of their masses; moments about the tank origin.

The structures are the vehicle kernel's (:mod:`tankmj.vehicle.physics`), of one slot: its
:class:`~tankmj.vehicle.physics.Params` (only the slosh mode records are read), its
:class:`~tankmj.vehicle.physics.State` (``liq``, ``slosh``), an :class:`~tankmj.vehicle.physics.Index`
(``liquid_body`` = 0, ``tank_site`` = 0) and :class:`~tankmj.vehicle.physics.Views` of one body.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..liquid.lookup import lookup_into
from ..vehicle import liquid_step as L
from ..vehicle import physics as P

# the inputs of liquid_step (one array): the body force per unit mass at the tank origin (3), the tank's angular
# acceleration (3) and angular velocity (3), tank frame
I_F, I_AL, I_W = 0, 3, 6
N_IN = 9

# the out array of liquid_step (the FMU's outputs in their order, tankmj.fmu.slave.OUTPUTS): force (3), moment (3),
# cg (3), inertia (6), the modes' reaction x, y (2) and its moment (3), the modes' amplitudes x, y (2), their rates
# (2), the cg offsets they make (2)
O_F, O_M, O_CG, O_I, O_R, O_MR, O_S, O_V, O_D = 0, 3, 6, 9, 15, 17, 20, 22, 24
N_OUT = 26


@njit(cache=True)
def liquid_step(dyn, mass, p, st, ix, mj, table, p_shift, inp, out):
    """The liquid after a step (the modes advance over the step ``p.sl_T`` is the transition of) or, with
    ``p.sl_T`` the identity, at new inputs at the same time (the modes re-read about the new kineto-static
    slopes); ``dyn`` 0: the kineto-static liquid (the modes are not touched). ``table`` the liquid table's
    :class:`~tankmj.liquid.table.TableArrays` and ``p_shift`` its slope shift. ``inp`` (N_IN, the I_*
    offsets): ``f`` the body force per unit mass at the tank origin in the tank frame (m/s^2, fz < 0),
    ``al`` the tank's angular acceleration (rad/s^2) and ``w`` its angular velocity (rad/s), tank frame,
    held over the step: each mode is driven by
    the body force at the height of its mass, as in the vehicle kernel
    (:func:`tankmj.vehicle.liquid_step.drive_modes`; while one of those does not point down the modes keep
    their state); the table is read at the effective slopes about the origin's
    (:func:`tankmj.vehicle.liquid_step.effective_slopes`). ``mass`` the liquid's (kg). ``out`` (N_OUT): see
    the O_* offsets (N, N m about the tank origin, m, kg m^2 about the cg)."""
    sl = st.slosh[0]
    fx, fy, fz = inp[I_F], inp[I_F + 1], inp[I_F + 2]
    gx, gy = fx, fy
    if dyn != 0:
        a = (-fx, -fy, -fz)  # the origin's accelerometer: a = -f
        al = (inp[I_AL], inp[I_AL + 1], inp[I_AL + 2])
        w = (inp[I_W], inp[I_W + 1], inp[I_W + 2])
        if L.modes_driven_down(0, p, a, al, w, a, al, w):
            L.drive_modes(0, p, sl, a, al, w, a, al, w)
        sp, sq = L.effective_slopes(0, p, sl, fx / fz, fy / fz)
        gx, gy = sp * fz, sq * fz
    liq = st.liq[0]
    lookup_into(table.P, table.Q, table.iP, table.iQ, table.C, table.p_max, table.q_max, table.sign_p, table.sign_q,
                p_shift, gx, gy, fz, liq)
    for k in range(6):
        mj.xfrc[0, k] = 0.0
    if dyn != 0:
        L.slosh_reaction(0, ix, p, st, mj)
    Fx, Fy, Fz = mass * fx, mass * fy, mass * fz
    cx, cy, cz = liq[0], liq[1], liq[2]
    r = mj.xfrc[0]
    out[O_R], out[O_R + 1] = r[0], r[1]
    # the reaction's moment about the origin: its moment about the cg plus the cg's lever
    out[O_MR] = r[3] + cy * r[2] - cz * r[1]
    out[O_MR + 1] = r[4] + cz * r[0] - cx * r[2]
    out[O_MR + 2] = r[5] + cx * r[1] - cy * r[0]
    out[O_F], out[O_F + 1], out[O_F + 2] = Fx + r[0], Fy + r[1], Fz + r[2]
    out[O_M] = cy * Fz - cz * Fy + out[O_MR]
    out[O_M + 1] = cz * Fx - cx * Fz + out[O_MR + 1]
    out[O_M + 2] = cx * Fy - cy * Fx + out[O_MR + 2]
    for k in range(3):
        out[O_CG + k] = liq[k]
    for k in range(6):
        out[O_I + k] = liq[3 + k]
    for k in range(2):
        out[O_S + k] = sl[k, L.SL_S] - sl[k, L.SL_KS]
        out[O_V + k] = sl[k, L.SL_V]
        out[O_D + k] = sl[k, L.SL_D]


def one_body_views() -> P.Views:
    """:class:`~tankmj.vehicle.physics.Views` of one simulation with one body and one site whose frame is the
    world's: what the reaction law reads (the tank site's rotation) and writes (the body's applied force)."""
    z1, z3 = np.zeros(1), np.zeros((1, 3))
    return P.Views(site_xpos=np.zeros((1, 3)), site_xmat=np.eye(3).reshape(1, 9).copy(), cvel=np.zeros((1, 6)),
                   subtree_com=z3, qpos=z1, qvel=z1, sensordata=z1, xfrc=np.zeros((1, 6)), qfrc=z1,
                   body_ipos=np.zeros((1, 3)), body_inertia=np.zeros((1, 3)), body_iquat=np.zeros((1, 4)))
