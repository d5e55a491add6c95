"""Steps in compiled code: the force kernel (:mod:`tankmj.vehicle.physics`) and MuJoCo's own ``mj_step2`` /
``mj_step1``, called through their C entry points in ``libmujoco`` (the library the ``mujoco`` package
loads), for many steps and many simulations per call, with no Python between the steps.

A Python loop around one step costs ~3 us per step in calls and checks, and a ``mujoco.batch.Batch`` step
copies its output fields out after every call (the batch engine used it up to vehicle v2); here a call runs ``n`` steps of every active
simulation (in parallel over the simulations, numba ``prange``), each on its own ``MjModel``/``MjData``.
What a step does is :meth:`tankmj.vehicle.model.Vehicle.advance`'s, in the same order: the forces from the
current kinematics (False: the state is not finite, the simulation is marked failed and stops), then
``mj_step2`` (integrate) and ``mj_step1`` (position and velocity stages at the new state); after the step,
a rise of MuJoCo's divergence counters (``mjWARN_BADQACC``/``BADQPOS``/``BADQVEL``: MuJoCo resets a
diverged state and carries on with finite numbers) marks it failed too.

Each simulation is described by a row of :data:`ADDR` addresses (its ``MjModel``, ``MjData``, the data
and model arrays the kernel reads and writes, its warning counters), read from the live objects by
:func:`addresses`; the arrays are views made from those addresses inside the compiled loop. The objects
must outlive the call (the caller keeps the vehicles). The steps' inputs come from per-simulation rows
``steer``/``brake`` at column ``col0[s] + j`` for step ``j`` (clamped to the row; column 0 is "no input").

A MuJoCo *error* (not a warning: e.g. its stack exhausted) inside a compiled step cannot be turned into a
Python exception and ends the process; MuJoCo raises those only for a model or memory it cannot handle,
which ``Vehicle`` construction and a first Python step would already have shown.
"""

from __future__ import annotations

import ctypes
import os

import mujoco
import numpy as np
from llvmlite import ir
from numba import carray, njit, prange, types
from numba.extending import intrinsic

from . import physics as P

#: the columns of a simulation's address row
ADDR = ("model", "data", "warning", "site_xpos", "site_xmat", "cvel", "subtree_com", "qpos", "qvel", "sensordata",
        "xfrc", "qfrc", "body_ipos", "body_inertia", "body_iquat", "xpos", "xquat")
A_MODEL, A_DATA, A_WARN = 0, 1, 2
N_WARNING = int(mujoco.mjtWarning.mjNWARNING)
#: the sizes a simulation's arrays need: nsite, nbody, nq, nv, nsensordata
DIMS = ("nsite", "nbody", "nq", "nv", "nsensordata")
_BAD = np.array([int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADQPOS),
                 int(mujoco.mjtWarning.mjWARN_BADQVEL)], dtype=np.int64)


def _library():
    path = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    if not os.path.exists(path):  # another platform's name: the one the package ships
        import glob

        here = os.path.dirname(mujoco.__file__)
        found = sorted(f for pat in ("*mujoco*.so*", "*mujoco*.dylib", "mujoco*.dll")
                       for f in glob.glob(os.path.join(here, pat)))
        found = [f for f in found if "cpython" not in f]
        if not found:
            raise ImportError("libmujoco not found in the mujoco package")
        path = found[0]
    return ctypes.CDLL(path)  # the same library the bindings loaded (one copy per process)


_LIB = _library()
#: the C entry points of mj_step1, mj_step2 (addresses: arguments of the compiled loop, so it caches)
FUNCS = np.array([ctypes.cast(_LIB.mj_step1, ctypes.c_void_p).value,
                  ctypes.cast(_LIB.mj_step2, ctypes.c_void_p).value], dtype=np.int64)


def _pointer_cast(nbtype):
    """An intrinsic: the address (an integer) as a pointer to ``nbtype`` (for numba's ``carray``)."""
    ptr = types.CPointer(nbtype)

    @intrinsic
    def cast(typingctx, addr):
        if not isinstance(addr, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(ptr))

        return ptr(addr), codegen

    return cast


_f64_ptr = _pointer_cast(types.float64)
_i32_ptr = _pointer_cast(types.int32)


@intrinsic
def _call_md(typingctx, fn, m, d):
    """fn(m, d) for a C function ``void fn(const mjModel*, mjData*)`` at address ``fn``."""
    if not all(isinstance(a, types.Integer) for a in (fn, m, d)):
        return None
    sig = types.void(fn, m, d)

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [vp, vp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp)])
        return context.get_dummy_value()

    return sig, codegen


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The :data:`ADDR` row of one simulation (its objects must outlive the rows' use)."""
    a = {"model": model._address, "data": data._address, "warning": data.warning.lastinfo.ctypes.data,
         "site_xpos": data.site_xpos, "site_xmat": data.site_xmat, "cvel": data.cvel, "subtree_com": data.subtree_com,
         "qpos": data.qpos, "qvel": data.qvel, "sensordata": data.sensordata, "xfrc": data.xfrc_applied,
         "qfrc": data.qfrc_applied, "body_ipos": model.body_ipos, "body_inertia": model.body_inertia,
         "body_iquat": model.body_iquat, "xpos": data.xpos, "xquat": data.xquat}
    for k, v in a.items():
        if isinstance(v, np.ndarray):
            if not v.flags.c_contiguous or v.dtype != np.float64:
                raise TypeError(f"{k}: MuJoCo array not contiguous float64")
            a[k] = v.ctypes.data
    w = data.warning
    if w.number.strides[0] != 8 or w.number.ctypes.data - w.lastinfo.ctypes.data != 4:
        # mjWarningStat {int lastinfo; int number;}: warning k's counter is int32 2k + 1 from the array's start
        raise TypeError("unexpected mjWarningStat layout")
    return np.array([int(a[k]) for k in ADDR], dtype=np.int64)


def dims(model: mujoco.MjModel) -> np.ndarray:
    return np.array([int(getattr(model, k)) for k in DIMS], dtype=np.int64)


@njit(cache=True)
def _views(a, dm):
    ns, nb, nq, nv, nse = dm[0], dm[1], dm[2], dm[3], dm[4]
    return P.Views(site_xpos=carray(_f64_ptr(a[3]), (1, ns, 3)), site_xmat=carray(_f64_ptr(a[4]), (1, ns, 9)),
                   cvel=carray(_f64_ptr(a[5]), (1, nb, 6)), subtree_com=carray(_f64_ptr(a[6]), (1, nb, 3)),
                   qpos=carray(_f64_ptr(a[7]), (1, nq)), qvel=carray(_f64_ptr(a[8]), (1, nv)),
                   sensordata=carray(_f64_ptr(a[9]), (1, nse)), xfrc=carray(_f64_ptr(a[10]), (1, nb, 6)),
                   qfrc=carray(_f64_ptr(a[11]), (1, nv)), body_ipos=carray(_f64_ptr(a[12]), (1, nb, 3)),
                   body_inertia=carray(_f64_ptr(a[13]), (1, nb, 3)), body_iquat=carray(_f64_ptr(a[14]), (1, nb, 4)))


@njit(cache=True)
def _bad_count(a, bad):
    w = carray(_i32_ptr(a[A_WARN]), (2 * N_WARNING,))
    c = 0
    for k in bad:
        c += w[2 * k + 1]
    return c


@njit(cache=True)
def steps_one(s, n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0):
    """Up to ``n`` steps of simulation ``s``; the number taken (fewer when it failed)."""
    if st[s].active == 0 or st[s].failed != 0:
        return 0
    a = addr[s]
    mj = _views(a, dm)
    p1, u1, x1 = prm[s:s + 1], inp[s:s + 1], st[s:s + 1]
    t1 = P.Tables(P=tab.P[s:s + 1], Q=tab.Q[s:s + 1], iP=tab.iP[s:s + 1], iQ=tab.iQ[s:s + 1],
                  coef=tab.coef[s:s + 1], n_p=tab.n_p[s:s + 1], n_q=tab.n_q[s:s + 1], use=tab.use[s:s + 1])
    last = steer.shape[1] - 1  # -1: no input rows, the inputs are left as they are
    w0 = _bad_count(a, bad)
    for j in range(n):
        if last >= 0:
            c = col0[s] + j
            c = 0 if c < 0 else (last if c > last else c)
            u1[0].steer = steer[s, c]
            u1[0].brake_p = brake[s, c]
        if not P._sim_forces(0, index, p1, u1, x1, mj, t1):
            st[s].failed = 1
            return j
        _call_md(fns[1], a[A_MODEL], a[A_DATA])
        P.liquid_after_step(0, index[0], p1[0], x1[0], mj, t1)
        _call_md(fns[0], a[A_MODEL], a[A_DATA])
        if _bad_count(a, bad) != w0:
            st[s].failed = 2  # MuJoCo's divergence counters rose: it reset the state
            return j + 1
    return n


@njit(cache=True)
def steps_serial(n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0, taken):
    """:func:`steps_one` for every simulation, one after the other; ``taken[s]``: steps each took.
    Returns the number of simulations that failed in this call."""
    nf = 0
    for s in range(st.shape[0]):
        was = st[s].failed
        taken[s] = steps_one(s, n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0)
        nf += was == 0 and st[s].failed != 0
    return nf


@njit(cache=True, parallel=True)
def steps_parallel(n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0, taken, qpos, qvel, xpos, xquat,
                   site_xpos, site_xmat, subtree_com, sensordata):
    """:func:`steps_serial` in parallel over the simulations, each active one's state then gathered into the
    (nsim, ...) arrays (:func:`gather`, in the same parallel loop: no serial copy after the call)."""
    ns = st.shape[0]
    was = np.empty(ns, dtype=np.int8)
    for s in range(ns):
        was[s] = st[s].failed
    for s in prange(ns):
        taken[s] = steps_one(s, n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0)
        if st[s].active != 0:
            gather_one(s, addr, dm, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata)
    nf = 0
    for s in range(ns):
        nf += was[s] == 0 and st[s].failed != 0
    return nf


@njit(cache=True)
def gather_one(s, addr, dm, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata):
    a = addr[s]
    mj = _views(a, dm)
    nb = dm[1]
    qpos[s] = mj.qpos[0]
    qvel[s] = mj.qvel[0]
    xpos[s] = carray(_f64_ptr(a[15]), (nb, 3))
    xquat[s] = carray(_f64_ptr(a[16]), (nb, 4))
    site_xpos[s] = mj.site_xpos[0]
    site_xmat[s] = mj.site_xmat[0]
    subtree_com[s] = mj.subtree_com[0]
    sensordata[s] = mj.sensordata[0]


@njit(cache=True)
def gather(addr, dm, active, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata):
    """The active simulations' state fields into (nsim, ...) arrays (the records and end checks read them)."""
    for s in range(addr.shape[0]):
        if active[s] != 0:
            gather_one(s, addr, dm, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata)


#: what ``state.failed`` says (1: the kernel found a non-finite state; 2: MuJoCo's divergence counters rose)
FAILURES = {1: "the state is not finite", 2: ("MuJoCo reported unstable accelerations and reset the state (a time "
                                              "step too large for the stiffest force, or an absurd load)")}


def entry(dispatcher, args):
    """``dispatcher``'s compiled entry point for the types of ``args`` (numba's dispatcher re-types every
    argument on each call, ~4 us for the kernel's ~30 arrays); compiled, or loaded from the cache, once."""
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig not in dispatcher.overloads:
        dispatcher.compile(sig)
    return dispatcher.overloads[sig].entry_point
