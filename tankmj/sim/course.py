"""Cones on a road and the cones a run hit (``cones_hit``): the units' footprints against the cones' bases.

A cone is a base circle of radius :data:`CONE_BASE_RADIUS_M` at its (station, lateral offset) on the road
(:attr:`tankmj.sim.roads.Road.cones`); a course puts each cone's centre that far outside its lane's limit,
so that the limit is tangential to the base (ISO 3888-2:2011 section 4.2). A unit's footprint is a
rectangle in the ground plane about its body frame, as the log's scene draws it (tankmj.log.scene): the
tractor from its rearmost axle less the rear overhang to its front axle plus the front overhang, the
semitrailer over its ``length_m`` from 1 m ahead of the kingpin (the vehicle file's statement), each its
file's ``width_m`` wide. A cone is hit when a footprint comes within its base radius at any record (100 Hz:
at 60 km/h 0.17 m apart, the footprint's sweep between records is not interpolated)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .kernel.state import B_TRACTOR, B_TRAILER

#: ASSUMED: the base radius of a 500 mm road cone (ISO 3888-2 asks for cones at least 500 mm high)
CONE_BASE_RADIUS_M = 0.15
#: the semitrailer's front ahead of its kingpin (the thesis vehicle file: "kingpin 1 m behind its front")
TRAILER_FRONT_M = 1.0


class Footprint(NamedTuple):
    """A unit's rectangle in its body frame: x from ``x_rear`` to ``x_front``, y within +-``half_width``."""

    x_rear: float
    x_front: float
    half_width: float


def footprints(p) -> tuple[Footprint, Footprint]:
    """(tractor, semitrailer) footprints of a vehicle file ``p`` (tankmj.vehicle.params)."""
    from ..log.scene import FRONT_OVERHANG, REAR_OVERHANG

    xs = [a.x_m for a in p.axles if a.unit == "tractor"]
    tractor = Footprint(min(xs) - REAR_OVERHANG, max(xs) + FRONT_OVERHANG, 0.5 * float(p["tractor"]["width_m"]))
    s = p["semitrailer"]
    trailer = Footprint(TRAILER_FRONT_M - float(s["length_m"]), TRAILER_FRONT_M, 0.5 * float(s["width_m"]))
    return tractor, trailer


def cones_hit(cones_xy: np.ndarray, body_pos: np.ndarray, body_quat: np.ndarray, prints) -> np.ndarray:
    """Which cones (``cones_xy`` (k, 2) world positions) any footprint touched: (k,) bool. ``body_pos``
    (n, u, 3) and ``body_quat`` (n, u, 4) (w, x, y, z) the units' frames per record, ``prints`` their
    footprints; each frame's heading in the ground plane (its x axis' horizontal part)."""
    hit = np.zeros(len(cones_xy), bool)
    if not len(cones_xy):
        return hit
    for u, fp in enumerate(prints):
        q = body_quat[:, u]
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        hx, hy = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z)
        n = np.hypot(hx, hy)
        hx, hy = hx / n, hy / n
        d = cones_xy[None, :, :] - body_pos[:, u, None, :2]  # (n, k, 2)
        lx = d[..., 0] * hx[:, None] + d[..., 1] * hy[:, None]
        ly = -d[..., 0] * hy[:, None] + d[..., 1] * hx[:, None]
        ex = np.maximum(np.maximum(fp.x_rear - lx, lx - fp.x_front), 0.0)
        ey = np.maximum(np.abs(ly) - fp.half_width, 0.0)
        hit |= (np.hypot(ex, ey) <= CONE_BASE_RADIUS_M).any(axis=0)
    return hit


def course_metrics(built, cols) -> dict:
    """``cones_hit`` (how many of the road's cones a footprint touched) and ``first_cone_hit_t_s`` of a run
    on a road with cones (``built``: the run's :class:`tankmj.sim.build.Built`; ``cols`` its columns)."""
    road = built.scn.road
    if road is None or not road.cones:
        return {}
    st, lat = np.array(road.cones).T
    xy = road.points(st, lat)[:, :2]
    prints = footprints(built.vehicle.p)
    units = [B_TRACTOR, B_TRAILER]  # the footprints' order
    pos, quat = cols.body_pos[:, units], cols.body_quat[:, units]
    hit = cones_hit(xy, pos, quat, prints)
    first = None
    if hit.any():  # the first record at which any cone is touched
        for k in range(len(cols.t)):
            if cones_hit(xy, pos[k:k + 1], quat[k:k + 1], prints).any():
                first = float(cols.t[k])
                break
    return {"cones_hit": int(hit.sum()), "first_cone_hit_t_s": first}
