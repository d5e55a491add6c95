"""Compiled per-step kernel (numba): tyre kinematics, slip relaxation, the Magic Formula, suspensions,
brakes, steering and the liquid update, in one call per step.

The same force laws as :mod:`tankmj.vehicle.tire` (PAC2002 with combined
slip), :mod:`tankmj.vehicle.model` and :meth:`tankmj.liquid.table.LiquidTable.lookup`,
transcribed to scalar loops over the wheels so that one compiled call on the
MjData arrays replaces the ~300 small numpy calls per step that dominated the
step cost. ``tests/test_kernel.py`` checks the kernel's
tyre forces against ``tire.forces`` and its whole force set against the numpy
path of :class:`tankmj.vehicle.model.Vehicle` to round-off.

Coefficients travel as one float64 array in the order of ``COEFS``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

COEFS = (
    "FNOMIN", "LFZO", "UNLOADED_RADIUS", "VERTICAL_STIFFNESS", "LCZ", "VERTICAL_DAMPING",
    "LGAX", "PHX1", "PHX2", "LHX", "PVX1", "PVX2", "LVX", "LMUX", "PCX1", "LCX", "PDX1", "PDX2", "PDX3",
    "PEX1", "PEX2", "PEX3", "PEX4", "LEX", "PKX1", "PKX2", "PKX3", "LKX",
    "LGAY", "PHY1", "PHY2", "LHY", "PHY3", "PVY1", "PVY2", "LVY", "PVY3", "PVY4", "LMUY", "PCY1", "LCY",
    "PDY1", "PDY2", "PDY3", "PEY1", "PEY2", "PEY3", "PEY4", "LEY", "PKY1", "PKY2", "PKY3", "LKY",
    "RBX1", "RBX2", "LXAL", "RCX1", "REX1", "REX2", "RHX1",
    "RBY1", "RBY2", "RBY3", "LYKA", "RCY1", "REY1", "REY2", "RHY1", "RHY2", "RVY1", "RVY2", "RVY3", "RVY4",
    "RVY5", "RVY6", "LVYKA",
    "LGAZ", "QHZ1", "QHZ2", "QHZ3", "QHZ4", "QBZ1", "QBZ2", "QBZ3", "QBZ4", "QBZ5", "QCZ1", "QDZ1", "QDZ2",
    "QDZ3", "QDZ4", "LTR", "QEZ1", "QEZ2", "QEZ3", "QEZ4", "QEZ5", "QBZ9", "QBZ10", "QDZ6", "QDZ7", "LRES",
    "QDZ8", "QDZ9", "SSZ1", "SSZ2", "SSZ3", "SSZ4", "LS",
    "PTX1", "PTX2", "PTX3", "LSGKP", "PTY1", "PTY2", "LSGAL",
)
_I = {k: i for i, k in enumerate(COEFS)}
# module-level integer constants: numba folds them into the compiled code
globals().update({f"_{k}": i for k, i in _I.items()})
_EPS = 1e-6


def coef_vector(tire) -> np.ndarray:
    return np.array([float(tire._mf[k]) for k in COEFS])


@njit(cache=True)
def _safe(x):
    return x + math.copysign(_EPS, x)


@njit(cache=True)
def _mf_sin(B, C, D, E, x):
    bx = B * x
    return D * math.sin(C * math.atan(bx - E * (bx - math.atan(bx))))


@njit(cache=True)
def _mf_cos(B, C, E, x):
    bx = B * x
    return math.cos(C * math.atan(bx - E * (bx - math.atan(bx))))


@njit(cache=True)
def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@njit(cache=True)
def tire_forces(c, kappa, alpha, fz, gamma):
    """(Fx, Fy, Mz) of one tyre: PAC2002 with combined slip, as :func:`tankmj.vehicle.tire.forces`."""
    fz = max(fz, 0.0)
    fz0p = c[_FNOMIN] * c[_LFZO]
    dfz = (fz - fz0p) / fz0p
    # pure longitudinal
    gx = gamma * c[_LGAX]
    shx = (c[_PHX1] + c[_PHX2] * dfz) * c[_LHX]
    svx = fz * (c[_PVX1] + c[_PVX2] * dfz) * c[_LVX] * c[_LMUX]
    kx = kappa + shx
    cx = c[_PCX1] * c[_LCX]
    mux = (c[_PDX1] + c[_PDX2] * dfz) * (1.0 - c[_PDX3] * gx * gx) * c[_LMUX]
    dx = mux * fz
    ex = min((c[_PEX1] + c[_PEX2] * dfz + c[_PEX3] * dfz * dfz) * (1.0 - c[_PEX4] * _sign(kx)) * c[_LEX], 1.0)
    kxk = fz * (c[_PKX1] + c[_PKX2] * dfz) * math.exp(c[_PKX3] * dfz) * c[_LKX]
    bx = kxk / _safe(cx * dx)
    fx0 = _mf_sin(bx, cx, dx, ex, kx) + svx
    # pure lateral
    gy = gamma * c[_LGAY]
    shy = (c[_PHY1] + c[_PHY2] * dfz) * c[_LHY] + c[_PHY3] * gy
    svy = fz * ((c[_PVY1] + c[_PVY2] * dfz) * c[_LVY] + (c[_PVY3] + c[_PVY4] * dfz) * gy) * c[_LMUY]
    ay = alpha + shy
    cy = c[_PCY1] * c[_LCY]
    muy = (c[_PDY1] + c[_PDY2] * dfz) * (1.0 - c[_PDY3] * gy * gy) * c[_LMUY]
    dy = muy * fz
    ey = min((c[_PEY1] + c[_PEY2] * dfz) * (1.0 - (c[_PEY3] + c[_PEY4] * gy) * _sign(ay)) * c[_LEY], 1.0)
    kya = c[_PKY1] * fz0p * math.sin(2.0 * math.atan(fz / (c[_PKY2] * fz0p))) * (1.0 - c[_PKY3] * abs(gy)) * c[_LKY]
    by = kya / _safe(cy * dy)
    fy0 = _mf_sin(by, cy, dy, ey, ay) + svy
    # combined slip
    bxa = c[_RBX1] * math.cos(math.atan(c[_RBX2] * kappa)) * c[_LXAL]
    cxa = c[_RCX1]
    exa = min(c[_REX1] + c[_REX2] * dfz, 1.0)
    shxa = c[_RHX1]
    fx = _mf_cos(bxa, cxa, exa, alpha + shxa) / _mf_cos(bxa, cxa, exa, shxa) * fx0
    byk = c[_RBY1] * math.cos(math.atan(c[_RBY2] * (alpha - c[_RBY3]))) * c[_LYKA]
    cyk = c[_RCY1]
    eyk = min(c[_REY1] + c[_REY2] * dfz, 1.0)
    shyk = c[_RHY1] + c[_RHY2] * dfz
    g = _mf_cos(byk, cyk, eyk, kappa + shyk) / _mf_cos(byk, cyk, eyk, shyk)
    dvyk = muy * fz * (c[_RVY1] + c[_RVY2] * dfz + c[_RVY3] * gamma) * math.cos(math.atan(c[_RVY4] * alpha))
    svyk = dvyk * math.sin(c[_RVY5] * math.atan(c[_RVY6] * kappa)) * c[_LVYKA]
    fy = g * fy0 + svyk
    # aligning moment
    r0 = c[_UNLOADED_RADIUS]
    gz = gamma * c[_LGAZ]
    kya_s = _safe(kya)
    sht = c[_QHZ1] + c[_QHZ2] * dfz + (c[_QHZ3] + c[_QHZ4] * dfz) * gz
    at = alpha + sht
    ar = alpha + shy + svy / kya_s
    lky_muy = c[_LKY] / c[_LMUY]
    bt = (c[_QBZ1] + c[_QBZ2] * dfz + c[_QBZ3] * dfz * dfz) * (1.0 + c[_QBZ4] * gz + c[_QBZ5] * abs(gz)) * lky_muy
    ct = c[_QCZ1]
    dt = fz * (c[_QDZ1] + c[_QDZ2] * dfz) * (1.0 + c[_QDZ3] * gz + c[_QDZ4] * gz * gz) * (r0 / fz0p) * c[_LTR]
    et = (c[_QEZ1] + c[_QEZ2] * dfz + c[_QEZ3] * dfz * dfz) * (1.0 + (c[_QEZ4] + c[_QEZ5] * gz) * (2.0 / math.pi) * math.atan(bt * ct * at))
    et = min(et, 1.0)
    br = c[_QBZ9] * lky_muy + c[_QBZ10] * by * cy
    dr = fz * ((c[_QDZ6] + c[_QDZ7] * dfz) * c[_LRES] + (c[_QDZ8] + c[_QDZ9] * dfz) * gz) * r0 * c[_LMUY]
    k2 = (kxk / kya_s * kappa) ** 2
    at_eq = math.copysign(math.atan(math.sqrt(math.tan(at) ** 2 + k2)), at)
    ar_eq = math.copysign(math.atan(math.sqrt(math.tan(ar) ** 2 + k2)), ar)
    cos_a = math.cos(alpha)
    t = _mf_cos(bt, ct, et, at_eq) * dt * cos_a
    mzr = dr * math.cos(math.atan(br * ar_eq)) * cos_a
    s = r0 * (c[_SSZ1] + c[_SSZ2] * (fy / fz0p) + (c[_SSZ3] + c[_SSZ4] * dfz) * gamma) * c[_LS]
    mz = -t * (fy - svyk) + mzr + s * fx
    return fx, fy, mz


@njit(cache=True)
def tire_forces_array(c, kappa, alpha, fz, gamma):
    n = kappa.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        out[i, 0], out[i, 1], out[i, 2] = tire_forces(c, kappa[i], alpha[i], fz[i], gamma)
    return out


# --- the fused per-step call ----------------------------------------------------------------------------------
# Everything the coupled step computes in Python-free code, in one call on the MjData/MjModel arrays
# themselves (views bound once by Vehicle): tyres with slip relaxation, brakes, suspensions, steering and
# the liquid table lookup with the principal-axes update of the liquid body. Integer and float
# parameters travel packed, in the layouts below.
IP_BOUNCE_Q, IP_ROLL_Q, IP_BOUNCE_D, IP_ROLL_D = 0, 5, 10, 15  # 5 each
IP_STEER_Q, IP_STEER_D = 20, 22  # 2 each
IP_ACCEL, IP_LIQUID_BODY, IP_USE_LIQUID, IP_RELAX = 24, 25, 26, 27
N_IP = 28
FP_SPIN_EPS, FP_KP, FP_KD, FP_STEER, FP_DT, FP_PMAX, FP_QMAX, FP_BRAKE_P = 0, 1, 2, 3, 4, 5, 6, 7
FP_K1, FP_K2, FP_D, FP_HS = 8, 13, 18, 23  # 5 each
FP_NT = 28  # 10 wheel sides: tyres per side
FP_SGNP, FP_SGNQ = 38, 47  # 9 each: mirror signs of the liquid table's quadrants
FP_GAIN = 56  # 10 wheel sides: brake torque per Pa of (chamber - push-out) pressure; FP_BRAKE_P holds that pressure
N_FP = 66
WI_HUB_SITE, WI_HUB_BODY, WI_WHEEL_BODY, WI_SPIN_DOF = 0, 1, 2, 3  # rows of the (4, 10) wheel index array


@njit(cache=True)
def _wheels(c, wi, fp, relax, brake, drive, slip, site_xpos, site_xmat, cvel, root_com, qvel, xfrc, qfrc, diag):
    r0 = c[_UNLOADED_RADIUS]
    kz = c[_VERTICAL_STIFFNESS] * c[_LCZ]
    cz = c[_VERTICAL_DAMPING]
    fz0 = c[_FNOMIN]
    fz0p = fz0 * c[_LFZO]
    dt = fp[FP_DT]
    spin_eps = fp[FP_SPIN_EPS]
    for i in range(wi.shape[1]):
        site, hb, wb, sd = wi[WI_HUB_SITE, i], wi[WI_HUB_BODY, i], wi[WI_WHEEL_BODY, i], wi[WI_SPIN_DOF, i]
        hx, hy = site_xmat[site, 0], site_xmat[site, 3]  # x axis of the hub frame, world x and y components
        nh = math.sqrt(hx * hx + hy * hy)
        hx, hy = hx / nh, hy / nh
        lx, ly = -hy, hx
        cx, cy, cz_ = site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2]
        wx, wy, wz = cvel[hb, 0], cvel[hb, 1], cvel[hb, 2]
        rx, ry, rz = cx - root_com[0], cy - root_com[1], -root_com[2]  # contact point on the road below the hub
        vcx = cvel[hb, 3] + wy * rz - wz * ry
        vcy = cvel[hb, 4] + wz * rx - wx * rz
        vhz = cvel[hb, 5] + wx * ry - wy * rx
        defl = r0 - cz_
        fz = max(kz * defl - cz * vhz, 0.0) if defl > 0.0 else 0.0  # per tyre
        vx = vcx * hx + vcy * hy
        vy = vcx * lx + vcy * ly
        r_eff = r0 - max(defl, 0.0) / 3.0
        den = max(abs(vx), 0.5)
        omega = qvel[sd]
        kappa = (omega * r_eff - vx) / den
        alpha = math.atan2(vy, den)
        if relax:
            dfz = (fz - fz0p) / fz0p
            sk = fz * (c[_PTX1] + c[_PTX2] * dfz) * math.exp(-c[_PTX3] * dfz) * (r0 / fz0) * c[_LSGKP]
            sa = c[_PTY1] * math.sin(2.0 * math.atan(fz / (c[_PTY2] * fz0p))) * r0 * c[_LFZO] * c[_LSGAL]
            kappa = slip[0, i] + (kappa - slip[0, i]) * -math.expm1(-abs(vx) * dt / max(sk, 1e-12))
            alpha = slip[1, i] + (alpha - slip[1, i]) * -math.expm1(-abs(vx) * dt / max(sa, 1e-12))
            slip[0, i], slip[1, i] = kappa, alpha
        fx, fy, mz = tire_forces(c, kappa, alpha, fz, 0.0)
        n = fp[FP_NT + i]
        fz *= n
        fx *= n
        fy *= n
        mz *= n
        Fx = fx * hx + fy * lx
        Fy = fx * hy + fy * ly
        dz = -cz_  # contact point relative to the wheel centre: straight below it
        xfrc[wb, 0], xfrc[wb, 1], xfrc[wb, 2] = Fx, Fy, fz
        xfrc[wb, 3] = -dz * Fy
        xfrc[wb, 4] = dz * Fx
        xfrc[wb, 5] = mz
        tb = brake[i] + fp[FP_BRAKE_P] * fp[FP_GAIN + i]
        qfrc[sd] += drive[i] - tb * min(max(omega / spin_eps, -1.0), 1.0)
        diag[0, i], diag[1, i], diag[2, i], diag[3, i], diag[4, i] = fz, fx, fy, kappa, alpha


@njit(cache=True)
def _suspension_steer_packed(ip, fp, qpos, qvel, qfrc):
    for k in range(5):
        bq, rq, bd, rd = ip[IP_BOUNCE_Q + k], ip[IP_ROLL_Q + k], ip[IP_BOUNCE_D + k], ip[IP_ROLL_D + k]
        qb, qr = qpos[bq], qpos[rq]
        vb, vr = qvel[bd], qvel[rd]
        s = fp[FP_HS + k]
        sr, cr = math.sin(qr), math.cos(qr)
        el, er = qb + s * sr, qb - s * sr
        dl, dr = vb + s * cr * vr, vb - s * cr * vr
        k1, k2, d = fp[FP_K1 + k], fp[FP_K2 + k], fp[FP_D + k]
        fl = k1 * el + k2 * el**5 + d * dl
        fr = k1 * er + k2 * er**5 + d * dr
        qfrc[bd] -= fl + fr
        qfrc[rd] -= s * cr * (fl - fr)
    kp, kd, cmd = fp[FP_KP], fp[FP_KD], fp[FP_STEER]
    for j in range(2):
        qfrc[ip[IP_STEER_D + j]] += kp * (cmd - qpos[ip[IP_STEER_Q + j]]) - kd * qvel[ip[IP_STEER_D + j]]


@njit(cache=True)
def sym_eig3(A, V):
    """Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations, in place: on return the
    diagonal of ``A`` holds the eigenvalues and the columns of ``V`` the (right-handed) eigenvectors."""
    for a in range(3):
        for b in range(3):
            V[a, b] = 1.0 if a == b else 0.0
    for _ in range(30):
        off = A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[1, 2] * A[1, 2]
        if off <= 1e-30 * (A[0, 0] * A[0, 0] + A[1, 1] * A[1, 1] + A[2, 2] * A[2, 2]) or off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[p, q]
            if apq == 0.0:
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
def table_lookup(fp, tP, tQ, tiP, tiQ, tC, fx, fy, fz, out):
    """The liquid table's cubic-spline lookup (as ``LiquidTable.lookup``) for body force f, into ``out`` (9)."""
    p, q = fx / fz, fy / fz
    sp, sq = p < 0.0, q < 0.0
    p = min(abs(p), fp[FP_PMAX])
    q = min(abs(q), fp[FP_QMAX])
    i = min(max(np.searchsorted(tP, p, side="right") - 1, 0), tP.shape[0] - 2)
    j = min(max(np.searchsorted(tQ, q, side="right") - 1, 0), tQ.shape[0] - 2)
    s = (p - tP[i]) * tiP[i]
    t = (q - tQ[j]) * tiQ[j]
    for k in range(9):
        acc = 0.0
        sa = 1.0
        for a in range(4):
            tb = 1.0
            for b in range(4):
                acc += tC[i, j, 4 * a + b, k] * sa * tb
                tb *= t
            sa *= s
        if sp:
            acc *= fp[FP_SGNP + k]
        if sq:
            acc *= fp[FP_SGNQ + k]
        out[k] = acc


@njit(cache=True)
def _liquid(ip, fp, sensordata, body_ipos, body_inertia, body_iquat, tP, tQ, tiP, tiQ, tC, liq):
    adr = ip[IP_ACCEL]
    a0, a1, a2 = sensordata[adr], sensordata[adr + 1], sensordata[adr + 2]
    if a2 <= 0.0:  # -a must point down to be a body force the table knows
        return
    table_lookup(fp, tP, tQ, tiP, tiQ, tC, -a0, -a1, -a2, liq)
    b = ip[IP_LIQUID_BODY]
    A = np.empty((3, 3))
    V = np.empty((3, 3))
    A[0, 0], A[1, 1], A[2, 2] = liq[3], liq[4], liq[5]
    A[0, 1] = A[1, 0] = liq[6]
    A[0, 2] = A[2, 0] = liq[7]
    A[1, 2] = A[2, 1] = liq[8]
    sym_eig3(A, V)
    body_ipos[b, 0], body_ipos[b, 1], body_ipos[b, 2] = liq[0], liq[1], liq[2]
    for k in range(3):
        body_inertia[b, k] = max(A[k, k], 1e-6)
    q = np.empty(4)
    mat2quat(V, q)
    for k in range(4):
        body_iquat[b, k] = q[k]


@njit(cache=True)
def _sim_forces(coef, ip, wi, fp, brake, drive, slip, site_xpos, site_xmat, cvel, subtree_com, qpos, qvel, sensordata,
                xfrc, qfrc, body_ipos, body_inertia, body_iquat, tP, tQ, tiP, tiQ, tC, use_liquid, diag, liq):
    """All forces of one simulation's step, written into ``xfrc`` (xfrc_applied) and ``qfrc``
    (qfrc_applied), and the liquid body's inertial frame; returns False (writing nothing) when the state
    is not finite."""
    for k in range(qpos.shape[0]):
        if not math.isfinite(qpos[k]):
            return False
    xfrc[:, :] = 0.0
    qfrc[:] = 0.0
    _wheels(coef, wi, fp, ip[IP_RELAX] != 0, brake, drive, slip, site_xpos, site_xmat, cvel, subtree_com[1], qvel,
            xfrc, qfrc, diag)
    _suspension_steer_packed(ip, fp, qpos, qvel, qfrc)
    if use_liquid:
        _liquid(ip, fp, sensordata, body_ipos, body_inertia, body_iquat, tP, tQ, tiP, tiQ, tC, liq)
    return True


@njit(cache=True)
def coupled(coef, ip, wi, fp, brake, drive, slip, site_xpos, site_xmat, cvel, subtree_com, qpos, qvel, sensordata,
            xfrc, qfrc, body_ipos, body_inertia, body_iquat, tP, tQ, tiP, tiQ, tC, diag, liq):
    """:func:`_sim_forces` of a single run, on its MjData/MjModel arrays."""
    return _sim_forces(coef, ip, wi, fp, brake, drive, slip, site_xpos, site_xmat, cvel, subtree_com, qpos, qvel,
                       sensordata, xfrc, qfrc, body_ipos, body_inertia, body_iquat, tP, tQ, tiP, tiQ, tC,
                       ip[IP_USE_LIQUID] != 0, diag, liq)


@njit(cache=True, parallel=True)
def coupled_batch(coef, ip, wi, FP, BRAKE, DRIVE, SLIP, SITE_XPOS, SITE_XMAT, CVEL, SUBTREE_COM, QPOS, QVEL, SENS,
                  XFRC, QFRC, BIPOS, BINERTIA, BIQUAT, TP, TQ, TIP, TIQ, TC, NP, NQ, USE_LIQ, DIAG, LIQ, ACTIVE, FAILED):
    """:func:`_sim_forces` for every active simulation of a batch: the arrays carry a leading simulation axis
    (the tables padded to the largest grid, ``NP``/``NQ`` their true sizes). A simulation whose state is
    not finite is marked in ``FAILED`` and skipped; returns False when any failed."""
    for s in prange(QPOS.shape[0]):  # the simulations are independent: in parallel over the cores
        if ACTIVE[s] == 0:
            continue
        p, q = NP[s], NQ[s]
        if not _sim_forces(coef, ip, wi, FP[s], BRAKE[s], DRIVE[s], SLIP[s], SITE_XPOS[s], SITE_XMAT[s], CVEL[s],
                           SUBTREE_COM[s], QPOS[s], QVEL[s], SENS[s], XFRC[s], QFRC[s], BIPOS[s], BINERTIA[s],
                           BIQUAT[s], TP[s, :p], TQ[s, :q], TIP[s, :p - 1], TIQ[s, :q - 1], TC[s], USE_LIQ[s] != 0,
                           DIAG[s], LIQ[s]):
            FAILED[s] = 1
    for s in range(FAILED.shape[0]):
        if FAILED[s] != 0 and ACTIVE[s] != 0:
            return False
    return True
