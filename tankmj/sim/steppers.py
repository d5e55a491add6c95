"""The steppers the stepping loops (:func:`tankmj.sim.engine.simulate`, :func:`tankmj.sim.batch.run_slots`)
drive: ``nsim`` simulations of one MJCF, each a built and reset :class:`~tankmj.vehicle.model.Vehicle` with
its own MjModel/MjData, stepped in compiled code (:mod:`tankmj.vehicle.native`: the force kernel and
MuJoCo's step, many steps per call, in parallel over the simulations), their state seen as ``(nsim, ...)``
arrays between the calls.

- :class:`Stepper`: a fixed set of simulations (one run: the vehicle's own MjData and records);
- :class:`SlotStepper`: a batch whose slots each take the next queued run when theirs ends.

The inputs of every step come from per-simulation rows (``set_schedule``): column 0 is "no input" (the
settling), column ``c`` the run's step ``c - 1``; :meth:`Stepper.advance` runs ``n`` steps with simulation
``s`` reading columns ``col0[s] .. col0[s] + n - 1``.
"""

from __future__ import annotations

import os

# the parallel stepping is numba's (OpenMP); between calls the main thread records in Python while the
# worker threads wait: passive waiting gives the main thread the core (set before OpenMP starts)
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import numba  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import TankmjError  # noqa: E402
from ..vehicle import native as N  # noqa: E402
from ..vehicle import physics as P  # noqa: E402
from ..vehicle.model import n_modes, table_arrays, with_modes  # noqa: E402
from .engine import Layout  # noqa: E402


class Stepper:
    """``nsim`` vehicles (built and reset by the caller, all from one parameter file), stepped natively.

    A batch (not ``own``) concatenates the kernel's per-simulation records: the vehicles' slosh mode records
    (a pair per compartment with the dynamic liquid, physics.params_dtype) are padded to the most any of them
    has, or to ``min_modes`` (the most a slot will need, :class:`SlotStepper`)."""

    def __init__(self, vehicles, nthread: int = 0, own: bool | None = None, min_modes: int = 0):
        v0 = vehicles[0]
        m0 = v0.model
        self.nsim = n = len(vehicles)
        for v in vehicles:
            self._check(v, m0, v0)
        self.vehicles = list(vehicles)
        self.layout = Layout(v0)
        self.nq, self.nv, self.nsens, self.nbody = m0.nq, m0.nv, m0.nsensordata, m0.nbody
        self.index = v0.index
        self.dims = N.dims(m0)
        self.addr = np.stack([N.addresses(v.model, v.data) for v in vehicles])
        self._own = (n == 1) if own is None else bool(own)
        if self._own:  # one run: the vehicle's own records and MjData (views)
            d = v0.data
            self.params, self.inputs, self.state, self.tables = v0.params, v0.inputs, v0.state, v0.tables
            self.qpos, self.qvel = d.qpos[None], d.qvel[None]
            self.xpos, self.xquat = d.xpos[None], d.xquat[None]
            self.site_xpos, self.site_xmat = d.site_xpos[None], d.site_xmat[None]
            self.subtree_com, self.sensordata = d.subtree_com[None], d.sensordata[None]
            self._gather = None
            steps = N.steps_serial
        else:
            nm = max([int(min_modes)] + [n_modes(v.params) for v in vehicles])
            self.params = np.concatenate([with_modes(v.params, nm) for v in vehicles])
            self.inputs = np.zeros(n, v0.inputs.dtype)
            self.state = np.concatenate([with_modes(v.state, nm) for v in vehicles])
            self.tables = _padded_tables([v.liquid for v in vehicles])
            ns, nb = m0.nsite, m0.nbody
            self.qpos, self.qvel = np.zeros((n, m0.nq)), np.zeros((n, m0.nv))
            self.xpos, self.xquat = np.zeros((n, nb, 3)), np.zeros((n, nb, 4))
            self.site_xpos, self.site_xmat = np.zeros((n, ns, 3)), np.zeros((n, ns, 9))
            self.subtree_com, self.sensordata = np.zeros((n, nb, 3)), np.zeros((n, m0.nsensordata))
            self._gather = N.entry(N.gather, self._gather_args())
            self._gather(*self._gather_args())
            steps = N.steps_parallel if n > 1 else N.steps_serial
            if nthread:
                numba.set_num_threads(max(1, min(int(nthread), numba.config.NUMBA_NUM_THREADS)))
        self.vehicle_mass = np.array([float(v.model.body_subtreemass[1]) for v in vehicles])
        self.steer = np.zeros((n, 1))
        self.brake = np.zeros((n, 1))
        self.col0 = np.zeros(n, dtype=np.int64)
        self.taken = np.zeros(n, dtype=np.int64)
        self.start = np.zeros(n, dtype=np.int64)  # the global step at which each simulation's run began
        self.fail_step = np.full(n, -1, dtype=np.int64)  # the global step of a failure
        self._steps = steps
        self._call = None
        self.steps = 0
        self.dt = float(m0.opt.timestep)

    @staticmethod
    def _check(v, m0, v0):
        if (v.model.nq, v.model.nv, v.model.nbody) != (m0.nq, m0.nv, m0.nbody) or v.p.name != v0.p.name:
            raise TankmjError("vehicle", "a batch needs one vehicle parameter file for all its simulations")
        if v.model.opt.timestep != m0.opt.timestep:
            raise TankmjError("timestep_s", "a batch needs one time step for all its simulations")

    def _gather_args(self):
        return (self.addr, self.dims, self.state["active"], self.qpos, self.qvel, self.xpos, self.xquat,
                self.site_xpos, self.site_xmat, self.subtree_com, self.sensordata)

    def set_schedule(self, steer, brake):
        """The inputs per simulation and step: (nsim, ncol) rows, column 0 = no input (see the module)."""
        self.steer = np.ascontiguousarray(steer, dtype=float)
        self.brake = np.ascontiguousarray(brake, dtype=float)
        self._call = None

    def advance(self, n: int, col0=None) -> bool:
        """``n`` steps of every active simulation (simulation ``s`` reading input columns ``col0[s]``...);
        ``taken[s]``: the steps it took. False when one failed (``failed``; it is no longer stepped)."""
        if col0 is not None:
            self.col0[:] = col0
        if self._call is None:
            tab = self.vehicles[0].tables if self._own else self.tables  # (a vehicle rebinds its own on a new liquid)
            self._rest = (self.index, self.params, self.inputs, self.state, tab, self.addr, self.dims, N.FUNCS,
                          N._BAD, self.steer, self.brake, self.col0, self.taken)
            if self._steps is N.steps_parallel:  # it gathers the state itself, in its parallel loop
                self._rest += self._gather_args()[3:]
            self._call = N.entry(self._steps, (int(n), *self._rest))
        nf = self._call(int(n), *self._rest)
        self.steps += int(n)
        if self._gather is not None and self._steps is not N.steps_parallel:
            self._gather(*self._gather_args())
        if nf:
            new = (self.state["failed"] != 0) & (self.fail_step < 0)
            for s in np.flatnonzero(new):
                self.fail_step[s] = self.steps - int(n) + int(self.taken[s])
            return False
        return True

    @property
    def failed(self) -> np.ndarray:
        return self.state["failed"] != 0

    @property
    def active(self) -> np.ndarray:
        return self.state["active"]

    def deactivate(self, s):
        self.state["active"][s] = 0

    def time(self, s):
        return (self.steps - int(self.start[s])) * self.dt

    def failure(self, s) -> str:
        code = int(self.state["failed"][s])
        t = (int(self.fail_step[s]) - int(self.start[s])) * self.dt if self.fail_step[s] >= 0 else self.time(s)
        return f"{N.FAILURES.get(code, 'diverged')} at t = {t:.3f} s"


def _table_arrays(n: int, mp: int, mq: int):
    """Empty padded table arrays for ``n`` simulations, grids up to mp x mq: P, Q, 1/dP, 1/dQ, coefficients."""
    return (np.zeros((n, mp)), np.zeros((n, mq)), np.ones((n, mp - 1)), np.ones((n, mq - 1)),
            np.zeros((n, mp - 1, mq - 1, 16, 10)))


def _padded_tables(tabs) -> P.Tables:
    """The simulations' liquid tables padded to the largest grid (None: solid cargo)."""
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


class SlotStepper(Stepper):
    """A :class:`Stepper` (of at least two slots) whose slots each run their own simulation from their own
    start: a slot is loaded with a new run (:meth:`load`) when its previous one has ended."""

    def __init__(self, vehicles, nthread: int = 0, min_modes: int = 0):
        super().__init__(vehicles, nthread, own=False, min_modes=min_modes)  # the slots' own records and tables, whatever their number

    def load(self, s: int, veh, table):
        """Slot ``s`` takes the (built and reset) vehicle ``veh`` of a new run: its MjModel/MjData (the
        slot's addresses), the kernel's records and the liquid table's rows."""
        self._check(veh, self.vehicles[0].model, self.vehicles[0])
        nm = n_modes(self.params)
        if n_modes(veh.params) > nm:
            raise TankmjError("liquid_model", f"this batch's slots hold {nm // 2} compartment(s) of slosh modes, the run "
                                              f"needs {n_modes(veh.params) // 2}: give the batch its runs' largest count")
        self.vehicles[s] = veh  # kept alive while the slot steps it
        self.addr[s] = N.addresses(veh.model, veh.data)
        self.params[s] = with_modes(veh.params, nm)[0]
        self.state[s] = with_modes(veh.state, nm)[0]
        self.inputs[s] = 0
        self.vehicle_mass[s] = float(veh.model.body_subtreemass[1])
        self._set_table(s, table)
        self.start[s] = self.steps
        self.fail_step[s] = -1
        self.state["active"][s] = 1
        self.state["failed"][s] = 0
        self._gather(*self._gather_args())

    def _set_table(self, s, table):
        """Slot ``s``'s rows of the padded tables; the padding grows when ``table``'s grid is larger."""
        T = self.tables
        if table is None:
            T.use[s] = 0
            return
        a = table_arrays(table)
        np_, nq_ = len(a[0]), len(a[1])
        if np_ > T.P.shape[1] or nq_ > T.Q.shape[1]:  # grow to the larger grid (rare: once per new grid)
            TP, TQ, TIP, TIQ, TC = _table_arrays(self.nsim, max(np_, T.P.shape[1]), max(nq_, T.Q.shape[1]))
            TP[:, :T.P.shape[1]], TQ[:, :T.Q.shape[1]] = T.P, T.Q
            TIP[:, :T.iP.shape[1]], TIQ[:, :T.iQ.shape[1]] = T.iP, T.iQ
            TC[:, :T.coef.shape[1], :T.coef.shape[2]] = T.coef
            T = self.tables = P.Tables(P=TP, Q=TQ, iP=TIP, iQ=TIQ, coef=TC, n_p=T.n_p, n_q=T.n_q, use=T.use)
            self._call = None  # the bound arguments hold the old arrays
        T.P[s], T.Q[s], T.iP[s], T.iQ[s] = 0.0, 0.0, 1.0, 1.0
        T.P[s, :np_], T.Q[s, :nq_] = a[0], a[1]
        T.iP[s, :np_ - 1], T.iQ[s, :nq_ - 1] = a[2], a[3]
        T.coef[s, :np_ - 1, :nq_ - 1] = a[4]
        T.n_p[s], T.n_q[s], T.use[s] = np_, nq_, 1
