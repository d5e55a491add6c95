"""Compiled (numba) geometry of the sections and tanks: the one implementation behind
:meth:`ConvexSection.clip <tankmj.tank.section.ConvexSection.clip>`, ``support``, ``lower``/``upper``/
``half_width``, :meth:`Tank.profile <tankmj.tank.tank3d.Tank.profile>` and ``panel_nodes``, and of the
liquid solver's per-level work (:mod:`tankmj.liquid.solve`: breakpoints, quadrature, slices).

The liquid table build (issue 14) makes thousands of solver calls on a few hundred lines each; the
numpy version spent them in per-call array overhead. These kernels loop over the lines and do, per
line, the arithmetic of that version in the same order (elementwise operations are the same IEEE
operations; only sums of products may round differently in the last bit). The arrays a section or
tank hands in are its own, built once (``ConvexSection._kern``, ``Tank._kern``).

Section arrays: ``pts`` (P, 2) boundary piece ends; ``arcs`` (M, 5) rows (ch, cv, r, t0, t1) of the
merged arcs, grouped (``gstart`` (G + 1,) row offsets, ``ggauss`` (G,) 1 where a group is integrated by
Gauss quadrature: huge radii), ``W`` (M, 9, 6) their antiderivative coefficients; ``segs`` (S, 4);
``centroid`` (2,), ``full`` (6,) the whole section's moments, ``wh`` max(width, height).
A chain (lower/upper/right) is (edges, kind, par, lo, hi) as ``ConvexSection._chain_table``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * np.pi
_GL3_T = (np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)]) + 1.0) / 2.0
_GL3_W = np.array([5.0, 8.0, 5.0]) / 18.0
_GL8_T, _GL8_W = (lambda x, w: ((x + 1) / 2, w / 2))(*np.polynomial.legendre.leggauss(8))

_jit = njit(cache=True, error_model="numpy")
_jiti = njit(error_model="numpy", forceinline=True)  # small helpers of the loops: LLVM inlines them (no call, no reference counting of their arrays)


# --- chains: the section's boundary as functions ------------------------------------------------


@_jiti
def chain_eval1(edges, kind, par, lo, hi, x, sign, along_v):
    """(value, derivative) of a chain at one point ``x``."""
    nk = len(kind)
    i = np.searchsorted(edges, x, side="right") - 1
    if i < 0:
        i = 0
    elif i > nk - 1:
        i = nk - 1
    xm = x
    if xm < lo[i]:
        xm = lo[i]
    if xm > hi[i]:
        xm = hi[i]
    p0, p1, p2, p3 = par[i, 0], par[i, 1], par[i, 2], par[i, 3]
    if along_v:
        p0, p1 = p1, p0
        p2s, p3s = p3, p2
    else:
        p2s, p3s = p2, p3
    if kind[i] == 0:
        q = math.sqrt(max(p2 * p2 - (xm - p0) ** 2, 0.0))
        if along_v:
            return p1 + q, -(xm - p0) / max(q, 1e-300)
        return p1 + sign * q, -sign * (xm - p0) / max(q, 1e-300)
    s = (p3s - p1) / (p2s - p0)
    return p1 + (xm - p0) * s, s


@_jit
def chain_eval(edges, kind, par, lo, hi, x, sign, along_v):
    """(values, derivatives) of a chain at the points ``x`` (1D)."""
    n = len(x)
    v, d = np.empty(n), np.empty(n)
    for j in range(n):
        v[j], d[j] = chain_eval1(edges, kind, par, lo, hi, x[j], sign, along_v)
    return v, d


# --- support and clipping of a section ------------------------------------------------------------


@_jit
def _mod2pi(x):
    """x % (2 pi) as Python computes it (fmod, then + 2 pi for a negative remainder), without fmod's cost
    for |x| < 4 pi: a subtraction of 2 pi from x in [2 pi, 4 pi) is exact, as fmod's result."""
    if 0.0 <= x < TWO_PI:
        return x
    if TWO_PI <= x < 2.0 * TWO_PI:
        return x - TWO_PI
    if -TWO_PI <= x < 0.0:
        return x + TWO_PI
    if -2.0 * TWO_PI <= x < -TWO_PI:
        return (x + TWO_PI) + TWO_PI
    return x % TWO_PI


@_jit
def support1(ah, av, pts, arcs):
    """max over the section of ah*h + av*v."""
    return _support(ah, av, math.atan2(av, ah), math.hypot(ah, av), pts, arcs)


@_jiti
def _support(ah, av, phi, na, pts, arcs):
    """:func:`support1` given phi = atan2(av, ah) and na = hypot(ah, av)."""
    best = -np.inf
    for j in range(pts.shape[0]):
        val = ah * pts[j, 0] + av * pts[j, 1]
        if val > best:
            best = val
    if arcs.shape[0]:
        for j in range(arcs.shape[0]):
            rel = _mod2pi(phi - arcs[j, 3])
            if rel <= arcs[j, 4] - arcs[j, 3]:
                val = ah * arcs[j, 0] + av * arcs[j, 1] + arcs[j, 2] * na
                if val > best:
                    best = val
    return best


@_jit
def support(ah, av, pts, arcs):
    n = len(ah)
    out = np.empty(n)
    for i in range(n):
        out[i] = support1(ah[i], av[i], pts, arcs)
    return out


@_jit
def _integrands(h, v, dh, dv):
    """The Green's-theorem integrands of the six moments, CCW boundary."""
    return (h * dv, 0.5 * h * h * dv, -0.5 * v * v * dh, h * h * h * dv / 3.0, -(v * v * v) * dh / 3.0,
            0.5 * h * h * v * dv)


@_jiti
def _weighted_add(s, f, w):
    """s + f w for the six moments' tuples (a Gauss rule's accumulation, no array)."""
    return (s[0] + f[0] * w, s[1] + f[1] * w, s[2] + f[2] * w, s[3] + f[3] * w, s[4] + f[4] * w, s[5] + f[5] * w)


@_jiti
def _segment_moments(h0, v0, h1, v1, acc):
    """acc += the six contour integrals along the segment P0 -> P1 (3-point Gauss)."""
    dh, dv = h1 - h0, v1 - v0
    s = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for q in range(3):
        s = _weighted_add(s, _integrands(h0 + _GL3_T[q] * dh, v0 + _GL3_T[q] * dv, dh, dv), _GL3_W[q])
    for k in range(6):
        acc[k] += s[k]


@_jit
def _arc_gauss(ch, cv, r, ta, tb, out):
    """out = the six contour integrals along the arc from ta to tb (8-point Gauss)."""
    d = tb - ta
    s = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for q in range(8):
        th = ta + d * _GL8_T[q]
        c, sn = math.cos(th), math.sin(th)
        s = _weighted_add(s, _integrands(ch + r * c, cv + r * sn, -r * sn, r * c), _GL8_W[q])
    for k in range(6):
        out[k] = s[k] * d


@_jit
def arc_integrands(arcs, n):
    """The six Green's-theorem integrands of each arc at n equally spaced angles theta = 2 pi i / n of its
    circle (M, n, 6): the samples whose Fourier coefficients give the arcs' antiderivatives (``W``)."""
    M = arcs.shape[0]
    out = np.empty((M, n, 6))
    for j in range(M):
        ch, cv, r = arcs[j, 0], arcs[j, 1], arcs[j, 2]
        for i in range(n):
            th = i * TWO_PI / n
            c, sn = math.cos(th), math.sin(th)
            f0, f1, f2, f3, f4, f5 = _integrands(ch + r * c, cv + r * sn, -r * sn, r * c)
            out[j, i, 0], out[j, i, 1], out[j, i, 2] = f0, f1, f2
            out[j, i, 3], out[j, i, 4], out[j, i, 5] = f3, f4, f5
    return out


@_jit
def full_moments(whole, segs):
    """(A, Sh, Sv, Jhh, Jvv, Jhv) of the whole section: its arcs' integrals (``whole`` of
    :func:`arc_ends`) and its segments'."""
    out = np.zeros(6)
    for j in range(whole.shape[0]):
        for m in range(6):
            out[m] += whole[j, m]
    for i in range(segs.shape[0]):
        _segment_moments(segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3], out)
    return out


@_jit
def _trig_basis(theta, out):
    """out = [theta, sin k theta, cos k theta (k = 1..4)] (Chebyshev recurrences)."""
    s1, c1 = math.sin(theta), math.cos(theta)
    c2 = 2.0 * c1 * c1 - 1.0
    s2 = 2.0 * s1 * c1
    c3 = c1 * c2 - s1 * s2
    s3 = s1 * c2 + c1 * s2
    c4 = 2.0 * c2 * c2 - 1.0
    s4 = 2.0 * s2 * c2
    out[0] = theta
    out[1], out[2], out[3], out[4] = s1, s2, s3, s4
    out[5], out[6], out[7], out[8] = c1, c2, c3, c4


@_jit
def arc_ends(arcs, W, ggauss, gstart):
    """Per arc what the clip needs at its own ends, computed once per section: the trigonometric basis at
    t0 and at t1 (M, 2, 9), and the whole arc's integrals (M, 6: by its antiderivative or Gauss)."""
    M = arcs.shape[0]
    basis = np.empty((M, 2, 9))
    whole = np.zeros((M, 6))
    for g in range(len(ggauss)):
        for j in range(gstart[g], gstart[g + 1]):
            _trig_basis(arcs[j, 3], basis[j, 0])
            _trig_basis(arcs[j, 4], basis[j, 1])
            if ggauss[g]:
                _arc_gauss(arcs[j, 0], arcs[j, 1], arcs[j, 2], arcs[j, 3], arcs[j, 4], whole[j])
            else:
                for q in range(9):
                    for m in range(6):
                        whole[j, m] += (basis[j, 1, q] - basis[j, 0, q]) * W[j, q, m]
    geo = np.empty((M, 9))  # end points (h, v) at t0 and t1, unit vectors at t0 and t1, span <= pi
    for j in range(M):
        ch, cv, r, t0, t1 = arcs[j, 0], arcs[j, 1], arcs[j, 2], arcs[j, 3], arcs[j, 4]
        c0, s0, c1, s1 = math.cos(t0), math.sin(t0), math.cos(t1), math.sin(t1)
        geo[j, 0], geo[j, 1], geo[j, 2], geo[j, 3] = ch + r * c0, cv + r * s0, ch + r * c1, cv + r * s1
        geo[j, 4], geo[j, 5], geo[j, 6], geo[j, 7] = c0, s0, c1, s1
        geo[j, 8] = 1.0 if t1 - t0 <= np.pi - 1e-9 else 0.0
    return basis, whole, geo


@_jiti
def _basis_at(theta, j, arcs, ends, out):
    """_trig_basis(theta) for arc j, from the per-arc table at its ends (the same values)."""
    if theta == arcs[j, 3]:
        for q in range(9):
            out[q] = ends[j, 0, q]
    elif theta == arcs[j, 4]:
        for q in range(9):
            out[q] = ends[j, 1, q]
    else:
        _trig_basis(theta, out)


@_jiti
def _gauss_piece(j, ta, tb, arcs, whole, out):
    """_arc_gauss of arc j from ta to tb (empty and whole pieces from what is known)."""
    if tb == ta:
        for m in range(6):
            out[m] = 0.0
    elif ta == arcs[j, 3] and tb == arcs[j, 4]:
        for m in range(6):
            out[m] = whole[j, m]
    else:
        _arc_gauss(arcs[j, 0], arcs[j, 1], arcs[j, 2], ta, tb, out)


@_jiti
def _candidate(th, t0, t1, ch, cv, r, dh, dv, cand, row):
    """The point at angle th of the circle as a candidate chord end (chord coordinate, h, v), if on the arc."""
    if (th >= t0 - 1e-12) and (th <= t1 + 1e-12):
        ph = ch + r * math.cos(th)
        pv = cv + r * math.sin(th)
        cand[row, 0] = dh * ph + dv * pv
        cand[row, 1] = ph
        cand[row, 2] = pv
    else:
        cand[row, 0] = np.nan


@_jit
def clip1(ah, av, b, pts, arcs, W, gstart, ggauss, segs, centroid, full, wh, ends, whole, geo, mom, cand, wk):
    """Moments (into ``mom`` (6,)) of {p in section : ah*h + av*v <= b}; returns the chord length.
    ``ends``, ``whole``: :func:`arc_ends`; ``cand`` (4 M + S, 3): work space for the candidate chord ends
    (chord coordinate, h, v); ``wk`` (5, 9) work space."""
    na = math.hypot(ah, av)
    phi = math.atan2(av, ah)
    # lines that only touch the section (supporting lines) leave all of it or none
    tol = 1e-12 * (1.0 + abs(b) + na * wh)
    if b >= _support(ah, av, phi, na, pts, arcs) - tol:
        for m in range(6):
            mom[m] = full[m]
        return 0.0
    if b <= -_support(-ah, -av, math.atan2(-av, -ah), na, pts, arcs) + tol:
        for m in range(6):
            mom[m] = 0.0
        return 0.0
    for m in range(6):
        mom[m] = 0.0
    dh, dv = -av, ah  # chord direction: the region lies on its left
    mrg = 1e-8 * (1.0 + abs(b) + na * wh)
    nc = 0
    B, Bt, acc, ga, gb = wk[0], wk[1], wk[2, :6], wk[3, :6], wk[4, :6]
    ngrp = len(ggauss)
    for g in range(ngrp):
        j0, j1 = gstart[g], gstart[g + 1]
        m_g = j1 - j0
        acc[:6] = 0.0
        for j in range(j0, j1):
            ch, cv, r, t0, t1 = arcs[j, 0], arcs[j, 1], arcs[j, 2], arcs[j, 3], arcs[j, 4]
            # an arc clearly on one side of the line (by its end points and, where the direction of a or -a
            # points into it, its apex) is all in or all out: what the general case gives, without its acos
            g0 = ah * geo[j, 0] + av * geo[j, 1]
            g1 = ah * geo[j, 2] + av * geo[j, 3]
            if geo[j, 8] > 0:  # span <= pi
                x0 = geo[j, 4] * av - geo[j, 5] * ah
                x1 = ah * geo[j, 7] - av * geo[j, 6]
                eps = 1e-12 * na
                top_in = x0 >= -eps and x1 >= -eps
                bot_in = x0 <= eps and x1 <= eps
            else:
                top_in = bot_in = True
            ac = ah * ch + av * cv
            amax = ac + r * na if top_in else max(g0, g1)
            amin = ac - r * na if bot_in else min(g0, g1)
            row = nc + (j - j0)
            if amax <= b - mrg or amin >= b + mrg:
                if amax <= b - mrg:
                    for m in range(6):
                        acc[m] += whole[j, m]
                for e in range(4):
                    cand[row + e * m_g, 0] = np.nan
                continue
            if na > 0:
                k = (b - ah * ch - av * cv) / (r * na)
                if math.isnan(k):
                    k = 1.0
                elif k == np.inf:
                    k = 1.0
                elif k == -np.inf:
                    k = -1.0
            else:
                k = 1.0 if b >= 0 else -1.0
            k = min(max(k, -1.0), 1.0)
            tol_k = 1e-12 * (1.0 + abs(b) + na * wh) / (r * max(na, 1e-300))
            if k > 1.0 - tol_k:
                k = 1.0
            elif k < -1.0 + tol_k:
                k = -1.0
            alpha = 0.0 if k == 1.0 else (np.pi if k == -1.0 else math.acos(k))  # acos(+-1) exactly
            # the part of the circle outside the half-plane is theta in (phi - alpha, phi + alpha);
            # inside copies start at lo0 + 2 pi m and last 2 pi - 2 alpha
            lo0 = phi + alpha
            lo0 = lo0 + TWO_PI * math.floor((t0 - lo0) / TWO_PI)
            hi0 = lo0 + (TWO_PI - 2.0 * alpha)
            lo1, hi1 = lo0 + TWO_PI, hi0 + TWO_PI
            a_end = min(hi0, t1) if hi0 > t0 else t0  # piece [t0, a_end]
            if lo1 < t1:  # piece [b_sta, b_end]
                b_sta, b_end = lo1, min(hi1, t1)
            else:
                b_sta, b_end = t0, t0
            b_empty = b_sta == b_end
            if b_empty and a_end == t0:  # the arc lies outside
                pass
            elif b_empty and a_end == t1:  # the arc lies inside: its whole integrals
                for m in range(6):
                    acc[m] += whole[j, m]
            elif ggauss[g]:
                _gauss_piece(j, t0, a_end, arcs, whole, ga)
                _gauss_piece(j, b_sta, b_end, arcs, whole, gb)
                for m in range(6):
                    acc[m] += ga[m] + gb[m]
            else:  # antiderivative: basis(a_end) - basis(t0) + basis(b_end) - basis(b_sta)
                _basis_at(a_end, j, arcs, ends, B)
                for q in range(9):
                    B[q] = B[q] - ends[j, 0, q]
                if not b_empty:
                    _basis_at(b_end, j, arcs, ends, Bt)
                    for q in range(9):
                        B[q] = B[q] + Bt[q]
                    _basis_at(b_sta, j, arcs, ends, Bt)
                    for q in range(9):
                        B[q] = B[q] - Bt[q]
                for q in range(9):
                    for m in range(6):
                        acc[m] += B[q] * W[j, q, m]
            row = nc + (j - j0)
            if (k > -1.0) and (k < 1.0):  # a partial circle: where it crosses the line, the chord's candidates
                _candidate(lo0, t0, t1, ch, cv, r, dh, dv, cand, row)
                _candidate(hi0, t0, t1, ch, cv, r, dh, dv, cand, row + m_g)
                _candidate(lo1, t0, t1, ch, cv, r, dh, dv, cand, row + 2 * m_g)
                _candidate(hi1, t0, t1, ch, cv, r, dh, dv, cand, row + 3 * m_g)
            else:
                for e in range(4):
                    cand[row + e * m_g, 0] = np.nan
        nc += 4 * m_g
        for m in range(6):
            mom[m] += acc[m]
    ns = segs.shape[0]
    if ns:
        centre_in = ah * centroid[0] + av * centroid[1] <= b
        acc[:6] = 0.0
        for s in range(ns):
            h0, v0, h1, v1 = segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3]
            g0 = ah * h0 + av * v0 - b
            g1 = ah * h1 + av * v1 - b
            ts = g0 / (g0 - g1)
            if math.isnan(ts):
                ts = 0.0
            ts = min(max(ts, 0.0), 1.0)
            # a side lying on the line is a supporting line: in iff the section is on the inside
            on_line = abs(g0) <= tol and abs(g1) <= tol
            if abs(g0) <= tol:
                g0 = 0.0
            if abs(g1) <= tol:
                g1 = 0.0
            both_in = centre_in if on_line else (g0 <= 0 and g1 <= 0)
            cross = ((g0 <= 0) != (g1 <= 0)) and not on_line
            if both_in:
                ta, tb = 0.0, 1.0
            else:
                ta = ts if (cross and g0 > 0) else 0.0
                tb = (ts if g0 <= 0 else 1.0) if cross else ta  # ta == tb: empty
            if tb != ta:  # (an empty piece adds zeros)
                _segment_moments(h0 + ta * (h1 - h0), v0 + ta * (v1 - v0), h0 + tb * (h1 - h0), v0 + tb * (v1 - v0),
                                 acc)
            ph, pv = h0 + ts * (h1 - h0), v0 + ts * (v1 - v0)
            cand[nc + s, 0] = dh * ph + dv * pv if cross else np.nan
            cand[nc + s, 1] = ph
            cand[nc + s, 2] = pv
        nc += ns
        for m in range(6):
            mom[m] += acc[m]
    # the chord runs between the boundary intersections of smallest and largest chord coordinate
    nvalid = 0
    i_lo, i_hi = 0, 0
    s_lo, s_hi = np.inf, -np.inf
    for i in range(nc):
        sv = cand[i, 0]
        if not math.isnan(sv):
            nvalid += 1
            if sv < s_lo:
                s_lo, i_lo = sv, i
            if sv > s_hi:
                s_hi, i_hi = sv, i
    chord = 0.0
    if nvalid >= 2:
        e_h, e_v, n_h, n_v = cand[i_lo, 1], cand[i_lo, 2], cand[i_hi, 1], cand[i_hi, 2]
        _segment_moments(e_h, e_v, n_h, n_v, mom)
        chord = math.hypot(n_h - e_h, n_v - e_v)
    return chord


@_jit
def clip(ah, av, b, pts, arcs, W, gstart, ggauss, segs, centroid, full, wh, ends, whole, geo):
    """:func:`clip1` over the lines (1D arrays): moments (n, 6) and chords (n,)."""
    n = len(ah)
    mom = np.empty((n, 6))
    chord = np.empty(n)
    cand = np.empty((4 * arcs.shape[0] + segs.shape[0], 3))
    wk = np.empty((5, 9))
    for i in range(n):
        chord[i] = clip1(ah[i], av[i], b[i], pts, arcs, W, gstart, ggauss, segs, centroid, full, wh, ends, whole,
                         geo, mom[i], cand, wk)
    return mom, chord


# --- a tank: the profile along x, quadrature panels, slices ---------------------------------------


@_jiti
def profile1(x, low, up, height, similar):
    """(z_lo, sy, sz) at one station x (see :meth:`Tank.profile`); ``low``, ``up``: the long section's chains."""
    along_v = bool(0)  # a plain bool, as from Python (a literal False would compile chain_eval1 once more)
    zl = chain_eval1(low[0], low[1], low[2], low[3], low[4], x, -1.0, along_v)[0]
    zh = chain_eval1(up[0], up[1], up[2], up[3], up[4], x, 1.0, along_v)[0]
    sz = max(zh - zl, 0.0) / height
    return zl, (sz if similar else 1.0), sz


@_jiti
def _insert_unique(b, nb, x):
    """Insert ``x`` into the sorted, duplicate-free ``b[:nb]`` (unless it is there); the new count. (The
    break lists are a few dozen values: an insertion, as np.unique of them, without compiling numba's sort.)"""
    i = nb
    while i > 0 and b[i - 1] > x:
        i -= 1
    if i > 0 and b[i - 1] == x:
        return nb
    for k in range(nb, i, -1):
        b[k] = b[k - 1]
    b[i] = x
    return nb + 1


@_jit
def panel_nodes(tbreaks, breaks, singular, x0, x1, map_from, L, t, w):
    """Quadrature nodes and weights on [x0, x1] split at the tank's and the given breaks
    (:meth:`Tank.panel_nodes`: end zones mapped x = +-(L/2 - p^2), ``singular`` panel ends approached
    with p = p0 + (p1 - p0) s^2)."""
    b = np.empty(len(tbreaks) + len(breaks))  # the breaks in [x0, x1], sorted, each once
    nb = np.int64(0)  # int64 from the start: a literal 0 would compile _insert_unique for it too
    for v in tbreaks:
        if v >= x0 and v <= x1:
            nb = _insert_unique(b, nb, v)
    for v in breaks:
        if v >= x0 and v <= x1:
            nb = _insert_unique(b, nb, v)
    n = len(t)
    xs = np.empty(2 * n * max(nb - 1, 0))
    ws = np.empty(2 * n * max(nb - 1, 0))
    half = L / 2
    k = 0
    ns = len(singular)
    for ip in range(nb - 1):
        a, c = b[ip], b[ip + 1]
        if c - a < 1e-13:
            continue
        if c <= -map_from + 1e-12:  # left end zone: x = -L/2 + p^2
            p0, p1 = math.sqrt(max(a + half, 0.0)), math.sqrt(max(c + half, 0.0))
            xa, xb, zone = a, c, -1
        elif a >= map_from - 1e-12:  # right end zone: x = L/2 - p^2 (p0 at c, p1 at a)
            p0, p1 = math.sqrt(max(half - c, 0.0)), math.sqrt(max(half - a, 0.0))
            xa, xb, zone = c, a, 1
        else:
            p0, p1, xa, xb, zone = a, c, a, c, 0
        s0, s1 = False, False
        if ns:
            d0, d1 = np.inf, np.inf
            for v in singular:
                d0 = min(d0, abs(v - xa))
                d1 = min(d1, abs(v - xb))
            s0, s1 = d0 < 1e-9, d1 < 1e-9
        nparts = 1
        q0s, q1s, modes = (p0, 0.0), (p1, 0.0), (0 if s0 else (1 if s1 else -1), 0)
        if s0 and s1:
            pm = 0.5 * (p0 + p1)
            nparts, q0s, q1s, modes = 2, (p0, pm), (pm, p1), (0, 1)
        for part in range(nparts):
            q0, q1, mode = q0s[part], q1s[part], modes[part]
            d = q1 - q0
            for i in range(n):
                if mode == 0:
                    p, dp = q0 + d * (t[i] * t[i]), d * (2.0 * t[i] * w[i])
                elif mode == 1:
                    p, dp = q1 - d * (t[i] * t[i]), d * (2.0 * t[i] * w[i])
                else:
                    p, dp = q0 + d * t[i], d * w[i]
                if zone == -1:
                    xs[k], ws[k] = -half + p * p, dp * (2 * p)
                elif zone == 1:
                    xs[k], ws[k] = half - p * p, dp * (2 * p)
                else:
                    xs[k], ws[k] = p, dp * 1.0
                k += 1
    return xs[:k], ws[:k]


@_jit
def slice_moments(x, w, zl, sy, sz, A, Sh, Sv, Jhh, Jvv, Jhv, out):
    """out (10,) += the 3D moments of the slices at x (see :func:`tankmj.tank.tank3d.integrate_slices`)."""
    for i in range(len(x)):
        j = sy[i] * sz[i]
        a = j * A[i]
        ify = j * sy[i] * Sh[i]
        ifz = j * (zl[i] * A[i] + sz[i] * Sv[i])
        iyy = j * sy[i] * sy[i] * Jhh[i]
        izz = j * (zl[i] * zl[i] * A[i] + 2 * zl[i] * sz[i] * Sv[i] + sz[i] * sz[i] * Jvv[i])
        iyz = j * sy[i] * (zl[i] * Sh[i] + sz[i] * Jhv[i])
        xi, wi = x[i], w[i]
        out[0] += a * wi
        out[1] += xi * a * wi
        out[2] += ify * wi
        out[3] += ifz * wi
        out[4] += xi * xi * a * wi
        out[5] += iyy * wi
        out[6] += izz * wi
        out[7] += xi * ify * wi
        out[8] += xi * ifz * wi
        out[9] += iyz * wi


# --- the liquid solver's work at one level (tankmj.liquid.solve) ----------------------------------


@_jiti
def _g(u0, u1, u2, c, x, zl, sy, sz, s, sig, similar, pts, arcs, junc):
    """G_s(x) = b'(x) - sigma_s(x) for the special level s (see :meth:`LiquidSolver._breakpoints`)."""
    bp = c - u0 * x - u2 * zl
    if similar:
        return bp - sz * sig[s]
    ah, av = u1 * sy, u2 * sz
    if s == 0:
        return bp - support1(ah, av, pts, arcs)
    if s == 1:
        return bp + support1(-ah, -av, pts, arcs)
    return bp - (ah * junc[s - 2, 0] + av * junc[s - 2, 1])


@_jit
def _sign(v):
    return 1.0 if v > 0 else (-1.0 if v < 0 else (0.0 if v == 0 else v))


@_jit
def breakpoints(u, c, xs, pid, pzl, psy, psz, junc, similar, pts, arcs, low, up, height):
    """Stations x where the free surface {u . p = c} starts or stops touching the top or the bottom of the
    slices, or crosses a junction of the roll section: the sign changes of G_s between the solver's
    sample stations ``xs`` (panel ``pid``, profile ``pzl``, ``psy``, ``psz``), refined by Illinois
    (modified regula falsi) over all brackets at once until every |G| < 1e-11 or every bracket < 1e-12."""
    u0, u1, u2 = u[0], u[1], u[2]
    ns = 2 + junc.shape[0]
    sig = np.empty(ns)
    if similar:
        sig[0] = support1(u1, u2, pts, arcs)
        sig[1] = -support1(-u1, -u2, pts, arcs)
        for q in range(junc.shape[0]):
            sig[2 + q] = u1 * junc[q, 0] + u2 * junc[q, 1]
    N = len(xs)
    G = np.empty((N, ns))
    for i in range(N):
        for s in range(ns):
            G[i, s] = _g(u0, u1, u2, c, xs[i], pzl[i], psy[i], psz[i], s, sig, similar, pts, arcs, junc)
    nbr = 0
    for i in range(N - 1):
        if pid[i + 1] == pid[i]:
            for s in range(ns):
                if _sign(G[i + 1, s]) != _sign(G[i, s]):
                    nbr += 1
    a, b = np.empty(nbr), np.empty(nbr)
    ga, gb = np.empty(nbr), np.empty(nbr)
    ss = np.empty(nbr, np.int64)
    k = 0
    for i in range(N - 1):
        if pid[i + 1] == pid[i]:
            for s in range(ns):
                if _sign(G[i + 1, s]) != _sign(G[i, s]):
                    a[k], b[k], ga[k], gb[k], ss[k] = xs[i], xs[i + 1], G[i, s], G[i + 1, s], s
                    k += 1
    m = 0.5 * (a + b)
    if nbr == 0:
        return m
    last = np.zeros(nbr)
    for _ in range(40):
        gmax, dmax = 0.0, 0.0
        for k in range(nbr):
            if gb[k] != ga[k]:
                mk = (a[k] * gb[k] - b[k] * ga[k]) / (gb[k] - ga[k])
            else:
                mk = 0.5 * (a[k] + b[k])
            if math.isnan(mk):
                mk = 0.0
            elif mk == np.inf:
                mk = np.finfo(np.float64).max
            elif mk == -np.inf:
                mk = -np.finfo(np.float64).max
            mk = min(max(mk, min(a[k], b[k])), max(a[k], b[k]))
            m[k] = mk
            zl, sy, sz = profile1(mk, low, up, height, similar)
            gm = _g(u0, u1, u2, c, mk, zl, sy, sz, ss[k], sig, similar, pts, arcs, junc)
            new_a = _sign(gm) == _sign(ga[k])
            if new_a and last[k] == 1:
                gb[k] = 0.5 * gb[k]
            if (not new_a) and last[k] == -1:
                ga[k] = 0.5 * ga[k]
            if new_a:
                a[k], ga[k] = mk, gm
            else:
                b[k], gb[k] = mk, gm
            last[k] = 1.0 if new_a else -1.0
            gmax = max(gmax, abs(gm))
            dmax = max(dmax, abs(b[k] - a[k]))
        if gmax < 1e-11 or dmax < 1e-12:
            break
    return m


@_jit
def level_moments(u, c, xs, pid, pzl, psy, psz, junc, similar, pts, arcs, W, gstart, ggauss, segs, centroid, full,
                  wh, ends, whole, geo, low, up, height, tbreaks, x0, x1, map_from, L, t, w):
    """Ten volume moments of the liquid {u . p <= c} and dV/dc (:meth:`LiquidSolver.moments`)."""
    br = breakpoints(u, c, xs, pid, pzl, psy, psz, junc, similar, pts, arcs, low, up, height)
    x, wx = panel_nodes(tbreaks, br, br, x0, x1, map_from, L, t, w)
    n = len(x)
    zl, sy, sz = np.empty(n), np.empty(n), np.empty(n)
    ah, av, bp = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        zl[i], sy[i], sz[i] = profile1(x[i], low, up, height, similar)
        ah[i], av[i] = u[1] * sy[i], u[2] * sz[i]
        bp[i] = c - u[0] * x[i] - u[2] * zl[i]
    mom, chord = clip(ah, av, bp, pts, arcs, W, gstart, ggauss, segs, centroid, full, wh, ends, whole, geo)
    out = np.zeros(10)
    m = np.ascontiguousarray(mom.T)  # contiguous columns: the arrays slice_moments is compiled for from Python too
    slice_moments(x, wx, zl, sy, sz, m[0], m[1], m[2], m[3], m[4], m[5], out)
    dA = 0.0
    for i in range(n):
        na = math.hypot(ah[i], av[i])
        if na > 0:
            dA += sy[i] * sz[i] * chord[i] / na * wx[i]
    return out, dA


@_jit
def level_range(u, xs, pzl, psy, psz, pts, arcs):
    """The least and the largest u . p over the tank wall at the sample stations (the level below which
    the tank is empty and above which it is full, :meth:`LiquidSolver.level_bounds`)."""
    lo, hi = np.inf, -np.inf
    for i in range(len(xs)):
        ah, av = u[1] * psy[i], u[2] * psz[i]
        base = u[0] * xs[i] + u[2] * pzl[i]
        lo = min(lo, base - support1(-ah, -av, pts, arcs))
        hi = max(hi, base + support1(ah, av, pts, arcs))
    return lo, hi
