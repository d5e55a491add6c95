"""The road, compiled: where a point is on it (station and lateral offset), its height, normal and friction
scale there, and the point at a station (for the driver's preview and for drawing).

A road (:mod:`tankmj.sim.roads` builds it from a scenario) is a reference line in the ground plane with a
height profile and friction zones along it:

- the reference line is a chain of circular arcs (samples i at stations ``s[i]``, positions ``x[i]``,
  ``y[i]``, headings ``psi[i]``; interval i, from sample i to i + 1, has the constant curvature ``kap[i]``):
  exact for straights and arcs, a clothoid as arcs of its mean curvature per interval of at most
  :data:`tankmj.sim.roads.SAMPLE_M` (heading exact at the samples, position
  within h^2 / (12 R) of the clothoid's, :mod:`tankmj.sim.roads`). The chain is
  continuous in position and heading, so a point's station and lateral offset are continuous. Before
  the first and after the last sample the end intervals go on (a straight, or the arc);
- the height profile (points j at stations ``ps[j]``): the grade ``pg`` (dz/ds) and the crossfall ``pc``
  (dz/dl, l the lateral offset, + left, ISO 8855) vary linearly between the points, constant beyond;
  the reference line's height ``pz`` is the integral of the grade, and the surface is
  z(s, l) = z_ref(s) + pc(s) l (straight across);
- friction zones (from stations ``fs[k]``): a scale of the tyres' own friction (their LMUX and LMUY, as the
  Magic Formula's scaling factors are meant to be used for another road surface) left (l >= 0, ``fl``) and
  right (``fr``) of the reference line; before the first zone the first zone's.

:class:`Road` holds one road per slot, padded (``n_line``, ``n_prof``, ``n_fric``: the true sizes), an
``on`` flag (0: the flat plane z = 0 of friction 1, every run without a road: :func:`ground` answers it
without a look-up), the tyres' own LMUX/LMUY (``lmu``, the slot's vehicle's, which the contact scales by
the friction there) and the last interval found per wheel and per controller query point (``hint``:
a look-up walks from there, one interval at a time, so a wheel moving along costs one projection a step).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

#: hint columns: the wheels' (0 .. HINT_WHEELS - 1), then the controllers' query points
HINT_WHEELS = 64
H_DRIVER, H_PREVIEW, H_TRAILER = HINT_WHEELS, HINT_WHEELS + 1, HINT_WHEELS + 2
N_HINTS = HINT_WHEELS + 3
#: the most intervals one look-up walks (a wheel moves a few cm a step; a first look-up from the start
#: walks to where the point is); past it the look-up answers from where it got to
MAX_WALK = 100000
_FLAT_KAPPA = 1e-12  # a curvature below it is a straight (1/m)


class Road(NamedTuple):
    on: np.ndarray  # (n,) int8
    n_line: np.ndarray  # (n,) int64
    s: np.ndarray  # (n, m) m
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray  # rad
    cpsi: np.ndarray  # cos(psi), sin(psi) (set with psi: :func:`set_slot`)
    spsi: np.ndarray
    kap: np.ndarray  # 1/m, of interval i
    n_prof: np.ndarray
    ps: np.ndarray  # (n, q) m
    pz: np.ndarray  # m
    pg: np.ndarray  # grade dz/ds
    pc: np.ndarray  # crossfall dz/dl
    n_fric: np.ndarray
    fs: np.ndarray  # (n, f) m
    fl: np.ndarray
    fr: np.ndarray
    lmu: np.ndarray  # (n, 2, TYRES_MAX): the tyres' own LMUX, LMUY
    hint: np.ndarray  # (n, N_HINTS) int64


def new(n: int, m: int = 2, q: int = 1, f: int = 1, tyres_max: int = 64) -> Road:
    """``n`` slots of the flat road (``on`` 0), room for ``m`` line samples, ``q`` profile points, ``f``
    friction zones per slot."""
    z = np.zeros
    return Road(on=z(n, np.int8), n_line=np.full(n, 2, np.int64), s=np.tile(np.arange(m, dtype=float), (n, 1)),
                x=z((n, m)), y=z((n, m)), psi=z((n, m)), cpsi=np.ones((n, m)), spsi=z((n, m)), kap=z((n, m)), n_prof=np.ones(n, np.int64), ps=z((n, q)),
                pz=z((n, q)), pg=z((n, q)), pc=z((n, q)), n_fric=np.ones(n, np.int64), fs=z((n, f)),
                fl=np.ones((n, f)), fr=np.ones((n, f)), lmu=np.ones((n, 2, tyres_max)), hint=z((n, N_HINTS), np.int64))


@njit(error_model="numpy", forceinline=True)
def _in_interval(x, y, cpsi, spsi, kap, i, px, py):
    """(delta, lateral) of the point (px, py) on the arc of interval i (from its start, along it; + left);
    ``cpsi``, ``spsi``: the cosines and sines of the samples' headings."""
    c, sn = cpsi[i], spsi[i]
    dx, dy = px - x[i], py - y[i]
    a = dx * c + dy * sn
    b = -dx * sn + dy * c
    k = kap[i]
    if abs(k) < _FLAT_KAPPA:
        return a, b
    ka, kb = k * a, 1.0 - k * b
    return math.atan2(ka, kb) / k, (2.0 * b - k * (a * a + b * b)) / (1.0 + math.sqrt(ka * ka + kb * kb))


@njit(error_model="numpy", forceinline=True)
def project(s, x, y, psi, cpsi, spsi, kap, n, px, py, i0):
    """Where the point (px, py) is on the reference line of samples ``s, x, y, psi, kap`` (the first ``n``;
    ``cpsi``, ``spsi`` the cosines and sines of ``psi``): (station, lateral offset (+ left), heading there,
    curvature there, its interval), walking from interval ``i0``."""
    last = n - 2
    i = min(max(i0, 0), last)
    d, l = _in_interval(x, y, cpsi, spsi, kap, i, px, py)
    for _ in range(MAX_WALK):
        if d < 0.0 and i > 0:
            i -= 1
        elif d > s[i + 1] - s[i] and i < last:
            i += 1
        else:
            break
        d, l = _in_interval(x, y, cpsi, spsi, kap, i, px, py)
    return s[i] + d, l, psi[i] + kap[i] * d, kap[i], i


@njit(error_model="numpy", forceinline=True)
def interval_at(s, n, st, i0):
    """The interval of the reference line (samples ``s``, the first ``n``) that holds station ``st``,
    walking from ``i0`` (the end intervals beyond the ends)."""
    last = n - 2
    i = min(max(i0, 0), last)
    while st < s[i] and i > 0:
        i -= 1
    while st > s[i + 1] and i < last:
        i += 1
    return i


@njit(error_model="numpy", forceinline=True)
def point(s, x, y, psi, cpsi, spsi, kap, n, st, lat, i0):
    """(x, y, heading, interval) of the point at station ``st`` and lateral offset ``lat`` (+ left)
    (arguments as :func:`project`'s)."""
    i = interval_at(s, n, st, i0)
    d = st - s[i]
    k = kap[i]
    th = k * d
    if abs(th) < 1e-6:  # sin(th)/k and (1 - cos th)/k by their series (no cancellation)
        al, le = d * (1.0 - th * th / 6.0), d * th / 2.0
    else:
        al, le = math.sin(th) / k, (1.0 - math.cos(th)) / k
    c, sn = cpsi[i], spsi[i]
    h = psi[i] + th
    return (x[i] + al * c - le * sn - lat * math.sin(h), y[i] + al * sn + le * c + lat * math.cos(h), h, i)


@njit(error_model="numpy", forceinline=True)
def surface(ps, pz, pg, pc, q, st, lat):
    """(z, dz/ds, dz/dl) of the road surface at station ``st``, lateral offset ``lat`` (profile points
    ``ps, pz, pg, pc``, the first ``q``): grade and crossfall linear between the points, constant beyond."""
    if q == 1 or st <= ps[0]:
        g, c = pg[0], pc[0]
        return pz[0] + g * (st - ps[0]) + c * lat, g, c
    j = 0
    while j < q - 2 and st > ps[j + 1]:
        j += 1
    if st >= ps[q - 1]:
        g, c = pg[q - 1], pc[q - 1]
        return pz[q - 1] + g * (st - ps[q - 1]) + c * lat, g, c
    h = ps[j + 1] - ps[j]
    u = st - ps[j]
    dg, dc = (pg[j + 1] - pg[j]) / h, (pc[j + 1] - pc[j]) / h
    g, c = pg[j] + dg * u, pc[j] + dc * u
    return pz[j] + pg[j] * u + 0.5 * dg * u * u + c * lat, g + dc * lat, c


@njit(error_model="numpy", forceinline=True)
def friction(fs, fl, fr, nf, st, lat):
    """The friction scale at station ``st``, lateral offset ``lat`` (zones from ``fs``, the first ``nf``)."""
    k = 0
    while k < nf - 1 and st >= fs[k + 1]:
        k += 1
    return fl[k] if lat >= 0.0 else fr[k]


@njit(error_model="numpy", forceinline=True)
def ground(R, s, h, px, py):
    """The road of slot ``s`` under the point (px, py): (z, nx, ny, nz, mu): the height of its surface
    there, its upward unit normal and the friction scale; hint column ``h`` (a wheel's, or a controller's
    point). The flat road (``on`` 0): (0, 0, 0, 1, 1)."""
    if R.on[s] == 0:
        return 0.0, 0.0, 0.0, 1.0, 1.0
    st, lat, hd, k, i = project(R.s[s], R.x[s], R.y[s], R.psi[s], R.cpsi[s], R.spsi[s], R.kap[s], R.n_line[s], px, py,
                                R.hint[s, h])
    R.hint[s, h] = i
    z, zs, zl = surface(R.ps[s], R.pz[s], R.pg[s], R.pc[s], R.n_prof[s], st, lat)
    if zs == 0.0 and zl == 0.0:  # level there: the normal is up (the heading's cos and sin not needed)
        return z, 0.0, 0.0, 1.0, friction(R.fs[s], R.fl[s], R.fr[s], R.n_fric[s], st, lat)
    # the gradient of z in the world plane: along the line dz/ds over the stretch (1 - k l) of the offset
    # curve, across it dz/dl
    a, b = zs / (1.0 - k * lat), zl
    c, sn = math.cos(hd), math.sin(hd)
    gx, gy = a * c - b * sn, a * sn + b * c
    inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
    return z, -gx * inv, -gy * inv, inv, friction(R.fs[s], R.fl[s], R.fr[s], R.n_fric[s], st, lat)


@njit(error_model="numpy", forceinline=True)
def where(R, s, h, px, py):
    """(station, lateral offset, heading, curvature) of the point (px, py) on slot ``s``'s road (hint
    column ``h``); (px, py, 0, 0) on the flat road (station along x, offset along y)."""
    if R.on[s] == 0:
        return px, py, 0.0, 0.0
    st, lat, hd, k, i = project(R.s[s], R.x[s], R.y[s], R.psi[s], R.cpsi[s], R.spsi[s], R.kap[s], R.n_line[s], px, py,
                                R.hint[s, h])
    R.hint[s, h] = i
    return st, lat, hd, k


@njit(error_model="numpy", forceinline=True)
def point_of(R, s, h, st, lat):
    """(x, y, heading) of the point at station ``st``, lateral offset ``lat`` on slot ``s``'s road."""
    if R.on[s] == 0:
        return st, lat, 0.0
    px, py, hd, i = point(R.s[s], R.x[s], R.y[s], R.psi[s], R.cpsi[s], R.spsi[s], R.kap[s], R.n_line[s], st, lat,
                          R.hint[s, h])
    R.hint[s, h] = i
    return px, py, hd


# --- for Python (drawing, cones, metrics): the same functions over arrays of points ------------------
@njit(cache=True)
def headings_into(psi, cpsi, spsi):
    """cpsi[i], spsi[i] = cos(psi[i]), sin(psi[i]) (compiled: the same cos and sin the look-ups took of
    the headings each time before they were kept)."""
    for i in range(psi.shape[0]):
        cpsi[i], spsi[i] = math.cos(psi[i]), math.sin(psi[i])


#: the rows of a slot that :func:`set_slot` fills from a road's arrays (:class:`tankmj.sim.roads.RoadArrays`)
ROW_FIELDS = ("s", "x", "y", "psi", "kap", "ps", "pz", "pg", "pc", "fs", "fl", "fr")


def set_slot(R: Road, s: int, a) -> None:
    """Slot ``s`` of ``R`` on the road of ``a`` (a :class:`tankmj.sim.roads.RoadArrays`; ``R`` at least as
    wide): its rows (past the true sizes the last station, zeros elsewhere: never read), the headings'
    cosines and sines, the hints from the start; on."""
    R.n_line[s], R.n_prof[s], R.n_fric[s] = len(a.s), len(a.ps), len(a.fs)
    for f in ROW_FIELDS:
        row, v = getattr(R, f)[s], getattr(a, f)
        row[:len(v)] = v
        row[len(v):] = v[-1] if f in ("s", "ps", "fs") else 0.0
    headings_into(R.psi[s], R.cpsi[s], R.spsi[s])
    R.hint[s] = 0
    R.on[s] = 1


@njit(cache=True)
def points_into(s, x, y, psi, kap, st, lat, out):
    """out[j] = (x, y, heading) of station st[j], lateral offset lat[j]."""
    i = 0
    n = s.shape[0]
    cpsi, spsi = np.empty(n), np.empty(n)
    headings_into(psi, cpsi, spsi)
    for j in range(st.shape[0]):
        px, py, hd, i = point(s, x, y, psi, cpsi, spsi, kap, n, st[j], lat[j], i)
        out[j, 0], out[j, 1], out[j, 2] = px, py, hd


@njit(cache=True)
def project_into(s, x, y, psi, kap, px, py, out):
    """out[j] = (station, lateral offset, heading, curvature) of the point (px[j], py[j]) (each from the
    last one's interval: points in order along the road)."""
    i = 0
    n = s.shape[0]
    cpsi, spsi = np.empty(n), np.empty(n)
    headings_into(psi, cpsi, spsi)
    for j in range(px.shape[0]):
        st, lat, hd, k, i = project(s, x, y, psi, cpsi, spsi, kap, n, px[j], py[j], i)
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = st, lat, hd, k


@njit(cache=True)
def surface_into(ps, pz, pg, pc, st, lat, out):
    """out[j] = (z, dz/ds, dz/dl) at station st[j], lateral offset lat[j]."""
    q = ps.shape[0]
    for j in range(st.shape[0]):
        out[j, 0], out[j, 1], out[j, 2] = surface(ps, pz, pg, pc, q, st[j], lat[j])
