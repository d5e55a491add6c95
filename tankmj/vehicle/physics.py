"""The vehicle's force laws, compiled (numba): the one implementation that single runs and batches call.

Per step and slot, on the MjData/MjModel arrays themselves (:func:`sim_forces` before ``mj_step2``; the
liquid's laws, :func:`tankmj.vehicle.liquid_step.liquid_after_step` between ``mj_step2`` and ``mj_step1``, are
:mod:`tankmj.vehicle.liquid_step`'s; the step is :mod:`tankmj.sim.kernel.step`'s):

- tyres (thesis 4.2.3): per tyre (duals as two tyres at +/- half the dual spacing along the spin axis),
  the contact point where the rolled wheel's plane meets the road, the vertical force from the deflection
  along the wheel plane (zero off the ground), slips from the velocity of the contact point of the
  non-spinning hub carrier and the wheel spin, first-order slip relaxation (PAC2002 lengths), and the
  Magic Formula (:mod:`tankmj.vehicle.magic_formula`), mirrored for a tyre mounted on the other side than
  its file's TYRESIDE (Fy(alpha) -> -Fy(-alpha), Mz(alpha) -> -Mz(-alpha), as Adams and Chrono do); the
  forces act at the contact point on the wheel body, so Fx also drives the wheel spin (eq. 4.24);
- brakes (4.2.5): a torque on each wheel spin against its rotation;
- suspensions (eq. 4.21): per spring, static preload + K1 e + K2 e^5 + D de/dt about the static
  equilibrium (e = 0 at the printed ride height), at the spring spacing, on each axle's bounce and roll
  joints, plus an auxiliary roll stiffness;
- steering: a PID servo per steered wheel holding the road-wheel angle at the command (plus an optional
  compliance times the wheel's aligning moment, which turns the wheels back);
- fifth wheel (eq. 4.27): the roll spring with optional lash and a separation limit on the moment;
- the slosh modes' reaction on the liquid body (:func:`tankmj.vehicle.liquid_step.slosh_reaction`, with the
  dynamic liquid); the liquid's cg and inertia are :mod:`tankmj.vehicle.liquid_step`'s.

Arguments are named structures, NamedTuples of arrays with a leading slot axis whose sizes are data (one
compiled kernel for every axle, tyre and compartment count): :class:`Index` (shared by the slots of one
MJCF), :class:`Params`, :class:`Inputs`, :class:`State`, the MjData/MjModel views (:class:`Views`) and
the liquid tables (:class:`Tables`). A single run is a batch of one slot.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ..liquid.models import LiquidDrive
from . import road as RD
from . import vmath as vm
from .liquid_step import LP_N, MODE_FIELDS, SL_N, SLOSH, slosh_reaction
from .magic_formula import N_COEF, C, relaxation_lengths, tyre

# rows of the per-wheel diagnostics (State.diag, shape (nsim, N_DIAG, n_wheels))
D_FZ, D_FX, D_FY, D_KAPPA, D_ALPHA, D_MZ = range(6)
N_DIAG = 6
# rows of State.tw (nsim, N_TW, n_tyres): per tyre, the kernel's values between its passes (_wheels); TW_HX,
# TW_HY, TW_HZ: the wheel's heading in the road plane and TW_NX, TW_NY, TW_NZ the road's normal under it, at
# its first tyre; TW_PZ: the contact point's height
(TW_FZ, TW_VX, TW_VY, TW_DEN, TW_KAPPA, TW_ALPHA, TW_PX, TW_PY, TW_FX, TW_FY, TW_MZ, TW_KAPPA_K, TW_ALPHA_K, TW_HX, TW_HY,
 TW_HZ, TW_NX, TW_NY, TW_NZ, TW_PZ) = range(20)
N_TW = 20
#: float64 lanes of the SIMD code the tyre loops compile to (AVX2: 4); the per-tyre passes run whole
#: vectors of tyres (:func:`_segment`). Another width only costs speed, never changes a result.
SIMD_LANES = 4
#: the tyre rows' length (coef, slip, tw: one column per tyre, these many columns): a compile-time
#: constant, so that the compiled tyre passes address every row at a constant offset and LLVM vectorises
#: them (with the rows' length as data it needs a runtime alias check per coefficient row and gives up);
#: a vehicle has at most these many tyres (the number it has is data: ``len(Index.tyre_offset)``)
TYRES_MAX = 64
#: the per-tyre rows of a slot, records of fixed shape (numba knows the shape of a record's fields: the
#: offsets above are constants): ``coef`` (N_COEF, TYRES_MAX) in :class:`Params`; ``slip`` (2, TYRES_MAX)
#: and ``tw`` (N_TW, TYRES_MAX) in :class:`State`
TYRE_PARAMS = np.dtype([("coef", np.float64, (N_COEF, TYRES_MAX))], align=True)
TYRE_STATE = np.dtype([("slip", np.float64, (2, TYRES_MAX)), ("tw", np.float64, (N_TW, TYRES_MAX))], align=True)


class Index(NamedTuple):
    """Where things are in the model (shared by every slot of one MJCF; the sizes are the arrays' own).

    Per wheel side (w): ``hub_site`` the site at the wheel centre on its non-spinning carrier (axle or
    knuckle), ``hub_body`` that carrier, ``wheel_body`` the spinning wheel body the tyre forces act on,
    ``spin_dof`` its spin dof, ``wheel_axle`` its axle, ``tyre_start``/``tyre_count`` its tyres (1 single, 2
    dual). Per tyre (t): ``tyre_offset`` (m) its centre along the spin axis (+ left), ``tyre_mirror`` 1 where
    the file's TYRESIDE is the other side. Per axle (a): ``bounce_q``/``_d``, ``roll_q``/``_d`` its joints.
    Per steered wheel (s): ``steer_q``/``_d`` the steer joint, ``steer_wheel`` the wheel it carries.
    ``fw_roll_q``/``_d``: the fifth wheel's roll joint; ``accel``: the sensordata address of the tank-origin
    accelerometer; ``liquid_body``; ``tank_site``: the site at the tank origin (its frame is the tank frame);
    ``relax``: 1 for first-order slip relaxation; sensordata addresses of the tank's ``gyro`` (tank frame)
    and angular acceleration ``angacc`` (world frame), and of the acceleration ``rc_accel`` (world frame,
    less gravity) of ``rc_site``, the site at the trailer's roll centre (its frame: the trailer's)."""

    hub_site: np.ndarray
    hub_body: np.ndarray
    wheel_body: np.ndarray
    spin_dof: np.ndarray
    wheel_axle: np.ndarray
    tyre_start: np.ndarray
    tyre_count: np.ndarray
    tyre_offset: np.ndarray
    tyre_mirror: np.ndarray
    bounce_q: np.ndarray
    roll_q: np.ndarray
    bounce_d: np.ndarray
    roll_d: np.ndarray
    steer_q: np.ndarray
    steer_d: np.ndarray
    steer_wheel: np.ndarray
    fw_roll_q: int
    fw_roll_d: int
    accel: int
    liquid_body: int
    tank_site: int
    relax: int
    gyro: int = 0  # (defaults: a structure without those sensors, e.g. the FMU's one body, never reads them)
    angacc: int = 0
    rc_accel: int = 0
    rc_site: int = 0


class Params(NamedTuple):
    """Per-slot parameters (SI), every array with a leading slot axis (n).

    ``tyre`` (n,) :data:`TYRE_PARAMS` records: ``coef`` (N_COEF, TYRES_MAX) the tyre coefficients, one column
    per tyre (coefficient-major: the vectorised
    loops over the tyres read each row contiguously); per axle (n, a): ``k1`` (N/m), ``k2`` (N/m^5),
    ``damping`` (N s/m), ``preload`` (N: the static load a spring carries at e = 0), ``half_spacing`` (m),
    ``aux_roll`` (N m/rad); ``brake_gain`` (n, w; N m/Pa of chamber pressure above push-out); (n,):
    ``steer_kp``, ``steer_kd``, ``steer_ki`` (servo), ``steer_compliance`` (rad per N m of aligning moment),
    ``fw_k`` (N m/rad), ``fw_lash`` (rad each way), ``fw_limit`` (N m, the largest roll moment the
    fifth-wheel plate passes; inf: no separation), ``spin_eps`` (rad/s: the brake torque ramps over
    +-spin_eps), ``dt`` (s), ``p_max``, ``q_max`` and ``sgn_p``, ``sgn_q`` (n, 9): the liquid table's domain
    and quadrant mirror signs, ``p_shift``: added to the slope p before the lookup (a table of a fore-aft
    asymmetric liquid, tankmj.liquid.table; 0 otherwise); ``liquid_model`` (n,) a
    :class:`tankmj.liquid.models.LiquidModel`.

    The dynamic liquid (``SLOSH``; :mod:`tankmj.vehicle.liquid_step`, docs/slosh.md "In the vehicle"): mode records i (n, m),
    in pairs per compartment (rear to front), even i: x (the table's slope p), odd i: y (its slope q):
    ``sl_T`` (n, m, 4) the exact one-step transition matrix of the mode's oscillator (row-major 2 x 2 on
    (deviation, rate)); ``sl_w2`` omega^2 (1/s^2); ``sl_c`` 2 zeta omega (1/s); ``sl_phi`` the mode's share
    of its compartment's static cg shift; ``sl_J`` its compartment's dcg/dslope at rest (m); ``sl_h`` the
    tank-frame height of the mode's equivalent mass (m), where its force acts; ``sl_mass`` its compartment's
    liquid mass for the reaction force (kg; 0: no reaction); ``sl_frac`` that mass over the whole liquid's;
    ``sl_w`` the mode's weight in the effective slope of the combined table (phi for one compartment). A
    padded record (sl_T = 0, all else 0) does nothing.

    The liquid body (:class:`tankmj.liquid.slosh_equivalent.LiquidBody`): ``liquid_drive`` (n,) a
    :class:`tankmj.liquid.models.LiquidDrive`; ``mass_total`` (kg) the combination's mass and ``rc_to_tank``
    (m) the tank origin's distance ahead of the trailer's roll-centre site (the rigid-body drive);
    ``liq_body`` 1: the body carries the equivalent model's inertia, ``liq_rest`` (n, 6) about the rest cg
    ``liq_cg0`` (n, 3) and the separation factors ``liq_sep`` (n, 3: mu_x, mu_y (kg), nu_x (kg m)); 0: the
    table's frozen inertia."""

    tyre: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    damping: np.ndarray
    preload: np.ndarray
    half_spacing: np.ndarray
    aux_roll: np.ndarray
    brake_gain: np.ndarray
    steer_kp: np.ndarray
    steer_kd: np.ndarray
    steer_ki: np.ndarray
    steer_compliance: np.ndarray
    fw_k: np.ndarray
    fw_lash: np.ndarray
    fw_limit: np.ndarray
    spin_eps: np.ndarray
    dt: np.ndarray
    p_max: np.ndarray
    q_max: np.ndarray
    sgn_p: np.ndarray
    sgn_q: np.ndarray
    p_shift: np.ndarray
    liquid_model: np.ndarray
    sl_T: np.ndarray
    sl_w2: np.ndarray
    sl_c: np.ndarray
    sl_phi: np.ndarray
    sl_J: np.ndarray
    sl_h: np.ndarray
    sl_mass: np.ndarray
    sl_frac: np.ndarray
    sl_w: np.ndarray
    liquid_drive: np.ndarray
    mass_total: np.ndarray
    rc_to_tank: np.ndarray
    liq_body: np.ndarray
    liq_cg0: np.ndarray
    liq_rest: np.ndarray
    liq_sep: np.ndarray


class Inputs(NamedTuple):
    """Per-slot inputs of the coming step (the controllers write them, :mod:`tankmj.sim.kernel.control`):
    ``steer`` (n,) the road-wheel angle command (rad); per wheel side (n, w): ``brake_p`` the chamber
    pressure above push-out (Pa), ``brake_torque`` an extra brake torque (N m), ``drive`` the drive torque
    (N m)."""

    steer: np.ndarray
    brake_p: np.ndarray
    brake_torque: np.ndarray
    drive: np.ndarray


class State(NamedTuple):
    """Per-slot state the kernel carries and writes, every array with a leading slot axis (n).

    ``tyre`` (n,) :data:`TYRE_STATE` records: ``slip`` (2, TYRES_MAX) the relaxed kappa and alpha per tyre,
    ``tw`` (N_TW, TYRES_MAX) the tyres' values between the kernel's passes (``TW_*``: scratch, rewritten
    every step); ``steer_int`` (n, s) the integral of the
    steer-angle error (rad s); ``diag`` (n, N_DIAG, w) per wheel side: fz, fx, fy (sums over its tyres, N),
    kappa, alpha (means), mz (N m) (rows ``D_*``); ``liq`` (n, 9) the liquid table's last values (cg,
    inertia: the liquid body's), ``liq_force`` (n, 3) the body force per unit mass (tank frame, m/s^2) the table
    was read at (its free surface is normal to it); ``slosh`` (n, m, SL_N) per mode record (:class:`Params`): the modal slope s,
    its rate, the kineto-static slope s_ks it oscillates about (of the body force at the height of its mass,
    at the step's end), its acceleration, the offset of the whole liquid's cg it makes frac phi J (s - s_ks)
    (m), its amplitude weighted by its compartment's share of the liquid frac (s - s_ks), and s_ks held over
    the step it last advanced (columns ``liquid_step.SL_*``); ``acc_prev`` (n, LP_N) the liquid's drives the step before
    (columns ``liquid_step.LP_*``; 0 after a reset); ``eig_a``, ``eig_v`` (n, 3, 3) the liquid inertia's eigen-decomposition
    (scratch); ``active``, ``failed`` (n,) int8 (``failed``: :class:`tankmj.sim.kernel.state.Failure`)."""

    tyre: np.ndarray
    steer_int: np.ndarray
    diag: np.ndarray
    liq: np.ndarray
    liq_force: np.ndarray
    slosh: np.ndarray
    acc_prev: np.ndarray
    eig_a: np.ndarray
    eig_v: np.ndarray
    active: np.ndarray
    failed: np.ndarray


#: the fields with a slosh-mode axis (axis 1) in :class:`Params` and :class:`State`


def new_params(n: int, n_axles: int, n_wheels: int, n_modes: int = 2) -> Params:
    """Zero :class:`Params` for ``n`` slots (liquid table domain 1, mirror signs 1); the tyre coefficients'
    rows have :data:`TYRES_MAX` columns."""
    z = np.zeros
    f = {k: z(n) for k in Params._fields}
    f.update(tyre=z(n, TYRE_PARAMS), brake_gain=z((n, n_wheels)), sgn_p=np.ones((n, 9)), sgn_q=np.ones((n, 9)),
             liquid_model=z(n, np.int64), sl_T=z((n, n_modes, 4)), p_max=np.ones(n), q_max=np.ones(n),
             liquid_drive=np.full(n, int(LiquidDrive.TANK_ACCELEROMETER), np.int64), mass_total=np.ones(n),
             liq_body=z(n, np.int64), liq_cg0=z((n, 3)), liq_rest=z((n, 6)), liq_sep=z((n, 3)))
    for k in ("k1", "k2", "damping", "preload", "half_spacing", "aux_roll"):
        f[k] = z((n, n_axles))
    for k in ("sl_w2", "sl_c", "sl_phi", "sl_J", "sl_h", "sl_mass", "sl_frac", "sl_w"):
        f[k] = z((n, n_modes))
    return Params(**f)


def new_inputs(n: int, n_wheels: int) -> Inputs:
    z = np.zeros
    return Inputs(steer=z(n), brake_p=z((n, n_wheels)), brake_torque=z((n, n_wheels)), drive=z((n, n_wheels)))


def new_state(n: int, n_wheels: int, n_steer: int, n_modes: int = 2) -> State:
    """Zero :class:`State` for ``n`` slots, every slot active (the tyre rows: :data:`TYRES_MAX` columns)."""
    z = np.zeros
    return State(tyre=z(n, TYRE_STATE), steer_int=z((n, n_steer)), diag=z((n, N_DIAG, n_wheels)), liq=z((n, 9)),
                 liq_force=z((n, 3)), slosh=z((n, n_modes, SL_N)), acc_prev=z((n, LP_N)), eig_a=z((n, 3, 3)),
                 eig_v=z((n, 3, 3)), active=np.ones(n, np.int8), failed=z(n, np.int8))


def n_modes(records) -> int:
    """The number of slosh mode records of a :class:`Params` or :class:`State`."""
    return int(records.slosh.shape[1] if isinstance(records, State) else records.sl_w2.shape[1])


def with_modes(records, n: int):
    """``records`` (a :class:`Params` or :class:`State`) with ``n`` slosh mode records: its own first, the
    rest zero (a padded mode does nothing), or cut to ``n``; ``records`` itself when it has ``n``."""
    if n_modes(records) == n:
        return records
    out = {}
    for k, v in zip(records._fields, records):
        if k in MODE_FIELDS:
            w = np.zeros((v.shape[0], n, *v.shape[2:]), v.dtype)
            m = min(n, v.shape[1])
            w[:, :m] = v[:, :m]
            v = w
        out[k] = v
    return type(records)(**out)


def stacked(records: list, n_modes_: int):
    """One structure of many slots from one-slot :class:`Params`/:class:`State`/:class:`Inputs`, each
    padded to ``n_modes_`` mode records (copies)."""
    rs = [with_modes(r, n_modes_) if not isinstance(r, Inputs) else r for r in records]
    return type(rs[0])(**{k: np.concatenate([getattr(r, k) for r in rs]) for k in rs[0]._fields})


def put(dst, s: int, src) -> None:
    """Slot ``s`` of ``dst`` (a structure of many slots) set from the one-slot ``src`` (padded or cut to
    ``dst``'s mode records)."""
    if not isinstance(src, Inputs):
        src = with_modes(src, n_modes(dst))
    for d, v in zip(dst, src):
        d[s] = v[0]


class Views(NamedTuple):
    """One slot's MjData/MjModel arrays (views of its own, not copies: :func:`tankmj.vehicle.native.views`)."""

    site_xpos: np.ndarray
    site_xmat: np.ndarray
    cvel: np.ndarray
    subtree_com: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    sensordata: np.ndarray
    xfrc: np.ndarray
    qfrc: np.ndarray
    body_ipos: np.ndarray
    body_inertia: np.ndarray
    body_iquat: np.ndarray


class Tables(NamedTuple):
    """The liquid tables, padded to the largest grid (``n_p``/``n_q``: true sizes; ``use``: 0 = solid cargo)."""

    P: np.ndarray  # (n, mp)
    Q: np.ndarray  # (n, mq)
    iP: np.ndarray  # (n, mp - 1)
    iQ: np.ndarray  # (n, mq - 1)
    coef: np.ndarray  # (n, mp - 1, mq - 1, 16, 10)
    n_p: np.ndarray
    n_q: np.ndarray
    use: np.ndarray  # (n,) int8


@njit(error_model="numpy", forceinline=True)
def _n_segments(nt):
    """How many ranges of tyres (:func:`_segment`) cover ``nt`` tyres: 1, or 2 when a scalar tail is left;
    as a count the optimiser cannot see (:func:`tankmj.vehicle.vmath.opaque`), so that a loop over the
    ranges stays one loop, whatever it knows of ``nt``."""
    return vm.opaque(2 if nt > SIMD_LANES and nt % SIMD_LANES != 0 else 1)


@njit(error_model="numpy", forceinline=True)
def _segment(seg, nt):
    """Range ``seg`` (lo, hi) of the tyres a per-tyre pass runs over: 0, the whole vectors (all ``nt`` tyres
    when they are at most one vector or a whole number of them); 1, the last SIMD_LANES tyres, overlapping
    the first range (a pure pass recomputes the overlap to the same values). One loop run over both
    ranges, not two loops: LLVM does not vectorise a loop of a known trip count as short as SIMD_LANES
    (the runtime alias checks it would need do not pay for it). The bounds are unsigned: numba wraps a
    negative signed index around, a select LLVM cannot bound, so with a start that is not 0 it would not
    vectorise the loop ("cannot identify array bounds")."""
    if seg == 0:
        return np.uint64(0), np.uint64(nt - nt % SIMD_LANES if nt > SIMD_LANES else nt)
    return np.uint64(nt - SIMD_LANES), np.uint64(nt)


@njit(cache=True, error_model="numpy", fastmath={"contract"}, forceinline=True)
def _wheels(s, ix, p, u, x, mj, rd):
    """The tyres and brakes in three passes: the contact geometry and slips per wheel (scalar), the slip
    relaxation and the Magic Formula per tyre (loops the compiler vectorises: four tyres at once, over
    whole vectors only, the last overlapping the one before: :func:`_segment`), the forces on each wheel
    body and its brake torque (scalar). ``x.tw`` holds the tyres' values between them. The ground is the
    plane z = 0 of friction 1, or slot ``s``'s road when it has one (``rd.on[s]``, :mod:`tankmj.vehicle.road`:
    the contact geometry and the forces in the road's tangent plane, :func:`_road_contact`,
    :func:`_road_wheel_forces`; the plane's own lines stay as they are, so a run without a road keeps its
    bits)."""
    site_xpos, site_xmat, cvel = mj.site_xpos, mj.site_xmat, mj.cvel
    root = mj.subtree_com[1]
    qvel, xfrc, qfrc = mj.qvel, mj.xfrc, mj.qfrc
    tyres = x.tyre[s]
    c, tw, slip, diag = p.tyre[s].coef, tyres.tw, tyres.slip, x.diag[s]
    dt = p.dt[s]
    nw = ix.hub_site.shape[0]
    on_road = rd.on[s] != 0
    # (the road's test outside the wheel loops: one loop for each ground, so that the plane's keeps its code)
    for w in range(nw if on_road else 0):  # on a road: the contact in its tangent plane, into the same rows of tw
        site, hb, sd = ix.hub_site[w], ix.hub_body[w], ix.spin_dof[w]
        _road_contact(s, w, ix, c, tw, rd, site_xmat[site], site_xpos[site], cvel[hb], root, qvel[sd])
    for w in range(0 if on_road else nw):
        site, hb, sd = ix.hub_site[w], ix.hub_body[w], ix.spin_dof[w]
        R = site_xmat[site]
        hx, hy = R[0], R[3]  # the hub frame's x axis (heading), horizontal part
        nh = math.sqrt(hx * hx + hy * hy)
        hx, hy = hx / nh, hy / nh
        lx, ly = -hy, hx
        ax, ay, az = R[1], R[4], R[7]  # spin axis
        ux, uy, uz = -az * ax, -az * ay, 1.0 - az * az  # "up" in the wheel plane
        nu = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / nu, uy / nu, uz / nu
        cx, cy, cz_ = site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2]
        wx, wy, wz = cvel[hb, 0], cvel[hb, 1], cvel[hb, 2]
        vlx, vly, vlz = cvel[hb, 3], cvel[hb, 4], cvel[hb, 5]
        omega = qvel[sd]
        t0 = ix.tyre_start[w]
        tw[TW_HX, t0], tw[TW_HY, t0] = hx, hy  # for the force pass
        for t in range(t0, t0 + ix.tyre_count[w]):
            r0 = c[C.UNLOADED_RADIUS, t]
            o = ix.tyre_offset[t]
            tx, ty, tz = cx + o * ax, cy + o * ay, cz_ + o * az  # tyre centre
            dist = tz / uz  # from the tyre centre down the wheel plane to the road
            px, py = tx - dist * ux, ty - dist * uy  # contact point (z = 0)
            rx, ry, rz = px - root[0], py - root[1], -root[2]
            vcx = vlx + wy * rz - wz * ry
            vcy = vly + wz * rx - wx * rz
            vtz = vlz + wx * (ty - root[1]) - wy * (tx - root[0])  # vertical velocity of the tyre centre
            defl = r0 - dist
            fz = max(c[C.VERTICAL_STIFFNESS, t] * c[C.LCZ, t] * defl - c[C.VERTICAL_DAMPING, t] * vtz, 0.0) if defl > 0.0 else 0.0
            vx = vcx * hx + vcy * hy
            den = max(abs(vx), 0.5)
            tw[TW_FZ, t], tw[TW_VX, t], tw[TW_DEN, t] = fz, vx, den
            tw[TW_VY, t] = vcx * lx + vcy * ly
            tw[TW_KAPPA_K, t] = (omega * (r0 - max(defl, 0.0) / 3.0) - vx) / den  # the effective rolling radius
            tw[TW_PX, t], tw[TW_PY, t] = px, py
    # The per-tyre passes run over whole vectors of tyres (_segment): the first nt - nt % SIMD_LANES, then
    # (when some are left) the last SIMD_LANES again, which recomputes up to SIMD_LANES - 1 tyres to the
    # same values instead of a scalar tail (a scalar tyre costs about what a whole vector does). So each
    # pass is pure: the relaxation reads the kinematic slips (TW_KAPPA_K, TW_ALPHA_K) and last step's
    # relaxed ones (slip) and writes tw only; slip takes the new ones after it.
    nt = ix.tyre_offset.shape[0]
    nseg = _n_segments(nt)
    for seg in range(nseg):
        lo, hi = _segment(seg, nt)
        for t in range(lo, hi):
            tw[TW_ALPHA_K, t] = vm.atan(tw[TW_VY, t] / tw[TW_DEN, t])  # atan2(vy, den), den >= 0.5
    if ix.relax != 0:  # first-order slip relaxation (PAC2002 lengths)
        for seg in range(nseg):
            lo, hi = _segment(seg, nt)
            for t in range(lo, hi):  # (unsigned: no negative-index wrap-around, which stops the vectoriser)
                sk, sa = relaxation_lengths(c, t, tw[TW_FZ, t])
                s_dt = abs(tw[TW_VX, t]) * dt
                k0, a0 = slip[0, t], slip[1, t]
                tw[TW_KAPPA, t] = k0 + (tw[TW_KAPPA_K, t] - k0) * -vm.expm1(-s_dt / vm.vmax(sk, 1e-12))
                tw[TW_ALPHA, t] = a0 + (tw[TW_ALPHA_K, t] - a0) * -vm.expm1(-s_dt / vm.vmax(sa, 1e-12))
        for t in range(nt):
            slip[0, t], slip[1, t] = tw[TW_KAPPA, t], tw[TW_ALPHA, t]
    else:
        for t in range(nt):
            tw[TW_KAPPA, t], tw[TW_ALPHA, t] = tw[TW_KAPPA_K, t], tw[TW_ALPHA_K, t]
    for seg in range(nseg):  # the Magic Formula: tw's forces from its slips and loads
        lo, hi = _segment(seg, nt)
        for t in range(lo, hi):  # (unsigned)
            # mirrored for a tyre on the other side than its file's: Fy(alpha) -> -Fy(-alpha), Mz likewise
            sg = 1.0 - 2.0 * ix.tyre_mirror[t]
            fx, fy, mz = tyre(c, t, tw[TW_KAPPA, t], sg * tw[TW_ALPHA, t], tw[TW_FZ, t], 0.0)
            tw[TW_FX, t], tw[TW_FY, t], tw[TW_MZ, t] = fx, sg * fy, sg * mz
    for w in range(nw):  # the drive and brake torques on the spin dofs
        sd = ix.spin_dof[w]
        tb = u.brake_torque[s, w] + u.brake_p[s, w] * p.brake_gain[s, w]
        qfrc[sd] += u.drive[s, w] - tb * min(max(qvel[sd] / p.spin_eps[s], -1.0), 1.0)
    for w in range(nw if on_road else 0):  # on a road: the forces in its tangent plane
        _road_wheel_forces(w, ix.tyre_start[w], ix.tyre_count[w], tw, site_xpos[ix.hub_site[w]], xfrc[ix.wheel_body[w]],
                           diag)
    for w in range(0 if on_road else nw):
        site, wb = ix.hub_site[w], ix.wheel_body[w]
        t0, nt_w = ix.tyre_start[w], ix.tyre_count[w]
        hx, hy = tw[TW_HX, t0], tw[TW_HY, t0]  # the heading, as the geometry pass found it
        lx, ly = -hy, hx
        cx, cy, cz_ = site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2]
        Fx = Fy = Fz = Tx = Ty = Tz = 0.0
        sfx = sfy = smz = skap = salp = 0.0
        for t in range(t0, t0 + nt_w):
            fx, fy, mz, fz = tw[TW_FX, t], tw[TW_FY, t], tw[TW_MZ, t], tw[TW_FZ, t]
            gx, gy = fx * hx + fy * lx, fx * hy + fy * ly
            dx, dy, dz = tw[TW_PX, t] - cx, tw[TW_PY, t] - cy, -cz_  # contact point from the wheel centre (the body's com)
            Fx += gx
            Fy += gy
            Fz += fz
            Tx += dy * fz - dz * gy
            Ty += dz * gx - dx * fz
            Tz += dx * gy - dy * gx + mz
            sfx += fx
            sfy += fy
            smz += mz
            skap += tw[TW_KAPPA, t]
            salp += tw[TW_ALPHA, t]
        xfrc[wb, 0], xfrc[wb, 1], xfrc[wb, 2] = Fx, Fy, Fz
        xfrc[wb, 3], xfrc[wb, 4], xfrc[wb, 5] = Tx, Ty, Tz
        diag[D_FZ, w], diag[D_FX, w], diag[D_FY, w], diag[D_MZ, w] = Fz, sfx, sfy, smz
        diag[D_KAPPA, w], diag[D_ALPHA, w] = skap / nt_w, salp / nt_w


# --- the tyres on a road (tankmj.vehicle.road): _wheels' contact geometry and forces in the road's
# tangent plane under each wheel, for a slot with a road. The same laws as _wheels' lines for the plane
# z = 0 (which stay as they are, so that a run without a road keeps its bits), with the plane's normal n
# and height z0 under the hub: the heading h is the hub's x axis in that plane, the lateral l = n x h,
# the wheel plane's "up" leans toward n; the contact point is where the line from the tyre centre down
# the wheel plane meets the plane, the vertical force acts along n (from the deflection and the tyre
# centre's velocity along n), the slips are the contact point's velocity along h and l, and the Magic
# Formula's friction scaling factors LMUX, LMUY are the tyre's own times the road's friction scale there.
@njit(error_model="numpy", fastmath={"contract"}, forceinline=True)
def _road_contact(s, w, ix, c, tw, rd, R, hub, cv, root, omega):
    """Wheel ``w``'s tyres' loads, contact points and kinematic slips on slot ``s``'s road ``rd`` into
    ``tw`` (the rows _wheels' plane fills, and TW_PZ, TW_HZ, TW_NX..TW_NZ); ``R`` the hub site's frame,
    ``hub`` its position, ``cv`` the hub body's cvel, ``root`` the subtree com cvel refers to."""
    cx, cy, cz_ = hub[0], hub[1], hub[2]
    z0, nx, ny, nz, mu = RD.ground(rd, s, w, cx, cy)
    hx, hy, hz = R[0], R[3], R[6]  # the hub frame's x axis (heading) ...
    hn = hx * nx + hy * ny + hz * nz
    hx, hy, hz = hx - hn * nx, hy - hn * ny, hz - hn * nz  # ... in the road plane
    nh = math.sqrt(hx * hx + hy * hy + hz * hz)
    hx, hy, hz = hx / nh, hy / nh, hz / nh
    lx, ly, lz = ny * hz - nz * hy, nz * hx - nx * hz, nx * hy - ny * hx
    ax, ay, az = R[1], R[4], R[7]  # spin axis
    an = ax * nx + ay * ny + az * nz
    ux, uy, uz = nx - an * ax, ny - an * ay, nz - an * az  # "up" in the wheel plane
    nu = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / nu, uy / nu, uz / nu
    wx, wy, wz = cv[0], cv[1], cv[2]
    vlx, vly, vlz = cv[3], cv[4], cv[5]
    t0 = ix.tyre_start[w]
    tw[TW_HX, t0], tw[TW_HY, t0], tw[TW_HZ, t0] = hx, hy, hz  # for the force pass
    tw[TW_NX, t0], tw[TW_NY, t0], tw[TW_NZ, t0] = nx, ny, nz
    for t in range(t0, t0 + ix.tyre_count[w]):
        c[C.LMUX, t], c[C.LMUY, t] = rd.lmu[s, 0, t] * mu, rd.lmu[s, 1, t] * mu
        r0 = c[C.UNLOADED_RADIUS, t]
        o = ix.tyre_offset[t]
        tx, ty, tz = cx + o * ax, cy + o * ay, cz_ + o * az  # tyre centre
        dist = (nx * (tx - cx) + ny * (ty - cy) + nz * (tz - z0)) / (nx * ux + ny * uy + nz * uz)
        px, py = tx - dist * ux, ty - dist * uy
        pz = z0 - (nx * (px - cx) + ny * (py - cy)) / nz  # the contact point, on the plane
        rx, ry, rz = px - root[0], py - root[1], pz - root[2]
        vcx = vlx + wy * rz - wz * ry
        vcy = vly + wz * rx - wx * rz
        vcz = vlz + wx * ry - wy * rx
        qx, qy, qz = tx - root[0], ty - root[1], tz - root[2]
        vtn = (nx * (vlx + wy * qz - wz * qy) + ny * (vly + wz * qx - wx * qz)
               + nz * (vlz + wx * qy - wy * qx))  # the tyre centre's velocity along the road's normal
        defl = r0 - dist
        fz = max(c[C.VERTICAL_STIFFNESS, t] * c[C.LCZ, t] * defl - c[C.VERTICAL_DAMPING, t] * vtn, 0.0) if defl > 0.0 else 0.0
        vx = vcx * hx + vcy * hy + vcz * hz
        den = max(abs(vx), 0.5)
        tw[TW_FZ, t], tw[TW_VX, t], tw[TW_DEN, t] = fz, vx, den
        tw[TW_VY, t] = vcx * lx + vcy * ly + vcz * lz
        tw[TW_KAPPA_K, t] = (omega * (r0 - max(defl, 0.0) / 3.0) - vx) / den  # the effective rolling radius
        tw[TW_PX, t], tw[TW_PY, t], tw[TW_PZ, t] = px, py, pz


@njit(error_model="numpy", fastmath={"contract"}, forceinline=True)
def _road_wheel_forces(w, t0, nt_w, tw, hub, xf, diag):
    """Wheel ``w``'s tyre forces (tw, in its contact frame on the road) on its body: ``xf`` its xfrc row
    (force, torque about ``hub``, the wheel centre), and its diagnostics."""
    hx, hy, hz = tw[TW_HX, t0], tw[TW_HY, t0], tw[TW_HZ, t0]
    nx, ny, nz = tw[TW_NX, t0], tw[TW_NY, t0], tw[TW_NZ, t0]
    lx, ly, lz = ny * hz - nz * hy, nz * hx - nx * hz, nx * hy - ny * hx
    cx, cy, cz_ = hub[0], hub[1], hub[2]
    Fx = Fy = Fz = Tx = Ty = Tz = 0.0
    sfx = sfy = sfz = smz = skap = salp = 0.0
    for t in range(t0, t0 + nt_w):
        fx, fy, mz, fz = tw[TW_FX, t], tw[TW_FY, t], tw[TW_MZ, t], tw[TW_FZ, t]
        gx, gy, gz = fx * hx + fy * lx + fz * nx, fx * hy + fy * ly + fz * ny, fx * hz + fy * lz + fz * nz
        dx, dy, dz = tw[TW_PX, t] - cx, tw[TW_PY, t] - cy, tw[TW_PZ, t] - cz_
        Fx += gx
        Fy += gy
        Fz += gz
        Tx += dy * gz - dz * gy + mz * nx  # the aligning moment about the road's normal
        Ty += dz * gx - dx * gz + mz * ny
        Tz += dx * gy - dy * gx + mz * nz
        sfx += fx
        sfy += fy
        sfz += fz
        smz += mz
        skap += tw[TW_KAPPA, t]
        salp += tw[TW_ALPHA, t]
    xf[0], xf[1], xf[2], xf[3], xf[4], xf[5] = Fx, Fy, Fz, Tx, Ty, Tz
    diag[D_FZ, w], diag[D_FX, w], diag[D_FY, w], diag[D_MZ, w] = sfz, sfx, sfy, smz
    diag[D_KAPPA, w], diag[D_ALPHA, w] = skap / nt_w, salp / nt_w


@njit(cache=True, forceinline=True)
def _suspension(s, ix, p, mj):
    qpos, qvel, qfrc = mj.qpos, mj.qvel, mj.qfrc
    for k in range(ix.bounce_q.shape[0]):
        qb, qr = qpos[ix.bounce_q[k]], qpos[ix.roll_q[k]]
        vb, vr = qvel[ix.bounce_d[k]], qvel[ix.roll_d[k]]
        h = p.half_spacing[s, k]
        sr, cr = math.sin(qr), math.cos(qr)
        el, er = qb + h * sr, qb - h * sr  # compression of the left and right springs from equilibrium
        dl, dr = vb + h * cr * vr, vb - h * cr * vr
        k1, k2, d, p0 = p.k1[s, k], p.k2[s, k], p.damping[s, k], p.preload[s, k]
        fl = p0 + k1 * el + k2 * el**5 + d * dl
        fr = p0 + k1 * er + k2 * er**5 + d * dr
        qfrc[ix.bounce_d[k]] -= fl + fr
        qfrc[ix.roll_d[k]] -= h * cr * (fl - fr) + p.aux_roll[s, k] * qr


@njit(cache=True, forceinline=True)
def _steering(s, ix, p, u, x, mj):
    qpos, qvel, qfrc = mj.qpos, mj.qvel, mj.qfrc
    diag, steer_int = x.diag[s], x.steer_int[s]
    kp, ki, kd, comp, dt = p.steer_kp[s], p.steer_ki[s], p.steer_kd[s], p.steer_compliance[s], p.dt[s]
    for j in range(ix.steer_q.shape[0]):
        # a compliant steering yields to the aligning moment (about +z, against the steer: it turns the
        # wheels back toward their velocity)
        target = u.steer[s] + comp * diag[D_MZ, ix.steer_wheel[j]]
        err = target - qpos[ix.steer_q[j]]
        steer_int[j] += err * dt
        qfrc[ix.steer_d[j]] += kp * err + ki * steer_int[j] - kd * qvel[ix.steer_d[j]]


@njit(cache=True, forceinline=True)
def _fifth_wheel(s, ix, p, mj):
    th = mj.qpos[ix.fw_roll_q]
    free = p.fw_lash[s]
    e = th - free if th > free else (th + free if th < -free else 0.0)
    m = p.fw_k[s] * e
    lim = p.fw_limit[s]
    m = min(max(m, -lim), lim)
    mj.qfrc[ix.fw_roll_d] -= m


@njit(cache=True, forceinline=True)
def sim_forces(s, ix, p, u, x, mj, tab, rd):
    """All forces of slot ``s``'s coming step into its xfrc_applied / qfrc_applied (tyres on the road ``rd``
    (:class:`tankmj.vehicle.road.Road`), brakes, suspensions, steering, fifth wheel, the slosh modes'
    reaction); False (writing nothing) when its state is not finite. The liquid's cg and inertia are
    :func:`tankmj.vehicle.liquid_step.liquid_after_step`'s."""
    qpos = mj.qpos
    for k in range(qpos.shape[0]):
        if not math.isfinite(qpos[k]):
            return False
    mj.xfrc[:, :] = 0.0
    mj.qfrc[:] = 0.0
    _wheels(s, ix, p, u, x, mj, rd)
    _suspension(s, ix, p, mj)
    _steering(s, ix, p, u, x, mj)
    _fifth_wheel(s, ix, p, mj)
    if tab.use[s] != 0 and p.liquid_model[s] == SLOSH:  # from the state liquid_after_step left
        slosh_reaction(s, ix, p, x, mj)
    return True
