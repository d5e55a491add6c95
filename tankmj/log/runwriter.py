"""What a simulation run writes to its log: :class:`RunWriter` (created by :func:`tankmj.sim.runner.run_one`).

Channels and rates (simulated time; the 100 Hz records are thinned so that no topic exceeds 50 Hz,
below the viewers' 60 Hz performance alert):

=================  =======  ==========================================================================
topic              rate     content
=================  =======  ==========================================================================
/vehicle           50 Hz    the run's vehicle fields (``VEHICLE_FIELDS``) and ``t_s`` (simulated time)
/wheels            50 Hz    ``fz_<wheel>_kN``, ``dlf_<wheel>`` per wheel side
/tyres             50 Hz    ``kappa_``, ``alpha_<wheel>_deg``, ``fx_``, ``fy_<wheel>_kN``
/liquid            50 Hz    the liquid fields (``LIQUID_FIELDS``; with the dynamic liquid in compartments
                           also each compartment's modes, ``tankmj.sim.derive.slosh_fields``: slosh_x_c1 ...)
/tf                50 Hz    world -> tractor, trailer, tank, every wheel body; tank -> liquid_cg
/scene/static      2 Hz     tank mesh, tractor and trailer bodies, road grid, a road's lanes and cones (re-sent)
/scene/wheels      10 Hz    every wheel (spin marks: spin, steer show), coloured by load, lateral force arrow
/scene             5 Hz     the liquid: free surface (a cut of the drawn tank mesh) and the liquid cg
=================  =======  ==========================================================================

Every SceneUpdate topic re-sends all of its entities in each message, so the latest message of each
topic at any time (what a viewer shows after a seek) holds the whole scene. The record at the end of
the run (e.g. a lift-off) is always logged.

Cost: the records are written a chunk (1 s) at a time, every message of the chunk encoded in bulk
(:mod:`tankmj.log.wire`: the four plot topics' rows by one compiled loop, /tf in protobuf's wire format,
the static scene re-stamped from bytes serialized once, /scene/wheels from each wheel's fixed bytes by one
compiled loop), the free surface cut by :class:`~tankmj.log.surface.PlaneCut` (~25 us a message), and the
chunk handed to the MCAP writer at once (:mod:`tankmj.log.mcapfile`). Per 14 s case-4 run (best of 20
replays, ms): writing the chunks 22 (zstd level 1 ~14 and the CRC ~2 of the 7.6 MB of messages), the
free surface 7, the plot rows 6.5, /scene/wheels 2.9, stacking the columns 2.4, /scene/static 1.5, /tf
1.4; the writer's start (the tank mesh, the static scene) ~15 ms once (docs/vehicle.md "Speed" has the
figures over time).
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..metrics import dlf
from ..vehicle.physics import D_ALPHA, D_FX, D_FY, D_FZ, D_KAPPA
from . import scene, schemas
from .messages import _entity_value
from .surface import PlaneCut

__all__ = ["RunWriter", "LOG_EVERY", "STATIC_EVERY", "WHEELS_EVERY", "SURFACE_EVERY", "LOG_CHUNK"]

LOG_EVERY = 2  # plot channels and /tf: every 2nd 100 Hz record (50 Hz)
STATIC_EVERY = 50  # /scene/static at 2 Hz
WHEELS_EVERY = 10  # /scene/wheels at 10 Hz
SURFACE_EVERY = 20  # /scene (free surface: a cut of the tank mesh) at 5 Hz
LOG_CHUNK = 100  # records derived and written at a time (1 s of simulation)
SWITCH_INTERVAL_S = 2e-4  # the interpreter's switch interval while a run's writer thread works (see on_record)


class RunWriter:
    """Writes a run's records to its :class:`~tankmj.log.RunLog` a chunk at a time.

    A chunk is the run's derived columns over some records (:class:`tankmj.sim.derive.Columns`: ``t``,
    ``vehicle`` and ``liquid`` by field name, ``diag`` the per-wheel records (rows
    :data:`tankmj.vehicle.physics.D_FZ` ...), ``surface_force``, the bodies' and wheels' poses), in order,
    each starting where the last ended. :meth:`submit` hands a chunk to the writer thread while the run
    steps on (one chunk in flight at a time, written in order, so the log is the same bytes as
    :meth:`write` writes inline); an error on the thread is raised by the next ``submit``, ``drain`` or
    ``close``. A chunk's messages are encoded in bulk (:mod:`tankmj.log.wire`: the plot rows of the four
    plot topics together, /tf in protobuf's wire format) and written in log-time order
    (:meth:`RunLog.write_batch`). ``liquid``: the run carries liquid (else no free surface is drawn);
    ``fields``: the /vehicle and /liquid field names; ``road``: the run's road
    (:class:`tankmj.log.scene.RoadDrawing`: its lane edges, reference line and cones, drawn in the static
    scene; None: none)."""

    def __init__(self, log, liquid: bool, table, tank, lay, veh, fields, road=None):
        self.log, self.liquid, self.table, self.lay = log, bool(liquid), table, lay
        self.vehicle_fields, self.liquid_fields = fields
        self.done = 0  # records written
        self._pending = None  # the chunk in flight (a Future)
        self._pool = None
        names = lay.wheel_names
        self.rows = log.rows_batch([
            ("/vehicle", ["t_s", *self.vehicle_fields]),
            ("/wheels", [f"fz_{n}_kN" for n in names] + [f"dlf_{n}" for n in names]),
            ("/liquid", list(self.liquid_fields)),
            ("/tyres", [f"kappa_{n}" for n in names] + [f"alpha_{n}_deg" for n in names]
             + [f"fx_{n}_kN" for n in names] + [f"fy_{n}_kN" for n in names])])
        self.wheel_shapes = scene.wheel_shapes(veh, lay)
        self.wheel_scene = scene.WheelScene(self.wheel_shapes)
        frames = [("world", "tractor"), ("world", "trailer"), ("world", "tank"), ("tank", "liquid_cg")]
        self.frames = log.frames_batch(frames + [("world", f) for f, *_ in self.wheel_shapes])
        # the static scene, built once and re-stamped (the road patch moves with the vehicle)
        mesh = tank.mesh(n_around=40, n_along=60)
        drawn = scene.vehicle_bodies(veh, mesh) + (scene.road_entities(road) if road is not None else [])
        static = schemas.scene_update([_entity_value(e, 0, f"static[{i}]") for i, e in enumerate(drawn)])
        self.static = schemas.StampedScene(static)
        self.road = schemas.scene_update([_entity_value(scene.road_grid(0.0, 0.0), 0, "road")]).entities[0]
        # the free surface: a cut of the drawn tank mesh (it meets the shell where the viewer draws it)
        self.cut = PlaneCut(mesh)
        self.liquid_scene = scene.LiquidScene(float(min(mesh.extents[1:])) * 0.2)
        log.write_batch([self._static(0.0, 0.0, 0.0),
                         self._liquid(0.0, np.array([0.0, 0.0, -1.0]) if self.liquid else None)])

    def _static(self, t, x, y):
        line = self.road.lines[0]
        del line.points[:]
        line.MergeFromString(schemas.points_bytes(5, scene.road_points(x, y)))
        t_ns = self.log.origin_ns + round(t * 1e9)
        return (self.log.scene_channel("/scene/static"), t_ns,
                self.static.bytes(t_ns, [schemas.entity_bytes(self.road, t_ns)]))

    def _liquid(self, t, f):
        """The /scene message at ``t`` for body force ``f`` (None: no liquid), or None when the surface is
        not finite (the message is dropped, as :meth:`RunLog.scene` drops one)."""
        surf = self._surface(f) if f is not None else None
        if surf is not None and not np.isfinite(surf).all():
            self.log.drop("/scene", "the free surface")
            return None
        t_ns = self.log.origin_ns + round(t * 1e9)
        return (self.log.scene_channel("/scene"), t_ns, self.liquid_scene.bytes(t_ns, surf))

    def submit(self, chunk):
        """Write ``chunk`` on the writer thread (after the chunk in flight)."""
        self.drain()
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="tankmj-log")
            # the run's thread, back from a compiled call, waits for the GIL while the writer holds it:
            # up to the interpreter's switch interval (5 ms) each time; 0.2 ms while the writer runs
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL_S))
        self._pending = self._pool.submit(self.write, chunk)

    def drain(self):
        """Wait for the chunk in flight (its error, if any, is raised here)."""
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def close(self, raise_errors: bool = True):
        """The writer thread's last chunk waited for and the thread stopped; its error raised only with
        ``raise_errors`` (not while another error is on its way out)."""
        try:
            if raise_errors:
                self.drain()
            elif self._pending is not None:
                self._pending.exception()
                self._pending = None
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None
                sys.setswitchinterval(self._switch)

    def write(self, c):
        """Write the chunk ``c`` now, on this thread."""
        n = len(c.t)
        if not n:
            return
        k0 = self.done
        k = k0 + n
        idx = np.arange(k0, k)
        keep = (idx % LOG_EVERY == LOG_EVERY - 1) | (idx == k - 1)
        t = c.t
        diag = c.diag
        fz = diag[:, D_FZ]
        d = dlf(fz)
        V = np.column_stack([t] + [c.vehicle[f] for f in self.vehicle_fields])
        L = np.column_stack([c.liquid[f] for f in self.liquid_fields])
        W = np.column_stack([fz / 1e3, d])
        T = np.column_stack([diag[:, D_KAPPA], np.degrees(diag[:, D_ALPHA]), diag[:, D_FX] / 1e3, diag[:, D_FY] / 1e3])
        xp, xq = c.body_pos, c.body_quat
        wp, wq = c.wheel_pos, c.wheel_quat
        cg = np.column_stack([c.liquid["cg_x_m"], c.liquid["cg_y_m"], c.liquid["cg_z_m"]])
        one = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        b = [c.bodies.index(name) for name in ("tractor", "trailer", "liquid")]  # the frames' order below
        F = np.column_stack([xp[:, b[0]], xq[:, b[0]], xp[:, b[1]], xq[:, b[1]], xp[:, b[2]], xq[:, b[2]], cg, one,
                             np.concatenate([wp, wq], axis=2).reshape(n, -1)])
        items = self.rows(t[keep], [V[keep], W[keep], L[keep], T[keep]])
        items += self.frames(t[keep], F[keep])
        wheels = self.log.scene_channel("/scene/wheels")
        jw = np.flatnonzero((idx % WHEELS_EVERY == WHEELS_EVERY - 1) | (idx == k - 1))
        tw = [self.log.origin_ns + round(x * 1e9) for x in t[jw].tolist()]
        items += zip([wheels] * len(jw), tw, self.wheel_scene.bytes_many(tw, d[jw], fz[jw], diag[jw, D_FY]))
        for j in np.flatnonzero((idx % SURFACE_EVERY == SURFACE_EVERY - 1) | (idx == k - 1)).tolist():
            item = self._liquid(float(t[j]), c.surface_force[j] if self.liquid else None)
            if item is not None:
                items.append(item)
        for j in np.flatnonzero(idx % STATIC_EVERY == STATIC_EVERY - 1).tolist():
            items.append(self._static(float(t[j]), float(xp[j, 1, 0]), float(xp[j, 1, 1])))
        self.log.write_batch(items)
        self.done = k

    def _surface(self, f):
        """The free surface polygon (tank frame) for body force ``f``: the plane normal to it at the
        table's level, cut by the tank's wall (:class:`~tankmj.log.surface.PlaneCut`); None when there is
        none to draw."""
        if not f[2] < 0:
            return None
        n, z0 = self.table.free_surface(*f)
        return self.cut.cut(n, z0)
