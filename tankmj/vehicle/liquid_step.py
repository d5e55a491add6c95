"""The liquid's laws in the vehicle kernel, compiled (numba): the kineto-static body force, the slosh modes'
update, their reaction on the liquid body, their range check, and the liquid body's cg and inertia
(:func:`liquid_after_step`, docs/slosh_kernel_spec.md); and the Python that fills the liquid's rows of
:class:`tankmj.vehicle.physics.Params` (:func:`set_slosh_params`, :func:`set_liquid_body_params`).

Per step and slot, on the MjData/MjModel arrays themselves: :func:`slosh_reaction` in the forces
(:func:`tankmj.vehicle.physics.sim_forces`, before ``mj_step2``), :func:`liquid_after_step` between
``mj_step2`` and ``mj_step1`` and :func:`slosh_out_of_range` after it (the step is
:mod:`tankmj.sim.kernel.step`'s). The kineto-static body force is the vehicle's rigid-body (road-plane)
acceleration at the tank (``liquid_drive`` rigid_body) or minus the accelerometer at the tank origin
(tank_accelerometer, the thesis's); the liquid table gives the cg of the free surface normal to it, written to
the liquid body's ``body_ipos``; the body's inertia (``body_inertia``, ``body_iquat``) is the equivalent
model's (the potential-flow inertia at rest and the separation of its parts as the cg moves), or the table's
frozen one for the thesis's model. With the dynamic liquid (``slosh``) the table is read at the slopes of
damped slosh modes (a lateral and a longitudinal one per compartment), each driven by the body force at the
height of its mass (its pendulum's hinge acceleration), and the modes' relative acceleration acts on the
liquid body.

The structures are :mod:`tankmj.vehicle.physics`'s (:class:`~tankmj.vehicle.physics.Index`, ``Params``,
``State``, ``Views``, ``Tables``: NamedTuples of arrays with a leading slot axis); this module defines the
columns of the liquid's state records (``SL_*``, ``LP_*``) that they are sized by.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ..liquid.lookup import lookup_into as table_lookup
from ..liquid.models import LiquidDrive, LiquidModel
from ..units import G

if TYPE_CHECKING:
    from .physics import Params

# columns of State.slosh (nsim, n_modes, SL_N): per mode record (pairs x, y per compartment)
SL_S, SL_V, SL_KS, SL_A, SL_D, SL_E, SL_H = range(7)
SL_N = 7
# columns of State.acc_prev (nsim, LP_N): the liquid's drives at the step before (for the extrapolations):
# the tank-origin accelerometer (tank frame), the tank's angular acceleration (tank frame), its angular
# velocity (tank frame), the rigid-body drive's body force (tank frame)
LP_A, LP_ALPHA, LP_W, LP_F = 0, 3, 6, 9
LP_N = 12
#: the least downward body force per mass (m/s^2) the liquid follows: below it (weightless, or the first
#: step after a reset, whose accelerometer reads round-off, ~1e-16, of either sign) the free surface has
#: no direction and the liquid keeps its last state. 0.01 g: far below anything a road vehicle sees.
MIN_BODY_FORCE_Z = 0.01 * G
SLOSH = int(LiquidModel.SLOSH)  # (a global int: a compile-time constant of the kernel)
RIGID_BODY = int(LiquidDrive.RIGID_BODY)
#: the fields of Params and State that hold a record per slosh mode (sized by the mode count: physics.with_modes)
MODE_FIELDS = frozenset(("sl_T", "sl_w2", "sl_c", "sl_phi", "sl_J", "sl_h", "sl_mass", "sl_frac", "sl_w", "slosh"))


#: sym_eig3 drops an off-diagonal a_pq when a_pq^2 <= this times |a_pp a_qq| (|a_pq| below a double's
#: epsilon times the geometric mean of the two moments: the decomposition still reconstructs A to round-off)
EIG_NEGLIGIBLE = np.finfo(np.float64).eps ** 2


@njit(cache=True)
def sym_eig3(A, V):
    """Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations, in place: on return the
    diagonal of ``A`` holds the eigenvalues and the columns of ``V`` the (right-handed) eigenvectors.
    An off-diagonal element negligible against its two diagonal ones (:data:`EIG_NEGLIGIBLE`) is set to
    zero rather than rotated away."""
    for a in range(3):
        for b in range(3):
            V[a, b] = 1.0 if a == b else 0.0
    for _ in range(30):
        off = A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[1, 2] * A[1, 2]
        if off <= 1e-30 * (A[0, 0] * A[0, 0] + A[1, 1] * A[1, 1] + A[2, 2] * A[2, 2]) or off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[p, q]
            if apq * apq <= EIG_NEGLIGIBLE * abs(A[p, p] * A[q, q]):
                # below round-off of the diagonal: dropped, not rotated away (the liquid's inertia in the
                # tank frame has two such products of inertia, ~1e-20 of its moments, each step)
                A[p, q] = A[q, p] = 0.0
                continue
            theta = (A[q, q] - A[p, p]) / (2.0 * apq)
            t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            cs = 1.0 / math.sqrt(t * t + 1.0)
            sn = t * cs
            for k in range(3):
                akp, akq = A[k, p], A[k, q]
                A[k, p] = cs * akp - sn * akq
                A[k, q] = sn * akp + cs * akq
            for k in range(3):
                apk, aqk = A[p, k], A[q, k]
                A[p, k] = cs * apk - sn * aqk
                A[q, k] = sn * apk + cs * aqk
            for k in range(3):
                vkp, vkq = V[k, p], V[k, q]
                V[k, p] = cs * vkp - sn * vkq
                V[k, q] = sn * vkp + cs * vkq
    det = (V[0, 0] * (V[1, 1] * V[2, 2] - V[1, 2] * V[2, 1]) - V[0, 1] * (V[1, 0] * V[2, 2] - V[1, 2] * V[2, 0])
           + V[0, 2] * (V[1, 0] * V[2, 1] - V[1, 1] * V[2, 0]))
    if det < 0:
        for k in range(3):
            V[k, 0] = -V[k, 0]


@njit(cache=True)
def mat2quat(R, q):
    """Unit quaternion (w, x, y, z) of the rotation matrix ``R`` (columns: the rotated frame's axes)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    q[0], q[1], q[2], q[3] = w / n, x / n, y / n, z / n


@njit(cache=True)
def slosh_advance(s, p, sl):
    """One step of slot ``s``'s slosh modes (``sl``: its (m, SL_N) mode records): each mode record i (even:
    x, odd: y; a pair per compartment) has a slope obeying s'' + 2 zeta omega s' + omega^2 (s - s_ks) = 0
    about its own kineto-static slope s_ks, held over the step at ``sl[i, SL_H]`` (exact transition ``sl_T``:
    unconditionally stable, energy-exact undamped); the deviation, acceleration and effective slopes are
    taken about the kineto-static slope at the step's end, ``sl[i, SL_KS]`` (both set by the caller). Returns
    the effective slopes' modal parts sum_i w_i (s_i - s_ks,i) (x, y): the table is read at the kineto-static
    slope plus these."""
    d0 = d1 = 0.0
    for i in range(p.sl_w2.shape[1]):
        hs, ks = sl[i, SL_H], sl[i, SL_KS]
        T = p.sl_T[s, i]
        e, v = sl[i, SL_S] - hs, sl[i, SL_V]
        e1 = T[0] * e + T[1] * v
        v1 = T[2] * e + T[3] * v
        e1 += hs - ks  # the deviation from the end's slope
        sl[i, SL_S], sl[i, SL_V] = ks + e1, v1
        sl[i, SL_A] = -p.sl_c[s, i] * v1 - p.sl_w2[s, i] * e1
        sl[i, SL_D] = p.sl_phi[s, i] * p.sl_J[s, i] * e1 * p.sl_frac[s, i]
        sl[i, SL_E] = e1 * p.sl_frac[s, i]
        if i % 2 == 0:
            d0 += p.sl_w[s, i] * e1
        else:
            d1 += p.sl_w[s, i] * e1
    return d0, d1


#: the largest free oscillation a slosh mode may carry: its slope's rate |s'| over its frequency omega (the
#: amplitude of an oscillation passing its centre at that rate) beyond 1, a swing of 45 deg each way (the liquid
#: tables' domain), which no road drive gives the linear modes (a drive step of a slopes gives them an
#: amplitude of a: the thesis's manoeuvres stay below 0.6). Past it the run ends as diverged
#: (``tankmj.sim.kernel.step``), not as a result. (Not the slope or its deviation from the kineto-static one:
#: the baffled T3's coupled blow-up lifts a wheel while its slope is 0.7, and on a parked, braked vehicle the
#: kineto-static slope swings by more than 1 from step to step while the mode, a filter of it, stays still.)
SLOSH_MAX_AMPLITUDE = 1.0


@njit(cache=True, forceinline=True)
def slosh_out_of_range(s, p, x):
    """Whether a slosh mode of slot ``s`` moves faster than an oscillation of amplitude
    :data:`SLOSH_MAX_AMPLITUDE` (|s'| > omega; padded records, ``sl_w2 = 0``, never do)."""
    sl = x.slosh[s]
    for i in range(p.sl_w2.shape[1]):
        w2 = p.sl_w2[s, i]
        if w2 > 0.0 and sl[i, SL_V] * sl[i, SL_V] > w2 * (SLOSH_MAX_AMPLITUDE * SLOSH_MAX_AMPLITUDE):
            return True
    return False


@njit(cache=True)
def slosh_step(s, p, sl, h0, h1, k0, k1):
    """:func:`slosh_advance` with every record driven by one body force: the kineto-static slopes held over
    the step (h0, h1) and at its end (k0, k1) (x, y); returns the effective slopes (k0, k1) plus the modes'
    parts (the modes of a tank that does not rotate: every hinge sees the origin's body force)."""
    for i in range(p.sl_w2.shape[1]):
        x = i % 2 == 0
        sl[i, SL_H] = h0 if x else h1
        sl[i, SL_KS] = k0 if x else k1
    d0, d1 = slosh_advance(s, p, sl)
    return k0 + d0, k1 + d1


@njit(cache=True, forceinline=True)
def slosh_reaction(s, ix, p, x, mj):
    """The modes' reaction on the rigidly carried liquid body (docs/slosh.md "In the vehicle"): a
    compartment's cg accelerates relative to the tank by phi J s'' (tank frame): the tank pushes it with
    m phi J s'', so the liquid body gets -m phi J s'' per mode (momentum is conserved: no force from
    nowhere), at the height of the mode's equivalent mass; s'' from the state (``SL_A``)."""
    b = ix.liquid_body
    liq, sl = x.liq[s], x.slosh[s]
    R = mj.site_xmat[ix.tank_site]
    xfrc = mj.xfrc
    for i in range(p.sl_w2.shape[1]):
        if p.sl_mass[s, i] <= 0.0:
            continue
        k = i % 2
        F = -p.sl_mass[s, i] * p.sl_phi[s, i] * p.sl_J[s, i] * sl[i, SL_A]
        gx, gy, gz = F * R[k], F * R[3 + k], F * R[6 + k]  # column k of R: the tank's x or y axis
        dz = p.sl_h[s, i] - liq[2]
        rx, ry, rz = dz * R[2], dz * R[5], dz * R[8]  # from the cg to the mode's height, world frame
        xfrc[b, 0] += gx
        xfrc[b, 1] += gy
        xfrc[b, 2] += gz
        xfrc[b, 3] += ry * gz - rz * gy
        xfrc[b, 4] += rz * gx - rx * gz
        xfrc[b, 5] += rx * gy - ry * gx


def slosh_transition(omega: float, zeta: float, dt: float) -> np.ndarray:
    """The exact one-step transition (row-major 2 x 2) of e'' + 2 zeta omega e' + omega^2 e = 0 over
    ``dt`` on (e, e'), 0 <= zeta < 1."""
    sig = zeta * omega
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    c, sn, ex = math.cos(wd * dt), math.sin(wd * dt), math.exp(-sig * dt)
    return ex * np.array([c + sig * sn / wd, sn / wd, -omega * omega * sn / wd, c - sig * sn / wd])


def set_slosh_params(prm: Params, s: int, modes, zeta: float, dt: float | None, reaction: bool = True) -> None:
    """Slot ``s``'s mode records of ``prm`` for ``modes`` (a :class:`tankmj.liquid.slosh.VehicleSlosh`, a pair
    per compartment; ``prm`` holds at least its ``n_modes``) damped at ``zeta``: the exact transition over
    ``dt`` (None: left as it is), omega^2, 2 zeta omega (a mode of frequency nan, a compartment without a
    free surface: zeros, a record that does nothing), shares, dcg/dslope, heights, masses (0 without the
    ``reaction``), fractions and weights; the rest of the records zero. The liquid model is the caller's."""
    n = modes.n_modes
    for f in MODE_FIELDS - {"slosh"}:
        getattr(prm, f)[s] = 0.0
    for k, w in enumerate(modes.omega_rad_s):
        ok = math.isfinite(w)
        if dt is not None:
            prm.sl_T[s, k] = slosh_transition(w, zeta, dt) if ok else 0.0
        prm.sl_w2[s, k] = w * w if ok else 0.0
        prm.sl_c[s, k] = 2.0 * zeta * w if ok else 0.0
    prm.sl_phi[s, :n] = modes.share
    prm.sl_J[s, :n] = modes.dcg_dslope_m
    prm.sl_h[s, :n] = np.nan_to_num(np.asarray(modes.height_m, float))
    prm.sl_mass[s, :n] = modes.masses if reaction else 0.0
    prm.sl_frac[s, :n] = modes.fractions
    prm.sl_w[s, :n] = modes.weights


def set_liquid_body_params(prm: Params, s: int, body, drive, use_body: bool, mass_total: float, rc_to_tank: float) -> None:
    """Slot ``s``'s liquid body in ``prm``: ``body`` a :class:`tankmj.liquid.slosh_equivalent.LiquidBody`
    (None: the table's frozen inertia, ``use_body`` ignored), ``drive`` a
    :class:`tankmj.liquid.models.LiquidDrive`, ``use_body`` whether the body carries the equivalent model's
    inertia (else the table's frozen one), ``mass_total`` the combination's mass (kg), ``rc_to_tank`` (m)."""
    prm.liquid_drive[s] = int(drive)
    prm.mass_total[s] = float(mass_total)
    prm.rc_to_tank[s] = float(rc_to_tank)
    prm.liq_body[s] = int(bool(use_body) and body is not None)
    if body is not None:
        prm.liq_cg0[s] = body.cg_m
        prm.liq_rest[s] = body.inertia_rest
        prm.liq_sep[s] = body.separation




@njit(inline="always")
def _extrapolated(v, prev, fresh):
    """(the step's middle, its end) of a drive read at the step's start ``v`` (its value a step before
    ``prev``): 1.5 v - 0.5 prev and 2 v - prev; ``v`` itself for both without a value before."""
    if not fresh:
        return v, v
    return 1.5 * v - 0.5 * prev, 2.0 * v - prev


@njit(inline="always")
def _extrapolated3(v0, v1, v2, lp, at, fresh):
    """(the step's middle, its end) of a three-component drive (:func:`_extrapolated` of each, its value a
    step before in ``lp[at:at + 3]``), which then holds this step's values."""
    m0, e0 = _extrapolated(v0, lp[at], fresh)
    m1, e1 = _extrapolated(v1, lp[at + 1], fresh)
    m2, e2 = _extrapolated(v2, lp[at + 2], fresh)
    lp[at], lp[at + 1], lp[at + 2] = v0, v1, v2
    return (m0, m1, m2), (e0, e1, e2)


@njit(cache=True, forceinline=True)
def _rigid_body_force(s, ix, p, mj, R):
    """The body force per unit mass (tank frame) of the vehicle's rigid-body motion at the tank's attitude
    ``R`` (docs/slosh_kernel_spec.md section 3): f = R^T (g_world - a_rb), a_rb horizontal: along the
    trailer's heading every tyre's road force of the step over the combination's mass (``mass_total``);
    across it the roll-centre site's horizontal acceleration plus the trailer's yaw acceleration times the
    tank's distance ahead of it (``rc_to_tank``). (fx, fy, fz)."""
    xfrc, sens = mj.xfrc, mj.sensordata
    Fx = Fy = 0.0
    for w in range(ix.wheel_body.shape[0]):
        b = ix.wheel_body[w]
        Fx += xfrc[b, 0]
        Fy += xfrc[b, 1]
    Rr = mj.site_xmat[ix.rc_site]
    hx, hy = Rr[0], Rr[3]  # the trailer's heading, horizontal
    nh = math.sqrt(hx * hx + hy * hy)
    hx, hy = hx / nh, hy / nh
    lx, ly = -hy, hx
    ax = (Fx * hx + Fy * hy) / p.mass_total[s]
    c = ix.rc_accel
    ay = sens[c] * lx + sens[c + 1] * ly + sens[ix.angacc + 2] * p.rc_to_tank[s]
    gx, gy, gz = -(ax * hx + ay * lx), -(ax * hy + ay * ly), -G  # g_world - a_rb
    return (R[0] * gx + R[3] * gy + R[6] * gz, R[1] * gx + R[4] * gy + R[7] * gz, R[2] * gx + R[5] * gy + R[8] * gz)


@njit(inline="always")
def _force_at(a0, a1, a2, al0, al1, al2, w0, w1, w2, h):
    """The body force per unit mass at the tank-frame point (0, 0, h) of a tank whose origin reads the
    accelerometer a, whose angular acceleration is alpha and angular velocity w (tank frame):
    -a - alpha x r - w x (w x r)."""
    return (-a0 - al1 * h - w0 * w2 * h, -a1 + al0 * h - w1 * w2 * h, -a2 + (w0 * w0 + w1 * w1) * h)


@njit(inline="always")
def modes_driven_down(s, p, am, lm, wm, ae, le, we):
    """Whether the body force at the height of every one of slot ``s``'s mode masses (``sl_h``) points clearly
    down (:data:`MIN_BODY_FORCE_Z`) at the step's middle and end: the tank origin's accelerometer ``a``, the
    tank's angular acceleration ``l`` and velocity ``w`` (tank frame; 3-tuples, ``*m`` at the middle, ``*e``
    at the end)."""
    for i in range(p.sl_w2.shape[1]):
        h = p.sl_h[s, i]
        _, _, gm = _force_at(am[0], am[1], am[2], lm[0], lm[1], lm[2], wm[0], wm[1], wm[2], h)
        _, _, ge = _force_at(ae[0], ae[1], ae[2], le[0], le[1], le[2], we[0], we[1], we[2], h)
        if gm >= -MIN_BODY_FORCE_Z or ge >= -MIN_BODY_FORCE_Z:
            return False
    return True


@njit(inline="always")
def drive_modes(s, p, sl, am, lm, wm, ae, le, we):
    """One step of slot ``s``'s slosh modes (``sl``: its mode records), each driven by the body force at the
    height of its mass h_i (``sl_h``), -a_O - alpha x r - w x (w x r) (its pendulum's hinge, with the tilt:
    the Lagrangian's coupling, docs/slosh.md), at the step's middle (held over the step) and end (the slope
    it oscillates about): arguments as :func:`modes_driven_down`'s; then :func:`slosh_advance`."""
    for i in range(p.sl_w2.shape[1]):
        h = p.sl_h[s, i]
        gm0, gm1, gm2 = _force_at(am[0], am[1], am[2], lm[0], lm[1], lm[2], wm[0], wm[1], wm[2], h)
        ge0, ge1, ge2 = _force_at(ae[0], ae[1], ae[2], le[0], le[1], le[2], we[0], we[1], we[2], h)
        if i % 2 == 0:
            sl[i, SL_H], sl[i, SL_KS] = gm0 / gm2, ge0 / ge2
        else:
            sl[i, SL_H], sl[i, SL_KS] = gm1 / gm2, ge1 / ge2
    slosh_advance(s, p, sl)


@njit(inline="always")
def effective_slopes(s, p, sl, p0, q0):
    """The slopes (x, y) the liquid table is read at: the kineto-static ones (p0, q0: of the tank origin's body
    force) with each mode's share moved to the mode's slope, s_ks + sum_i w_i (s_i - s_ks) (the cg
    (1 - phi) J s_ks + phi J s_i of one compartment: the dropped modes' share quasi-static at the drive's
    slope, the mode's at its own; about the mode's own equilibrium s_ks,i instead, the difference
    s_ks - s_ks,i (the hinge's vibration) would move the cg without momentum)."""
    d0 = d1 = 0.0
    for i in range(p.sl_w2.shape[1]):
        if i % 2 == 0:
            d0 += p.sl_w[s, i] * (sl[i, SL_S] - p0)
        else:
            d1 += p.sl_w[s, i] * (sl[i, SL_S] - q0)
    return p0 + d0, q0 + d1


@njit(cache=True, forceinline=True)
def liquid_after_step(s, ix, p, x, mj, tab):
    """The liquid's cg and inertia for slot ``s``'s next step, written to the liquid body's ``body_ipos``,
    ``body_inertia`` and ``body_iquat``: called by the step between ``mj_step2`` and ``mj_step1``, so the
    sensors and tyre forces are this step's (at its state) and the mass matrix ``mj_step1`` builds at the
    new state has the new cg. Each drive is extrapolated linearly from this step's and the one before to the
    step's middle (1.5 v_k - 0.5 v_(k-1): what the modes hold over the step they advance, k dt to (k + 1) dt)
    and to the new state's time (2 v_k - v_(k-1)).

    - The kineto-static body force (``liquid_drive``): the rigid-body one (:func:`_rigid_body_force`) or
      minus the tank-origin accelerometer; the table gives the cg of the free surface normal to it. The
      dynamic liquid's quasi-static share is at the tank origin's body force whatever ``liquid_drive``.
    - The dynamic liquid (``SLOSH``): each mode record i is driven by the body force at the height of its
      mass h_i (``sl_h``), -a_O - alpha x r - w x (w x r) (the acceleration of its pendulum's hinge, with
      the tilt: the Lagrangian's coupling, a symmetric mass matrix with the reaction of
      :func:`slosh_reaction`; :func:`slosh_advance`); the table is read at the kineto-static slope with each
      mode's share at the mode's slope.
    - The inertia (``liq_body`` 1): the equivalent model's body inertia at rest ``liq_rest`` plus the
      separation of its parts with the cg's offset D from rest (``liq_sep``: I_yy += mu_x D_x^2 + nu_x D_x,
      I_xx += mu_y D_y^2, I_zz += both); 0: the table's frozen inertia at the state.

    Nothing for solid cargo, and nothing (the liquid keeps its state) while a body force does not point
    clearly down (:data:`MIN_BODY_FORCE_Z`: weightless, or the first step after a reset)."""
    if tab.use[s] == 0:
        return
    sens = mj.sensordata
    R = mj.site_xmat[ix.tank_site]
    lp = x.acc_prev[s]
    fresh = lp[LP_A + 2] != 0.0  # 0: no step before (reset)
    ad, gd, ed = ix.accel, ix.gyro, ix.angacc
    a0, a1, a2 = sens[ad], sens[ad + 1], sens[ad + 2]
    e0, e1, e2 = sens[ed], sens[ed + 1], sens[ed + 2]
    al0 = R[0] * e0 + R[3] * e1 + R[6] * e2  # the angular acceleration in the tank frame
    al1 = R[1] * e0 + R[4] * e1 + R[7] * e2
    al2 = R[2] * e0 + R[5] * e1 + R[8] * e2
    w0, w1, w2 = sens[gd], sens[gd + 1], sens[gd + 2]
    dyn = p.liquid_model[s] == SLOSH
    # the kineto-static body force: the drive of the kineto-static liquid; the dynamic liquid's quasi-static
    # share (the dropped modes', 1 - phi) at the tank origin's (its modes read the accelerometer anyway)
    if p.liquid_drive[s] == RIGID_BODY and not dyn:
        f0, f1, f2 = _rigid_body_force(s, ix, p, mj, R)
    else:
        f0, f1, f2 = -a0, -a1, -a2
    # the kineto-static body force at the step's middle (m) and end (e), and the modes' drives
    (fm0, fm1, fm2), (fe0, fe1, fe2) = _extrapolated3(f0, f1, f2, lp, LP_F, fresh)
    (am0, am1, am2), (ae0, ae1, ae2) = _extrapolated3(a0, a1, a2, lp, LP_A, fresh)
    (lm0, lm1, lm2), (le0, le1, le2) = _extrapolated3(al0, al1, al2, lp, LP_ALPHA, fresh)
    (wm0, wm1, wm2), (we0, we1, we2) = _extrapolated3(w0, w1, w2, lp, LP_W, fresh)
    if fe2 >= -MIN_BODY_FORCE_Z or fm2 >= -MIN_BODY_FORCE_Z:  # the body force must point down, clearly
        return
    sl = x.slosh[s]
    am, lm, wm = (am0, am1, am2), (lm0, lm1, lm2), (wm0, wm1, wm2)
    ae, le, we = (ae0, ae1, ae2), (le0, le1, le2), (we0, we1, we2)
    if dyn and not modes_driven_down(s, p, am, lm, wm, ae, le, we):  # (else the liquid keeps its state)
        return
    fx, fy, fz = fe0, fe1, fe2
    if dyn:  # the slosh modes, each driven at its mass's height; the table at the effective slopes
        drive_modes(s, p, sl, am, lm, wm, ae, le, we)
        pe, qe = effective_slopes(s, p, sl, fe0 / fe2, fe1 / fe2)
        fx, fy = pe * fz, qe * fz
    n_p, n_q = tab.n_p[s], tab.n_q[s]
    lf = x.liq_force[s]
    lf[0], lf[1], lf[2] = fx, fy, fz
    liq = x.liq[s]
    table_lookup(tab.P[s, :n_p], tab.Q[s, :n_q], tab.iP[s, :n_p - 1], tab.iQ[s, :n_q - 1], tab.coef[s], p.p_max[s],
                 p.q_max[s], p.sgn_p[s], p.sgn_q[s], p.p_shift[s], fx, fy, fz, liq)
    if p.liq_body[s] != 0:  # the equivalent model's inertia: at rest, and its parts' separation with the offset
        I0, sep, c0 = p.liq_rest[s], p.liq_sep[s], p.liq_cg0[s]
        Dx, Dy = liq[0] - c0[0], liq[1] - c0[1]
        ex = sep[0] * Dx * Dx + sep[2] * Dx
        ey = sep[1] * Dy * Dy
        liq[3], liq[4], liq[5] = I0[0] + ey, I0[1] + ex, I0[2] + ex + ey
        liq[6], liq[7], liq[8] = I0[3], I0[4], I0[5]
    b = ix.liquid_body
    A, V = x.eig_a[s], x.eig_v[s]  # scratch in the state (an allocation per step costs more than the work)
    A[0, 0], A[1, 1], A[2, 2] = liq[3], liq[4], liq[5]
    A[0, 1] = A[1, 0] = liq[6]
    A[0, 2] = A[2, 0] = liq[7]
    A[1, 2] = A[2, 1] = liq[8]
    sym_eig3(A, V)
    ipos, inertia, iquat = mj.body_ipos, mj.body_inertia, mj.body_iquat
    ipos[b, 0], ipos[b, 1], ipos[b, 2] = liq[0], liq[1], liq[2]
    for k in range(3):
        inertia[b, k] = max(A[k, k], 1e-6)
    mat2quat(V, iquat[b])
