"""MuJoCo from compiled code: ``mj_step2`` / ``mj_step1`` called through their C entry points in
``libmujoco`` (the library the ``mujoco`` package loads), and a simulation's MjData/MjModel arrays seen as
arrays inside compiled code, so that a compiled loop (:mod:`tankmj.sim.kernel`) steps many steps of many
simulations with no Python between them. (A Python loop around one step costs ~3 us per step in calls
and checks; a ``mujoco.batch.Batch`` step copies its output fields out after every call.)

Each simulation is described by a row of :data:`ADDR` addresses (its ``MjModel``, ``MjData``, the data
and model arrays the kernel reads and writes, its warning counters), read from the live objects by
:func:`addresses`; :func:`views` makes arrays of those addresses inside compiled code. The objects must
outlive the use of the rows (the caller keeps the vehicles). A rise of MuJoCo's divergence counters
(:data:`BAD`: ``mjWARN_BADQACC``/``BADQPOS``/``BADQVEL``; MuJoCo resets a diverged state and carries on
with finite numbers) is the sign of a divergence (:func:`bad_count`).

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
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array

from . import physics as P
from .pointers import f64_ptr, i32_ptr

#: the columns of a simulation's address row
ADDR = ("model", "data", "warning", "site_xpos", "site_xmat", "cvel", "subtree_com", "qpos", "qvel", "sensordata",
        "xfrc", "qfrc", "body_ipos", "body_inertia", "body_iquat", "xpos", "xquat")
(A_MODEL, A_DATA, A_WARN, A_SITE_XPOS, A_SITE_XMAT, A_CVEL, A_SUBTREE_COM, A_QPOS, A_QVEL, A_SENSORDATA, A_XFRC, A_QFRC,
 A_BODY_IPOS, A_BODY_INERTIA, A_BODY_IQUAT, A_XPOS, A_XQUAT) = range(len(ADDR))
N_WARNING = int(mujoco.mjtWarning.mjNWARNING)
#: the sizes a simulation's arrays need: nsite, nbody, nq, nv, nsensordata
DIMS = ("nsite", "nbody", "nq", "nv", "nsensordata")
#: MuJoCo's divergence warnings (a rise of their counters: it reset a diverged state)
BAD = np.array([int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADQPOS),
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
#: the C entry points of mj_step1, mj_step2 (addresses: arguments of the compiled loop, so it caches),
#: at :data:`F_STEP1`, :data:`F_STEP2`
F_STEP1, F_STEP2 = 0, 1
FUNCS = np.array([ctypes.cast(_LIB.mj_step1, ctypes.c_void_p).value,
                  ctypes.cast(_LIB.mj_step2, ctypes.c_void_p).value], dtype=np.int64)


_f64_ptr, _i32_ptr = f64_ptr, i32_ptr


@intrinsic
def call_md(typingctx, fn, m, d):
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


def _unmanaged(context, builder, ty, val):
    if isinstance(ty, types.Array):
        a = make_array(ty)(context, builder, value=val)
        a.meminfo = cgutils.get_null_value(a.meminfo.type)
        a.parent = cgutils.get_null_value(a.parent.type)
        return a._getvalue()
    if isinstance(ty, types.BaseTuple):
        for i, t in enumerate(ty.types):
            val = builder.insert_value(val, _unmanaged(context, builder, t, builder.extract_value(val, i)), i)
    return val


@intrinsic
def unmanaged(typingctx, x):
    """``x`` (an array, or a tuple / NamedTuple of them, nested) with every array's reference count taken
    away: the same arrays, seen as borrowed views (no NRT meminfo), as :func:`views` sees MuJoCo's. Numba
    counts references to every array it passes and unpacks: a compiled step that reaches the kernel's
    ~200 arrays through its NamedTuples does ~1,000 atomic increments and decrements per step, ~2 us,
    more where threads share the arrays' counters. The caller must keep ``x`` alive while the result is
    used (the slot loop's arguments are the caller's)."""
    if not isinstance(x, (types.Array, types.BaseTuple)):
        return None
    return x(x), lambda context, builder, sig, args: _unmanaged(context, builder, x, args[0])


@intrinsic
def fetch_add(typingctx, addr, val):
    """Atomically add ``val`` to the int64 at address ``addr`` and return its value before (an LLVM
    ``atomicrmw add``, sequentially consistent): how the threads of a compiled loop share out work."""
    if not (isinstance(addr, types.Integer) and isinstance(val, types.Integer)):
        return None
    sig = types.int64(addr, val)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        ptr = builder.inttoptr(args[0], i64.as_pointer())
        v = context.cast(builder, args[1], signature.args[1], types.int64)
        return builder.atomic_rmw("add", ptr, v, "seq_cst")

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
def views(a, dm):
    """One simulation's MjData/MjModel arrays (:class:`tankmj.vehicle.physics.Views`) from its :data:`ADDR`
    row ``a`` and its :data:`DIMS` ``dm``."""
    ns, nb, nq, nv, nse = dm[0], dm[1], dm[2], dm[3], dm[4]
    return P.Views(site_xpos=carray(_f64_ptr(a[A_SITE_XPOS]), (ns, 3)), site_xmat=carray(_f64_ptr(a[A_SITE_XMAT]), (ns, 9)),
                   cvel=carray(_f64_ptr(a[A_CVEL]), (nb, 6)), subtree_com=carray(_f64_ptr(a[A_SUBTREE_COM]), (nb, 3)),
                   qpos=carray(_f64_ptr(a[A_QPOS]), (nq,)), qvel=carray(_f64_ptr(a[A_QVEL]), (nv,)),
                   sensordata=carray(_f64_ptr(a[A_SENSORDATA]), (nse,)), xfrc=carray(_f64_ptr(a[A_XFRC]), (nb, 6)),
                   qfrc=carray(_f64_ptr(a[A_QFRC]), (nv,)), body_ipos=carray(_f64_ptr(a[A_BODY_IPOS]), (nb, 3)),
                   body_inertia=carray(_f64_ptr(a[A_BODY_INERTIA]), (nb, 3)),
                   body_iquat=carray(_f64_ptr(a[A_BODY_IQUAT]), (nb, 4)))


@njit(cache=True)
def body_poses(a, dm):
    """One simulation's body positions (nbody, 3) and orientations (nbody, 4), views of its MjData."""
    nb = dm[1]
    return carray(_f64_ptr(a[A_XPOS]), (nb, 3)), carray(_f64_ptr(a[A_XQUAT]), (nb, 4))


@njit(cache=True, forceinline=True)
def bad_count(a, bad):
    """The sum of MuJoCo's warning counters ``bad`` (:data:`BAD`) of the simulation at row ``a``."""
    w = carray(_i32_ptr(a[A_WARN]), (2 * N_WARNING,))
    c = 0
    for k in bad:
        c += w[2 * k + 1]
    return c


def entry(dispatcher, args):
    """``dispatcher``'s compiled entry point for the types of ``args`` (numba's dispatcher re-types every
    argument on each call, ~4 us for the kernel's ~30 arrays); compiled, or loaded from the cache, once."""
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig not in dispatcher.overloads:
        dispatcher.compile(sig)
    return dispatcher.overloads[sig].entry_point
