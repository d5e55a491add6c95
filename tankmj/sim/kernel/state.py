"""The named structures the compiled loop takes (NamedTuples of arrays with a leading slot axis; their
sizes are data, so one compiled loop serves every vehicle layout, compartment count and number of slots).

- :class:`Kernel`: what a step needs: the force kernel's :class:`~tankmj.vehicle.physics.Index`,
  :class:`~tankmj.vehicle.physics.Params`, :class:`~tankmj.vehicle.physics.Inputs`,
  :class:`~tankmj.vehicle.physics.State`, the liquid :class:`~tankmj.vehicle.physics.Tables`,
  :class:`MuJoCo` (each slot's MjModel/MjData addresses) and the road (:class:`tankmj.vehicle.road.Road`);
- :class:`Gathered`: the slots' MuJoCo state copied out at records and at the end of a call (what the
  records, the end checks and the Python between calls read);
- :class:`Picks`: which bodies and sites a record takes;
- :class:`Records`: the 100 Hz records, (record, slot, ...) arrays;
- :class:`SlotControl`: each slot's own step, records taken, run length, end conditions and what its
  last call ended with (:class:`EndCode`).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from ...vehicle.physics import N_DIAG, SL_N, Index, Inputs, Params, State, Tables
from ...vehicle.road import Road


class EndCode(IntEnum):
    """Why a slot's call stopped (``SlotControl.code``). 1-4 end the run at a record step (the end
    conditions, :func:`tankmj.sim.kernel.loop.end_code`); the rest are the loop's own."""

    RUNNING = 0  # the call's budget was used up: the run goes on
    COMPLETED = 1  # its last input step, a record step
    WHEEL_LIFT_OFF = 2  # a wheel's vertical force reached 0 (where the scenario ends there)
    ROLLED_OVER = 3  # the tractor's or the trailer's roll beyond the limit
    STOPPED = 4  # the speed below the end speed
    SETTLED = 8  # the settling is over (own step 0 next): Python takes the static state, resets the damping
    LAST = 9  # the run's last input step taken, not a record step: completed with the records it has
    FAILED = 10  # not finite, or MuJoCo's divergence counters rose (``State.failed`` says which)


class Failure(IntEnum):
    """Why a slot's run failed (``State.failed``; 0: it has not), set by :func:`tankmj.sim.kernel.step.steps`."""

    NONE = 0
    NOT_FINITE = 1  # the force kernel found a non-finite state (unstepped)
    DIVERGED = 2  # MuJoCo's divergence counters rose: it reset the state
    SLOSH = 3  # a slosh mode left the range the dynamic liquid follows (physics.slosh_out_of_range)

    @property
    def message(self) -> str:
        return _FAILURE_MESSAGES[self]


_FAILURE_MESSAGES = {
    Failure.NONE: "",
    Failure.NOT_FINITE: "the state is not finite",
    Failure.DIVERGED: ("MuJoCo reported unstable accelerations and reset the state (a time step too large for the "
                       "stiffest force, or an absurd load)"),
    Failure.SLOSH: ("a slosh mode left the range the dynamic liquid follows (its slope moving as fast as a 45 deg "
                    "swing each way: |s'| > omega); the linear slosh model does not hold here, e.g. baffled bays whose "
                    "mode couples unstably with the vehicle: liquid_model = \"kineto_static\" runs it"),
}


class MuJoCo(NamedTuple):
    """Each slot's MuJoCo objects: ``addr`` (n, len(ADDR)) their addresses
    (:func:`tankmj.vehicle.native.addresses`), ``dims`` their sizes (one MJCF), ``fns`` the C entry points
    of mj_step1 and mj_step2, ``bad`` the divergence warnings (:data:`tankmj.vehicle.native.BAD`)."""

    addr: np.ndarray
    dims: np.ndarray
    fns: np.ndarray
    bad: np.ndarray


class Kernel(NamedTuple):
    index: Index
    params: Params
    inputs: Inputs
    state: State
    tables: Tables
    mj: MuJoCo
    road: Road


class Gathered(NamedTuple):
    """The slots' MjData fields (n, ...), current when a slot's call stopped and at each of its records."""

    qpos: np.ndarray
    qvel: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray
    subtree_com: np.ndarray
    sensordata: np.ndarray


def new_gathered(n: int, nq: int, nv: int, nbody: int, nsite: int, nsens: int) -> Gathered:
    z = np.zeros
    return Gathered(qpos=z((n, nq)), qvel=z((n, nv)), xpos=z((n, nbody, 3)), xquat=z((n, nbody, 4)),
                    site_xpos=z((n, nsite, 3)), site_xmat=z((n, nsite, 9)), subtree_com=z((n, nbody, 3)),
                    sensordata=z((n, nsens)))


#: the order of :class:`Picks`' rows (``bodies``, ``sites_mat``, ``sites_pos``), as
#: :class:`tankmj.sim.layout.Layout` fills them and the records' poses hold them
PICK_BODIES = ("tractor", "trailer", "liquid")
PICK_MAT = ("tractor_cg", "trailer_cg", "front_axle")
PICK_POS = ("front_axle", "rear_axle")
B_TRACTOR, B_TRAILER, B_LIQUID = range(len(PICK_BODIES))
M_TRACTOR, M_TRAILER, M_FRONT_AXLE = range(len(PICK_MAT))
P_FRONT_AXLE, P_REAR_AXLE = range(len(PICK_POS))


class Picks(NamedTuple):
    """What a record takes besides the whole qpos, qvel, sensordata and kernel records: the poses of
    ``bodies`` (tractor, trailer, liquid), the orientation of ``sites_mat`` (tractor cg, trailer cg, front
    axle), the position of ``sites_pos`` (front and rear axle centres), the poses of ``wheel_bodies`` (for
    the log's 3D scene; empty: none); ``trailer``: the trailer body (its roll is an end condition)."""

    bodies: np.ndarray
    sites_mat: np.ndarray
    sites_pos: np.ndarray
    wheel_bodies: np.ndarray
    trailer: int


class Records(NamedTuple):
    """The raw 100 Hz records of the slots, (record, slot, ...); what a record holds is
    :func:`tankmj.sim.kernel.loop.take`'s. A slot fills them from record 0 for each run it takes."""

    qpos: np.ndarray
    qvel: np.ndarray
    xpos: np.ndarray  # the picked bodies' positions (k, n, 3, 3)
    xquat: np.ndarray
    site_mat: np.ndarray  # (k, n, 3, 9)
    site_pos: np.ndarray  # (k, n, 2, 3)
    sens: np.ndarray
    diag: np.ndarray  # (k, n, N_DIAG, w): physics.D_* rows
    liq: np.ndarray  # (k, n, 9)
    liq_force: np.ndarray  # (k, n, 3): the body force the liquid table was read at (State.liq_force)
    slosh: np.ndarray  # (k, n, m, SL_N): physics.SL_* columns
    wheel_xpos: np.ndarray  # (k, n, wheels picked, 3)
    wheel_xquat: np.ndarray
    ctl: np.ndarray  # (k, n, control.N_SIG): the controllers' signals (control.SIG_* columns)
    brake: np.ndarray  # (k, n, w): the brake chamber pressure above push-out the step applied (Pa)


def new_records(nrec: int, n: int, nq: int, nv: int, nsens: int, n_wheels: int, picks: Picks, n_modes: int) -> Records:
    from .control import N_SIG

    z = np.zeros
    nb, nm, npos, nw = len(picks.bodies), len(picks.sites_mat), len(picks.sites_pos), len(picks.wheel_bodies)
    return Records(qpos=z((nrec, n, nq)), qvel=z((nrec, n, nv)), xpos=z((nrec, n, nb, 3)), xquat=z((nrec, n, nb, 4)),
                   site_mat=z((nrec, n, nm, 9)), site_pos=z((nrec, n, npos, 3)), sens=z((nrec, n, nsens)),
                   diag=z((nrec, n, N_DIAG, n_wheels)), liq=z((nrec, n, 9)), liq_force=z((nrec, n, 3)), slosh=z((nrec, n, n_modes, SL_N)),
                   wheel_xpos=z((nrec, n, nw, 3)), wheel_xquat=z((nrec, n, nw, 4)), ctl=z((nrec, n, N_SIG)),
                   brake=z((nrec, n, n_wheels)))


class SlotControl(NamedTuple):
    """Per slot (n,): ``own`` its run's own step next (< 0 while settling), ``kslot`` the records its run
    has taken, ``n_own`` its run's input steps; the end conditions: ``lift_off_ends`` (a wheel lift-off ends
    the run), ``max_roll`` (rad), ``min_speed`` (m/s; < 0: none); what its last call ended with: ``code``
    (:class:`EndCode`), ``code_step`` (the own step of an end), ``moved`` (the steps it took)."""

    own: np.ndarray
    kslot: np.ndarray
    n_own: np.ndarray
    lift_off_ends: np.ndarray
    max_roll: np.ndarray
    min_speed: np.ndarray
    code: np.ndarray
    code_step: np.ndarray
    moved: np.ndarray


def new_slot_control(n: int) -> SlotControl:
    i = lambda: np.zeros(n, np.int64)  # noqa: E731
    return SlotControl(own=i(), kslot=i(), n_own=i(), lift_off_ends=np.zeros(n, np.bool_), max_roll=np.zeros(n),
                       min_speed=np.full(n, -1.0), code=i(), code_step=i(), moved=i())
