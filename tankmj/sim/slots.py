"""The slots a compiled loop steps: ``n`` simulations of one vehicle file's MJCF, each a built and reset
:class:`~tankmj.vehicle.model.Vehicle` with its own MjModel/MjData, and the loop's named structures over
them (:mod:`tankmj.sim.kernel.state`): the kernel's arrays, the controllers', the gathered state (current
once the slot loop has stepped a slot: before, a slot's state is its vehicle's MjData) and the slot
control. A slot takes a new run with :meth:`Slots.load` (the run's vehicle's rows copied in, the
liquid tables padded to the largest grid, the slosh mode records to the most a slot holds).

:meth:`Slots.advance` steps every active slot ``n`` steps with the inputs as they are (no controllers, no
records): for studies and tests that set the inputs themselves. :meth:`Slots.of` makes the one slot of a
vehicle on the vehicle's own arrays, so ``veh.fz``, ``veh.steer_cmd`` ... are the slot's.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import TankmjError
from ..vehicle import native as N
from ..vehicle import physics as P
from ..vehicle.model import table_arrays
from .kernel import control
from ..vehicle import road as RD
from .kernel.loop import slot_loop
from .kernel.state import Failure, Kernel, MuJoCo, new_gathered, new_records, new_slot_control
from .layout import Layout


class Slots:
    """``vehicles`` (built and reset, one parameter file and time step) as the slots of a compiled loop.

    ``n_modes``: the slosh mode records every slot holds (at least the most of ``vehicles``; a batch gives
    the most any of its runs needs). ``share``: the one vehicle's own arrays are the slot's (no copy)."""

    def __init__(self, vehicles, n_modes: int = 0, nthread: int = 0, share: bool = False):
        v0 = vehicles[0]
        for v in vehicles:
            _check(v, v0)
        self.nslot = n = len(vehicles)
        self.vehicles = list(vehicles)  # kept alive while their slots step them
        self.layout = Layout(v0)
        m0 = v0.model
        self.dt = float(m0.opt.timestep)
        nm = max([int(n_modes)] + [P.n_modes(v.params) for v in vehicles])
        if share:
            if n != 1 or nm != P.n_modes(v0.params):
                raise ValueError("a shared slot is one vehicle's, with its own mode records")
            params, inputs, state, tables = v0.params, v0.inputs, v0.state, v0.tables
        else:
            params = P.stacked([v.params for v in vehicles], nm)
            inputs = P.stacked([v.inputs for v in vehicles], nm)
            state = P.stacked([v.state for v in vehicles], nm)
            tables = _padded_tables([v.liquid for v in vehicles])
        mj = MuJoCo(addr=np.stack([N.addresses(v.model, v.data) for v in vehicles]), dims=N.dims(m0), fns=N.FUNCS,
                    bad=N.BAD)
        road = RD.new(n, tyres_max=P.TYRES_MAX)
        for s, v in enumerate(vehicles):
            _tyres_lmu(road, s, v.params)
        self.kernel = Kernel(index=v0.index, params=params, inputs=inputs, state=state, tables=tables, mj=mj, road=road)
        self.control = control.new(n, len(self.layout.wheel_names))
        self.gathered = new_gathered(n, m0.nq, m0.nv, m0.nbody, m0.nsite, m0.nsensordata)
        self.slot = new_slot_control(n)
        self.vehicle_mass = np.array([float(v.model.body_subtreemass[1]) for v in vehicles])
        # the threads that run the slot loop side by side (the compiled loop releases the GIL): one per
        # core, at most one per slot; this one and nthread - 1 more
        self.nthread = max(1, min(int(nthread) or (os.cpu_count() or 1), n))
        self._pool = ThreadPoolExecutor(self.nthread - 1, thread_name_prefix="tankmj-slot") if self.nthread > 1 else None
        self._next = np.zeros(1, dtype=np.int64)  # the loop's shared slot counter
        self._call = None

    @classmethod
    def of(cls, veh) -> "Slots":
        """The one slot of ``veh`` on its own arrays (see the module)."""
        return cls([veh], share=True)

    @property
    def n_modes(self) -> int:
        return P.n_modes(self.kernel.params)

    def records(self, nrec: int, wheel_poses: bool = False):
        """Empty :class:`~tankmj.sim.kernel.state.Records` of ``nrec`` records per slot (with the wheel
        bodies' poses: ``wheel_poses``) and the picks that fill them."""
        m0, lay = self.vehicles[0].model, self.layout
        picks = lay.picks_with_wheels if wheel_poses else lay.picks
        return new_records(nrec, self.nslot, m0.nq, m0.nv, m0.nsensordata, len(lay.wheel_names), picks,
                           self.n_modes), picks

    def load(self, s: int, veh) -> None:
        """Slot ``s`` takes the (built and reset) vehicle ``veh`` of a new run: its MjModel/MjData (the
        slot's addresses), its kernel rows and its liquid table; the slot is active, its controllers off."""
        _check(veh, self.vehicles[0])
        nm = self.n_modes
        if P.n_modes(veh.params) > nm:
            raise TankmjError("liquid_model", f"these slots hold {nm // 2} compartment(s) of slosh modes, the run "
                                              f"needs {P.n_modes(veh.params) // 2}: give the batch its runs' largest count")
        K = self.kernel
        self.vehicles[s] = veh
        K.mj.addr[s] = N.addresses(veh.model, veh.data)
        P.put(K.params, s, veh.params)
        P.put(K.state, s, veh.state)
        P.put(K.inputs, s, veh.inputs)
        self._set_table(s, veh.liquid)
        self.vehicle_mass[s] = float(veh.model.body_subtreemass[1])
        K.state.active[s], K.state.failed[s] = 1, 0
        K.road.on[s] = 0  # the flat road until the run sets its own (set_road)
        _tyres_lmu(K.road, s, veh.params)
        control.off(self.control, s)

    def set_road(self, s: int, arrays) -> None:
        """Slot ``s`` on the road of ``arrays`` (:class:`tankmj.sim.roads.RoadArrays`; None: the flat road);
        the padding grows when the road has more samples than the slots hold."""
        R = self.kernel.road
        if arrays is None:
            R.on[s] = 0
            return
        need = {"line": len(arrays.s), "prof": len(arrays.ps), "fric": len(arrays.fs)}
        have = {"line": R.s.shape[1], "prof": R.ps.shape[1], "fric": R.fs.shape[1]}
        if any(need[k] > have[k] for k in need):
            R = _grown(R, max(need["line"], have["line"]), max(need["prof"], have["prof"]), max(need["fric"], have["fric"]))
            self.kernel = self.kernel._replace(road=R)
        RD.set_slot(R, s, arrays)

    def set_driver(self, s: int, spec, every: int, speed_m_s: float) -> None:
        """Slot ``s``'s driver (a :class:`tankmj.sim.driving.DriverSpec`; None: none) and its speed controller
        (on when the spec has a target speed table or a coasting station: it then drives the speed hold,
        which this turns on at ``speed_m_s``), updating every ``every`` steps (the record rate). The
        reference point is the front axle's centre, the wheelbase the tractor's (front axle to the mean
        of the tractor's other axles)."""
        C = self.control
        if spec is None:
            C.driver.on[s] = C.speed.on[s] = 0
            return
        from .kernel.control.driver import MAX_DELAY

        veh, prm = self.vehicles[s], spec.params
        axles = veh.p.axles
        tractor = [a for a in axles if a.unit == "tractor"]
        D = _grown_rows(C.driver, ("path_s", "path_l"), len(spec.path_s))
        Sp = _grown_rows(C.speed, ("prof_s", "prof_v"), max(len(spec.speed_s), 1))
        if D is not C.driver or Sp is not C.speed:
            C = self.control = C._replace(driver=D, speed=Sp)
        D.ref_site[s] = veh.model.site(f"{self.layout.axle_names[0]}_center").id
        D.period[s] = every
        D.preview_s[s], D.preview_min_m[s] = prm["preview_s"], prm["preview_min_m"]
        D.wheelbase_m[s] = tractor[0].x_m - float(np.mean([a.x_m for a in tractor[1:]]))
        D.tau_i_s[s], D.lag_s[s] = prm["integral_s"], prm["lag_s"]
        D.max_steer[s], D.max_rate[s] = spec.steer_limit_rad, spec.rate_limit_rad_s
        n_delay = int(round(prm["delay_s"] / (every * self.dt)))
        if n_delay >= MAX_DELAY:
            raise TankmjError("driver.delay_s", f"must be below {MAX_DELAY * every * self.dt:g} s at this record rate")
        D.n_delay[s] = n_delay
        D.buf[s], D.k_buf[s], D.e_int[s], D.target[s], D.out[s], D.path_hint[s] = 0.0, 0, 0.0, 0.0, 0.0, 0
        m = len(spec.path_s)
        D.n_path[s] = max(m, 2)
        D.path_s[s, :m], D.path_l[s, :m] = spec.path_s, spec.path_l
        if m == 1:  # one point: a constant offset (two points a metre apart)
            D.path_s[s, 1], D.path_l[s, 1] = spec.path_s[0] + 1.0, spec.path_l[0]
        D.on[s] = 2
        C.sig[s] = 0.0
        h = C.speed_hold
        if spec.speed_s or np.isfinite(spec.coast_from_m):
            q = max(len(spec.speed_s), 1)
            Sp.n_prof[s] = q
            Sp.prof_s[s, :q] = spec.speed_s or (0.0,)
            Sp.prof_v[s, :q] = spec.speed_m_s or (speed_m_s,)
            Sp.coast_from[s] = spec.coast_from_m
            Sp.on[s] = 1
            h.on[s] = 1
        else:
            Sp.on[s] = 0

    def set_abs(self, s: int, on: bool, pushout_Pa: float) -> None:
        """Slot ``s``'s ABS (on: its vehicle file's modulators and ``[abs]`` parameters; a vehicle without
        them is refused), the brakes' push-out pressure ``pushout_Pa``."""
        A = self.control.antilock
        A.on[s] = 0
        if not on:
            return
        veh = self.vehicles[s]
        prm = veh.p.get("abs")
        names = {}
        mods = [veh.p.axles[k].abs_modulators[int(side)]
                for k, side in zip(self.layout.wheel_axle, self.layout.wheel_side)]  # side: 0 left, 1 right
        if prm is None or not any(mods):
            raise TankmjError("abs", f"the vehicle file {veh.p.name} has no ABS ([abs] and its axles' abs_modulators)")
        from ..vehicle.params import ABS_KEYS

        missing = [k for k in ABS_KEYS if k not in prm]
        if missing:
            raise TankmjError(f"abs.{missing[0]}", "is required in the vehicle file's [abs] for an ABS run")
        for w, m in enumerate(mods):
            A.mod_of[s, w] = names.setdefault(m, len(names)) if m else -1
            A.sensed[s, w] = int(veh.p.axles[self.layout.wheel_axle[w]].abs_sensed)
            A.r0[s, w] = float(veh.r0[self.layout.wheel_axle[w]])
        A.n_mod[s] = len(names)
        A.phase[s], A.p[s], A.omega_prev[s] = 0, 0.0, 0.0
        A.pushout[s] = pushout_Pa
        A.period[s] = max(1, int(round(prm["period_s"] / self.dt)))
        A.tau_build_s[s], A.tau_dump_s[s] = prm["tau_build_s"], prm["tau_dump_s"]
        A.slip_dump[s], A.slip_build[s] = prm["slip_dump"], prm["slip_build"]
        A.decel_hold[s], A.accel_rehold[s], A.v_min[s] = prm["decel_hold_m_s2"], prm["accel_rehold_m_s2"], prm["v_min_m_s"]
        A.on[s] = 1

    def set_rsc(self, s: int, spec) -> None:
        """Slot ``s``'s roll stability control (a :class:`tankmj.sim.driving.RscSpec`; None: none): the
        trailer's accelerometer, the wheel sides of the units it brakes, its parameters in SI."""
        R = self.control.rsc
        R.on[s] = 0
        if spec is None:
            return
        from .kernel.control.rsc import G

        veh, prm = self.vehicles[s], spec.params
        m = veh.model
        sensor = m.sensor("trailer_accel")
        R.accel_adr[s], R.accel_site[s] = int(m.sensor_adr[sensor.id]), int(m.sensor_objid[sensor.id])
        units = [veh.p.axles[k].unit for k in self.layout.wheel_axle]
        R.braked[s] = [int(u in spec.units) for u in units]
        R.period[s] = max(1, int(round(prm["period_s"] / self.dt)))
        R.tau_filter_s[s], R.tau_apply_s[s], R.tau_release_s[s] = prm["tau_filter_s"], prm["tau_apply_s"], prm["tau_release_s"]
        R.ay_on[s], R.ay_off[s], R.ay_full[s] = prm["ay_on_g"] * G, prm["ay_off_g"] * G, prm["ay_full_g"] * G
        R.p_max[s] = prm["p_max_kPa"] * 1e3
        R.ay[s], R.active[s], R.demand[s], R.p[s] = 0.0, 0, 0.0, 0.0
        R.on[s] = 1

    def deactivate(self, s: int) -> None:
        self.kernel.state.active[s] = 0

    def failure(self, s: int) -> str:
        """Why slot ``s``'s run failed (:class:`tankmj.sim.kernel.state.Failure`)."""
        return Failure(int(self.kernel.state.failed[s])).message or "diverged"

    def run(self, max_rec: int, max_steps: int, every: int, records, picks) -> int:
        """One call of the slot loop (:func:`tankmj.sim.kernel.loop.slot_loop`) into ``records``, on
        ``nthread`` threads; returns the most steps any slot took in it."""
        self._next[0] = 0
        args = self.arguments(max_rec, max_steps, every, records, picks)
        if self._call is None:
            from ..warmup import wait

            wait(slot_loop, args)  # a worker process compiling it for these types (tankmj.warmup): loaded, not compiled
            self._call = N.entry(slot_loop, args)
        others = [self._pool.submit(self._call, *args) for _ in range(self.nthread - 1)] if self._pool else []
        self._call(*args)
        for f in others:
            f.result()
        return int(self.slot.moved.max()) if self.nslot else 0

    def arguments(self, max_rec: int, max_steps: int, every: int, records, picks) -> tuple:
        """The slot loop's arguments for one call (:meth:`run`)."""
        return (int(self._next.ctypes.data), int(max_rec), int(max_steps), int(every), self.kernel, self.control,
                self.gathered, records, self.slot, picks)

    def close(self) -> None:
        """Stop the slot loop's threads (also when the slots are garbage-collected)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __del__(self):
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)

    def advance(self, n: int) -> bool:
        """``n`` steps of every active slot with the inputs as they are (no controllers, no records); False
        when one failed (``failure``; it is not stepped again)."""
        was = self.kernel.state.failed.copy()
        control.off(self.control)
        self.slot.own[:] = -int(n)
        self.run(0, int(n), 1, *self._no_records)
        return not ((self.kernel.state.failed != 0) & (was == 0)).any()

    @property
    def _no_records(self):
        r = self.__dict__.get("_norec")
        if r is None:
            r = self.__dict__["_norec"] = self.records(0)
        return r

    def _set_table(self, s, table):
        """Slot ``s``'s rows of the padded tables; the padding grows when ``table``'s grid is larger."""
        K = self.kernel
        T = K.tables
        if table is None:
            T.use[s] = 0
            return
        a = table_arrays(table)
        np_, nq_ = len(a[0]), len(a[1])
        if np_ > T.P.shape[1] or nq_ > T.Q.shape[1]:  # grow to the larger grid (rare: once per new grid)
            TP, TQ, TIP, TIQ, TC = _table_arrays(self.nslot, max(np_, T.P.shape[1]), max(nq_, T.Q.shape[1]))
            TP[:, :T.P.shape[1]], TQ[:, :T.Q.shape[1]] = T.P, T.Q
            TIP[:, :T.iP.shape[1]], TIQ[:, :T.iQ.shape[1]] = T.iP, T.iQ
            TC[:, :T.coef.shape[1], :T.coef.shape[2]] = T.coef
            T = P.Tables(P=TP, Q=TQ, iP=TIP, iQ=TIQ, coef=TC, n_p=T.n_p, n_q=T.n_q, use=T.use)
            self.kernel = K._replace(tables=T)
        T.P[s], T.Q[s], T.iP[s], T.iQ[s] = 0.0, 0.0, 1.0, 1.0
        T.P[s, :np_], T.Q[s, :nq_] = a[0], a[1]
        T.iP[s, :np_ - 1], T.iQ[s, :nq_ - 1] = a[2], a[3]
        T.coef[s, :np_ - 1, :nq_ - 1] = a[4]
        T.n_p[s], T.n_q[s], T.use[s] = np_, nq_, 1


def _check(v, v0):
    m, m0 = v.model, v0.model
    if (m.nq, m.nv, m.nbody) != (m0.nq, m0.nv, m0.nbody) or v.p.name != v0.p.name:
        raise TankmjError("vehicle", "a batch needs one vehicle parameter file for all its simulations")
    if m.opt.timestep != m0.opt.timestep:
        raise TankmjError("timestep_s", "a batch needs one time step for all its simulations")


def _tyres_lmu(road, s, params) -> None:
    """Slot ``s``'s tyres' own friction scaling factors LMUX, LMUY (from its vehicle's one-slot params):
    what the road's friction scale multiplies (:mod:`tankmj.vehicle.road`)."""
    from ..vehicle.magic_formula import C

    coef = params.tyre["coef"][0]
    road.lmu[s, 0], road.lmu[s, 1] = coef[C.LMUX], coef[C.LMUY]


def _grown(R, m: int, q: int, f: int):
    """``R`` with room for ``m`` line samples, ``q`` profile points, ``f`` friction zones per slot."""
    out = {}
    for k, v in zip(R._fields, R):
        size = {"s": m, "x": m, "y": m, "psi": m, "cpsi": m, "spsi": m, "kap": m, "ps": q, "pz": q, "pg": q, "pc": q, "fs": f, "fl": f,
                "fr": f}.get(k)
        if size is None:
            out[k] = v
            continue
        w = np.zeros((v.shape[0], size), v.dtype)
        w[:, :v.shape[1]] = v
        w[:, v.shape[1]:] = v[:, -1:] if k in ("s", "ps", "fs") else 0.0
        out[k] = w
    return type(R)(**out)


def _grown_rows(nt, fields, m: int):
    """The NamedTuple ``nt`` with its ``fields`` ((n, k) arrays) at least ``m`` columns wide (the new
    columns the last one's values); ``nt`` itself when they are."""
    if all(getattr(nt, f).shape[1] >= m for f in fields):
        return nt
    out = {}
    for f in fields:
        v = getattr(nt, f)
        w = np.empty((v.shape[0], m), v.dtype)
        w[:, :v.shape[1]] = v
        w[:, v.shape[1]:] = v[:, -1:]
        out[f] = w
    return nt._replace(**out)


def _table_arrays(n: int, mp: int, mq: int):
    """Empty padded table arrays for ``n`` slots, grids up to mp x mq: P, Q, 1/dP, 1/dQ, coefficients."""
    return (np.zeros((n, mp)), np.zeros((n, mq)), np.ones((n, mp - 1)), np.ones((n, mq - 1)),
            np.zeros((n, mp - 1, mq - 1, 16, 10)))


def _padded_tables(tabs) -> P.Tables:
    """The slots' liquid tables padded to the largest grid (None: solid cargo)."""
    n = len(tabs)
    arrs = [table_arrays(t) if t is not None else None for t in tabs]
    nP = np.array([len(a[0]) if a is not None else 2 for a in arrs], dtype=np.int64)
    nQ = np.array([len(a[1]) if a is not None else 2 for a in arrs], dtype=np.int64)
    TP, TQ, TIP, TIQ, TC = _table_arrays(n, int(nP.max()), int(nQ.max()))
    for s, a in enumerate(arrs):
        if a is None:
            continue
        TP[s, :nP[s]], TQ[s, :nQ[s]] = a[0], a[1]
        TIP[s, :nP[s] - 1], TIQ[s, :nQ[s] - 1] = a[2], a[3]
        TC[s, :nP[s] - 1, :nQ[s] - 1] = a[4]
    use = np.array([a is not None for a in arrs], dtype=np.int8)
    return P.Tables(P=TP, Q=TQ, iP=TIP, iQ=TIQ, coef=TC, n_p=nP, n_q=nQ, use=use)
