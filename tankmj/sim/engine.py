"""The stepping loop of a run or of runs in lockstep, and what the loops share (records, end conditions).

A *stepper* holds ``nsim`` simulations of the same MJCF and exposes their
state as ``(nsim, ...)`` arrays (for one run: views of its MjData); the loop
here gives the stepper the inputs of the whole run and runs it in compiled
calls (:func:`_record_loop`: the steps of :mod:`tankmj.vehicle.native`, and every
10 ms a copy of a few raw arrays into a :class:`Recorder`, the speed hold and
the end checks), each 0.1 s of simulated time or up to a run's end. Everything a run reports (lateral
accelerations, roll, LTR, liquid shift and moments ...) is derived from those
raw records afterwards, vectorised over time, by :func:`derive`, so that both
engines share one definition and the per-step Python stays small.

Step order: forces from the current kinematics, then ``mj_step2``
(integrate), then ``mj_step1`` (position and velocity stages at the new
state). The accelerometers are the previous step's (its ``mj_step2``'s); the liquid's
cg (kineto-static, or the slosh modes advanced) is set between ``mj_step2`` and ``mj_step1`` from the tank's, extrapolated one step
(:func:`tankmj.vehicle.physics.liquid_after_step`).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit
from scipy.signal import lfilter

from .. import metrics
from ..errors import RunTimeout
from ..vehicle import native as N
from ..vehicle import physics as P
from ..vehicle.model import n_modes

RECORD_EVERY_S = 0.01  # record (and log) at 100 Hz
SETTLE_DAMPING_FACTOR = 10.0
HOLD_TAU_S = 2.0  # assumed: speed-hold time constant (PI, critically damped), slow against the manoeuvres
G = 9.80665

VEHICLE_FIELDS = ("speed_kmh", "steer_deg", "road_wheel_deg", "chamber_pressure_kPa", "ay_tractor_g", "ay_trailer_g", "roll_tractor_deg",
                  "roll_trailer_deg", "articulation_deg", "ltr", "ax_trailer_g", "pitch_trailer_deg", "yaw_tractor_deg",
                  "yaw_rate_tractor_deg_s", "x_m", "y_m", "x_rear_axle_m", "y_rear_axle_m", "ay_front_axle_g", "x_front_axle_m",
                  "y_front_axle_m")
LIQUID_FIELDS = ("cg_x_m", "cg_y_m", "cg_z_m", "shift_x_m", "shift_y_m", "shift_z_m", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2",
                 "Ixy_kgm2", "Ixz_kgm2", "Iyz_kgm2", "roll_moment_kNm", "pitch_moment_kNm",
                 # the dynamic liquid (liquid_model = "slosh"; 0 for the kineto-static one): per direction x, y
                 # the modal slope's deviation from the kineto-static slope (with compartments: the mean of the
                 # compartments' weighted by their liquid) and the offset of the liquid's cg it makes (m; the
                 # sum over the compartments); per compartment (``slosh_fields``) the same of each
                 "slosh_x", "slosh_y", "slosh_cg_x_m", "slosh_cg_y_m")


class Deadline:
    """A run's wall-time limit, checked cooperatively by the stepping loops between their compiled calls
    (every 0.1 s of simulated time, one ``time.monotonic()`` call: nothing per step), never by a signal or a thread: a
    run past it raises :class:`tankmj.errors.RunTimeout` (:func:`simulate`) or is ended as a ``timeout``
    (the batch's slot loop, :func:`tankmj.sim.batch.run_slots`). A call that never returns (MuJoCo, the
    force kernel, a table build) is not seen until it does: for that the processes and dask engines stop the
    run from outside at a backstop (:func:`tankmj.sweep.job.backstop_s`)."""

    def __init__(self, limit_s: float, start: float | None = None):
        self.limit_s = float(limit_s)
        self.start = time.monotonic() if start is None else float(start)
        self.at = self.start + self.limit_s

    def passed(self) -> bool:
        return time.monotonic() > self.at

    def excuse(self, seconds: float):
        """Not count ``seconds`` (a run's first step: where a fresh process loads, or on a cold numba cache
        compiles, the force kernel, a cost of the process and not of the run)."""
        self.at += max(0.0, float(seconds))

    def check(self, simulated_s: float = 0.0, settling: bool = False):
        """Raise RunTimeout when the limit has passed."""
        if time.monotonic() > self.at:
            raise RunTimeout(self.limit_s, simulated_s, settling)


class Layout:
    """Where things are in the model's arrays (the same for every simulation of one MJCF)."""

    def __init__(self, veh):
        m = veh.model
        sensor = lambda nm: int(m.sensor_adr[m.sensor(nm).id])  # noqa: E731
        self.a_tractor, self.a_trailer = sensor("tractor_accel"), sensor("trailer_accel")
        self.a_front_axle = sensor("front_axle_accel")
        self.a_tank = int(veh.accel_adr)
        # the vehicle's layout, by name (from the vehicle file): axles front to rear, wheel sides per axle
        # left then right; every per-wheel array (fz, DLF, slips) is in this order
        self.axle_names = list(veh.axle_names)
        self.axle_unit = list(veh.axle_unit)  # "tractor" or "trailer" per axle
        self.wheel_names = [f"{a}_{side}" for a in self.axle_names for side in ("left", "right")]
        self.wheel_axle = np.repeat(np.arange(len(self.axle_names)), 2)
        self.wheel_unit = [self.axle_unit[k] for k in self.wheel_axle]
        self.trailer_axles = [k for k, u in enumerate(self.axle_unit) if u == "trailer"]
        front, rear = self.axle_names[0], self.axle_names[-1]
        self.sites_mat = np.array([m.site(n).id for n in ("tractor_cg", "trailer_cg", f"{front}_center")])
        self.sites_pos = np.array([m.site(n).id for n in (f"{front}_center", f"{rear}_center")])
        self.bodies = np.array([m.body(n).id for n in ("tractor", "trailer", "liquid")])
        self.trailer = int(m.body("trailer").id)
        self.yaw_q = int(m.jnt_qposadr[m.joint("fifth_wheel_yaw").id])
        self.steer_q = np.asarray(veh.index["steer_q"][0])  # the road-wheel angle: mean of the steered wheels
        self.trailer_hubs = np.asarray(veh.hub_site)[np.isin(self.wheel_axle, self.trailer_axles)]
        # the wheels the speed hold drives: the vehicle file's driven axles
        self.drive_sides = np.array([veh.p.axles[k].driven for k in self.wheel_axle])
        driven = [k for k, a in enumerate(veh.p.axles) if a.driven] or list(range(len(veh.p.axles)))
        self.r0 = float(np.mean(veh.r0[driven]))  # the driven wheels' unloaded radius (speed hold)
        # the wheel bodies (`{axle}_wheel_{side}`), in the order of wheel_names: their poses go to the log
        self.wheel_bodies = np.array([m.body(f"{a}_wheel_{side}").id for a in self.axle_names for side in ("left", "right")])


class Recorder:
    """Raw 100 Hz records of ``nsim`` simulations, preallocated; :func:`take_one` copies a simulation's state
    into record ``k``."""

    def __init__(self, nsim: int, nrec: int, nq: int, nv: int, nsens: int, n_diag: int, n_wheels: int, nwheel: int = 0,
                 n_modes: int = 2):
        self.n = np.zeros(nsim, dtype=int)  # records taken per simulation
        self.step = np.zeros(nrec, dtype=int)  # input index of each record
        self.qpos = np.zeros((nrec, nsim, nq))
        self.qvel = np.zeros((nrec, nsim, nv))
        self.xpos = np.zeros((nrec, nsim, 3, 3))
        self.xquat = np.zeros((nrec, nsim, 3, 4))
        self.site_mat = np.zeros((nrec, nsim, 3, 9))
        self.site_pos = np.zeros((nrec, nsim, 2, 3))
        self.sens = np.zeros((nrec, nsim, nsens))
        self.diag = np.zeros((nrec, nsim, n_diag, n_wheels))
        self.liq = np.zeros((nrec, nsim, 9))
        # wheel body poses (Layout.wheel_bodies) for the log's 3D scene
        self.wheel_xpos = np.zeros((nrec, nsim, nwheel, 3))
        self.wheel_xquat = np.zeros((nrec, nsim, nwheel, 4))
        self.slosh = np.zeros((nrec, nsim, n_modes, P.SL_N))  # the slosh mode records (physics.state_dtype)


@njit(cache=True)
def take_one(k, s, qpos, qvel, xpos, xquat, site_xmat, site_xpos, sens, diag, liq, slosh, bodies, sites_mat,
             sites_pos, wheel_bodies, r_qpos, r_qvel, r_xpos, r_xquat, r_site_mat, r_site_pos, r_sens, r_diag, r_liq,
             r_slosh, r_wheel_xpos, r_wheel_xquat):
    """Record ``k`` of simulation ``s``: the one definition of what a record holds."""
    r_qpos[k, s] = qpos[s]
    r_qvel[k, s] = qvel[s]
    for j in range(bodies.shape[0]):
        r_xpos[k, s, j] = xpos[s, bodies[j]]
        r_xquat[k, s, j] = xquat[s, bodies[j]]
    for j in range(sites_mat.shape[0]):
        r_site_mat[k, s, j] = site_xmat[s, sites_mat[j]]
    for j in range(sites_pos.shape[0]):
        r_site_pos[k, s, j] = site_xpos[s, sites_pos[j]]
    r_sens[k, s] = sens[s]
    r_diag[k, s] = diag[s]
    r_liq[k, s] = liq[s]
    r_slosh[k, s] = slosh[s]
    if r_wheel_xpos.shape[2]:
        for j in range(wheel_bodies.shape[0]):
            r_wheel_xpos[k, s, j] = xpos[s, wheel_bodies[j]]
            r_wheel_xquat[k, s, j] = xquat[s, wheel_bodies[j]]


def _rpy(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def _planar_g(R9, acc, vxy):
    """Lateral and longitudinal acceleration (g) in the road plane relative to the velocity ``vxy``: the
    accelerometer's proper acceleration turned to the world frame plus gravity (a body-frame reading
    would also carry g sin(roll))."""
    a = np.einsum("nij,nj->ni", R9.reshape(-1, 3, 3), acc)
    a[:, 2] -= G
    vx, vy = vxy[:, 0], vxy[:, 1]
    n = np.hypot(vx, vy)
    ok = n >= 1e-9
    ns = np.where(ok, n, 1.0)
    lat = np.where(ok, (-vy * a[:, 0] + vx * a[:, 1]) / ns / G, 0.0)
    lon = np.where(ok, (vx * a[:, 0] + vy * a[:, 1]) / ns / G, 0.0)
    return lat, lon


def derive(rec: Recorder, sim: int, lay: Layout, inputs: dict, liquid: bool, static9, static_cg, mass_kg, k0=0, k1=None):
    """The named /vehicle and /liquid columns and the wheel records of one simulation, records k0..k1."""
    k1 = rec.n[sim] if k1 is None else k1
    sl = slice(k0, k1)
    qpos, qvel = rec.qpos[sl, sim], rec.qvel[sl, sim]
    idx = rec.step[sl]
    sens = rec.sens[sl, sim]
    mat = rec.site_mat[sl, sim]
    vxy = qvel[:, :2]
    ay1, _ = _planar_g(mat[:, 0], sens[:, lay.a_tractor:lay.a_tractor + 3], vxy)
    ay2, ax2 = _planar_g(mat[:, 1], sens[:, lay.a_trailer:lay.a_trailer + 3], vxy)
    ay0, _ = _planar_g(mat[:, 2], sens[:, lay.a_front_axle:lay.a_front_axle + 3], vxy)
    r1, _, yaw1 = _rpy(qpos[:, 3:7])
    r2, p2, _ = _rpy(rec.xquat[sl, sim, 1])
    fz = rec.diag[sl, sim, 0]
    pos = rec.site_pos[sl, sim]
    col = {
        "speed_kmh": 3.6 * np.hypot(vxy[:, 0], vxy[:, 1]), "steer_deg": np.degrees(inputs["steer"][idx]),
        "road_wheel_deg": np.degrees(qpos[:, lay.steer_q].mean(axis=1)),
        "chamber_pressure_kPa": inputs["chamber"][idx] / 1e3, "ay_tractor_g": ay1, "ay_trailer_g": ay2,
        "roll_tractor_deg": np.degrees(r1), "roll_trailer_deg": np.degrees(r2),
        "articulation_deg": np.degrees(qpos[:, lay.yaw_q]), "ltr": metrics.ltr(fz), "ax_trailer_g": ax2,
        "pitch_trailer_deg": np.degrees(p2), "yaw_tractor_deg": np.degrees(yaw1),
        "yaw_rate_tractor_deg_s": np.degrees(qvel[:, 5]), "x_m": qpos[:, 0], "y_m": qpos[:, 1],
        "x_rear_axle_m": pos[:, 1, 0], "y_rear_axle_m": pos[:, 1, 1], "ay_front_axle_g": ay0,
        "x_front_axle_m": pos[:, 0, 0], "y_front_axle_m": pos[:, 0, 1],
    }
    liq = rec.liq[sl, sim] if liquid else np.broadcast_to(static9, (k1 - k0, 9))
    cg = liq[:, :3]
    f = -sens[:, lay.a_tank:lay.a_tank + 3] * mass_kg  # the liquid's body force (weight and inertia), tank frame
    lcol = {
        "cg_x_m": cg[:, 0], "cg_y_m": cg[:, 1], "cg_z_m": cg[:, 2],
        "shift_x_m": cg[:, 0] - static_cg[0], "shift_y_m": cg[:, 1] - static_cg[1], "shift_z_m": cg[:, 2] - static_cg[2],
        "Ixx_kgm2": liq[:, 3], "Iyy_kgm2": liq[:, 4], "Izz_kgm2": liq[:, 5], "Ixy_kgm2": liq[:, 6], "Ixz_kgm2": liq[:, 7],
        "Iyz_kgm2": liq[:, 8],
        "roll_moment_kNm": (cg[:, 1] * f[:, 2] - cg[:, 2] * f[:, 1]) / 1e3,
        "pitch_moment_kNm": (cg[:, 2] * f[:, 0] - cg[:, 0] * f[:, 2]) / 1e3,
    }
    sm = rec.slosh[sl, sim]
    npair = sm.shape[1] // 2
    for k, c in enumerate("xy"):
        if npair == 1:
            lcol[f"slosh_{c}"] = sm[:, k, P.SL_S] - sm[:, k, P.SL_KS]
            lcol[f"slosh_cg_{c}_m"] = sm[:, k, P.SL_D]
            continue
        lcol[f"slosh_{c}"] = sm[:, k::2, P.SL_E].sum(axis=1)
        lcol[f"slosh_cg_{c}_m"] = sm[:, k::2, P.SL_D].sum(axis=1)
        for j in range(npair):  # per compartment, c1 ... rear to front (names: slosh_fields)
            lcol[f"slosh_{c}_c{j + 1}"] = sm[:, 2 * j + k, P.SL_S] - sm[:, 2 * j + k, P.SL_KS]
            lcol[f"slosh_cg_{c}_c{j + 1}_m"] = sm[:, 2 * j + k, P.SL_D]
    return col, lcol, rec.diag[sl, sim]


def slosh_fields(modes) -> tuple:
    """The per-compartment /liquid fields of a vehicle's slosh modes (a
    :class:`tankmj.liquid.slosh.VehicleSlosh`; none for a tank of one compartment or the kineto-static
    liquid), named from its compartments' labels: ``slosh_x_c1``, ``slosh_cg_x_c1_m`` ... (as :func:`derive`
    makes them)."""
    if modes is None or not modes.labels:
        return ()
    return tuple(f for lb in modes.labels for c in "xy" for f in (f"slosh_{c}_{lb}", f"slosh_cg_{c}_{lb}_m"))


def trailer_roll_plane(subtree_com, site_xpos, lay: Layout) -> dict:
    """The semitrailer's roll-plane geometry now: cg height of everything it carries (body, tank cargo,
    its axles), its lateral offset from the centre of its axles' tracks (in the road plane, + left), and
    the mean track of its axles (between the wheel centres)."""
    com = subtree_com[lay.trailer]
    hubs = site_xpos[lay.trailer_hubs]  # per trailer axle: left, right
    mid = hubs.mean(0)
    lat = (hubs[0::2] - hubs[1::2]).sum(0)
    lat[2] = 0.0
    track = float(np.linalg.norm(lat) / (len(hubs) // 2))
    lat /= np.linalg.norm(lat)
    return {"h_m": float(com[2]), "offset_m": float((com - mid) @ lat), "track_m": track}


def inputs_of(scn, p) -> dict:
    """The inputs over the whole run, computed once: steer angle and the chamber pressure (treadle pressure
    after the transport lag through the first-order rise, exact for a sampled input, thesis 4.2.5)."""
    br = p["brakes"]
    dt = scn.timestep_s
    n = int(round(scn.duration_s / dt))
    t = np.arange(n) * dt
    treadle = np.asarray(scn.brake(t - br["lag_s"]), float)
    e = math.exp(-dt / br["rise_time_s"])
    chamber = lfilter([1.0 - e], [1.0, -e], treadle)
    return {"steer": np.asarray(scn.steer(t), float), "chamber": chamber,
            "brake": np.maximum(chamber - br["pushout_pressure_Pa"], 0.0)}


def simulate(stepper, scns, inputs, progress=None, on_record=None, deadline: Deadline | None = None):
    """Settle, then run every simulation through its inputs with end conditions; returns
    (Recorder, statuses, messages, static roll-plane states, lift-off roll-plane states, loop seconds, steps).
    ``deadline``: checked every 0.1 s of simulated time (between the compiled calls); past it, RunTimeout."""
    nsim = stepper.nsim
    dt = scns[0].timestep_s
    lay = stepper.layout
    n_settle = int(round(scns[0].settle_s / dt))
    n_run = max(len(i["steer"]) for i in inputs)
    every = max(1, int(round(RECORD_EVERY_S / dt)))
    rec = Recorder(nsim, (n_run + every - 1) // every, stepper.nq, stepper.nv, stepper.nsens, P.N_DIAG,
                   len(lay.wheel_names), len(lay.wheel_bodies), n_modes=n_modes(stepper.state))
    status = ["completed"] * nsim
    message = [""] * nsim
    active = np.ones(nsim, dtype=bool)
    lift_state = [None] * nsim
    steer = np.zeros((nsim, n_run))
    brake = np.zeros((nsim, n_run))
    for s, i in enumerate(inputs):
        steer[s, :len(i["steer"])] = i["steer"]
        brake[s, :len(i["brake"])] = i["brake"]
    n_own = np.array([len(i["steer"]) for i in inputs])
    hold = np.array([sc.hold_speed for sc in scns])
    hold_any = bool(hold.any())
    v_hold = np.array([sc.speed_m_s for sc in scns])
    e_int = np.zeros(nsim)
    wl = np.array([sc.end.wheel_lift_off for sc in scns])
    max_roll = np.array([sc.end.max_roll_rad for sc in scns])
    min_speed = np.array([sc.min_speed_end_m_s if sc.min_speed_end_m_s is not None else -1.0 for sc in scns])
    damping, drive = stepper.params["damping"], stepper.inputs["drive"]
    mass = stepper.vehicle_mass
    # the inputs of every step (column 0: none, the settling; column i + 1: step i)
    stepper.set_schedule(np.pad(steer, ((0, 0), (1, 0))), np.pad(brake, ((0, 0), (1, 0))))
    t_loop = time.perf_counter()
    steps = 0
    D0 = damping.copy()
    damping[:] = D0 * SETTLE_DAMPING_FACTOR
    t_first = time.monotonic()
    if n_settle and deadline is None:
        stepper.advance(n_settle, 1 - n_settle)  # columns <= 0: no input
    elif n_settle:  # the same steps in calls of 0.1 s of simulated time, the deadline checked between them
        done = 0
        while done < n_settle:
            c = 1 if done == 0 else min(10 * every, n_settle - done)
            stepper.advance(c, 1 - n_settle + done)
            done += c
            if done == 1:  # the first step: where a fresh process loads (or compiles) the kernels
                deadline.excuse(time.monotonic() - t_first)
            deadline.check(settling=True)
    damping[:] = D0
    static_state = [trailer_roll_plane(stepper.subtree_com[s], stepper.site_xpos[s], lay) for s in range(nsim)]
    for s in np.flatnonzero(stepper.failed):
        status[s], message[s], active[s] = "diverged", f"diverged while settling (the first {scns[0].settle_s:g} s): {stepper.failure(s)}", False
        stepper.deactivate(s)
    # the run in compiled calls (_record_loop: the steps, the records, the speed hold and the end checks),
    # each up to CALL_RECORDS records or the first record where a simulation ends or fails; between them:
    # the statuses, the deadline, the log's callback, the progress
    loop = RecordLoop(stepper, rec, lay, steer, brake, hold, v_hold, e_int, mass, n_own, wl, max_roll, min_speed)
    k = 0
    i = 0  # the next step
    next_progress = 2000
    while i < n_run and active.any():
        i, k, n_last, failed, ended = loop.run(i, k, n_run, every, 1 if (deadline is not None and i == 0 and n_settle == 0) else CALL_RECORDS)
        steps = i
        if failed:
            for s in np.flatnonzero(stepper.failed & active):
                stepper.fail_step[s] = stepper.steps - n_last + int(stepper.taken[s])
                status[s], message[s] = "diverged", f"diverged: {stepper.failure(s)}"
                active[s] = False
                stepper.deactivate(s)
        if ended:
            act = np.flatnonzero(active)
            for s, st, msg in end_messages(act, loop.codes[act], loop.code_step[act], dt, max_roll, scns):
                status[s], message[s] = st, msg
                if st == "wheel_lift_off":
                    lift_state[s] = trailer_roll_plane(stepper.subtree_com[s], stepper.site_xpos[s], lay)
                active[s] = False
                stepper.deactivate(s)
        if deadline is not None:
            if i == 1 and n_settle == 0:
                deadline.excuse(time.monotonic() - t_first)
            deadline.check(i * dt)
        if on_record is not None:
            on_record(rec, k)
        if progress and i >= next_progress:
            next_progress = (i // 2000 + 1) * 2000
            progress(f"  t = {i * dt:5.1f} s")
    return rec, status, message, static_state, lift_state, time.perf_counter() - t_loop, n_settle + steps


def end_messages(S, codes, i, dt, max_roll, scns) -> list:
    """[(simulation, status, message)] of the end codes (:func:`end_code`) ``codes`` of simulations ``S``
    after their own step ``i`` (0: goes on, left out)."""
    out = []
    for s, c, st in zip(np.asarray(S).tolist(), np.asarray(codes).tolist(), np.asarray(i).tolist()):
        t = (st + 1) * dt
        if c == 0:
            continue
        if c == 1:
            out.append((s, "completed", ""))
        elif c == 2:
            out.append((s, "wheel_lift_off", f"a wheel lifted off at t = {t:.2f} s"))
        elif c == 3:
            out.append((s, "rolled_over", f"roll beyond {math.degrees(max_roll[s]):g} deg at t = {t:.2f} s"))
        else:
            out.append((s, "stopped", f"speed below {scns[s].end.min_speed_kmh:g} km/h at t = {t:.2f} s"))
    return out


@njit(cache=True)
def _roll_of(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))


@njit(cache=True)
def end_code(s, i, n_own, wl, max_roll, min_speed, diag, qpos, qvel, xquat, trailer):
    """Simulation ``s`` after its own step ``i``: 0 (goes on), 1 completed (its last input), 2 wheel
    lift-off (where the scenario ends there), 3 rolled over (the tractor's or the trailer's roll past the
    limit), 4 stopped (the speed below the end speed): the first that holds. The one definition of the end
    conditions, for single runs (:func:`_record_loop`) and batch slots (:mod:`tankmj.sim.slotloop`)."""
    if i + 1 >= n_own[s]:
        return 1
    if wl[s] and diag[s, 0].min() <= 0.0:
        return 2
    if max(abs(_roll_of(qpos[s, 3:7])), abs(_roll_of(xquat[s, trailer]))) > max_roll[s]:
        return 3
    if math.hypot(qvel[s, 0], qvel[s, 1]) < min_speed[s]:
        return 4
    return 0


#: records per compiled call of a run's loop (0.1 s of simulated time at 100 Hz): the deadline, the log's
#: callback and the progress are looked at between calls
CALL_RECORDS = 10


class RecordLoop:
    """A run's stepping loop in compiled calls (:func:`_record_loop`) on a :class:`~tankmj.sim.steppers.Stepper`
    and a :class:`Recorder`: its arguments bound once (numba re-types every argument on each call)."""

    def __init__(self, stepper, rec, lay, steer, brake, hold, v_hold, e_int, mass, n_own, wl, max_roll, min_speed):
        nsim = stepper.nsim
        self.stepper = stepper
        self.codes = np.zeros(nsim, dtype=np.int64)
        self.code_step = np.zeros(nsim, dtype=np.int64)
        self.out = np.zeros(5, dtype=np.int64)
        own = stepper._gather is None
        drive_sides = np.asarray(lay.drive_sides, dtype=np.float64)
        st = stepper
        self._args = [
            st.index, st.params, st.inputs, st.state, st.vehicles[0].tables if own else st.tables, st.addr, st.dims,
            N.FUNCS, N._BAD, st.steer, st.brake, st.col0, st.taken,
            st.state["active"], st.state["diag"], st.state["liq"], st.state["slosh"],
            not own, st.qpos, st.qvel, st.xpos, st.xquat, st.site_xpos, st.site_xmat, st.subtree_com, st.sensordata,
            lay.bodies, lay.sites_mat, lay.sites_pos, lay.wheel_bodies,
            rec.step, rec.n, rec.qpos, rec.qvel, rec.xpos, rec.xquat, rec.site_mat, rec.site_pos, rec.sens, rec.diag,
            rec.liq, rec.slosh, rec.wheel_xpos, rec.wheel_xquat,
            np.asarray(hold, dtype=np.bool_), np.asarray(v_hold, float), e_int, np.asarray(mass, float), float(lay.r0),
            drive_sides, brake, np.asarray(n_own, dtype=np.int64), np.asarray(wl, dtype=np.bool_),
            np.asarray(max_roll, float), np.asarray(min_speed, float), int(lay.trailer), self.codes, self.code_step,
            self.out]
        self._call = None

    def run(self, i, k, n_run, every, kmax):
        """From step ``i`` and record ``k``: up to ``kmax`` records, or to the first record where a simulation
        ends (``codes``), or to the end of the chunk where one failed; returns (i, k, steps in the last
        chunk, failed, ended)."""
        head = (int(kmax), int(i), int(k), int(n_run), int(every))
        if self._call is None:
            self._call = N.entry(_record_loop, (*head, *self._args))
        self._call(*head, *self._args)
        o = self.out
        self.stepper.steps += int(o[2])
        return int(o[0]), int(o[1]), int(o[3]), bool(o[4] & 1), bool(o[4] & 2)


@njit(cache=True)
def hold_drive(s, every, dt, v_hold, e_int, brake, qvel, mass, r0, drive_sides, drive):
    """The speed hold of simulation ``s`` at a record (every ``every`` steps of ``dt``): a PI drive torque (time constant
    HOLD_TAU_S, critically damped) shared by the driven wheel sides (``drive_sides`` 1/0), off while the
    brake pressure ``brake`` is on; ``e_int``: its integral state, updated."""
    err = v_hold[s] - math.hypot(qvel[s, 0], qvel[s, 1])
    tq = 0.0
    if brake <= 0.0:
        e_int[s] += err * every * dt
        tq = max(0.0, mass[s] * r0 * (err / HOLD_TAU_S + e_int[s] / HOLD_TAU_S**2 / 4))
    n = 0.0
    for j in range(drive_sides.shape[0]):
        n += drive_sides[j]
    for j in range(drive_sides.shape[0]):
        drive[j] = drive_sides[j] * tq / n


@njit(cache=True, nogil=True)  # the GIL released: a run's log is written on a thread meanwhile
def _record_loop(kmax, i, k, n_run, every, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0, taken,
                 st_active, st_diag, st_liq, st_slosh, gathered, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata, bodies, sites_mat,
                 sites_pos, wheel_bodies, r_step, r_n, r_qpos, r_qvel, r_xpos, r_xquat, r_site_mat, r_site_pos, r_sens,
                 r_diag, r_liq, r_slosh, r_wheel_xpos, r_wheel_xquat, hold, v_hold, e_int, mass, r0, drive_sides,
                 brake_run, n_own, wl, max_roll, min_speed, trailer, codes, code_step, out):
    """The loop of :func:`simulate` from step ``i``: the steps up to each record step (a multiple of
    ``every``, or the run's last step; :func:`tankmj.vehicle.native.steps_serial`), at a record step the
    record ``k`` of every simulation (:func:`take_one`), the speed hold's drive torque (PI on the driven wheels,
    off while braking) and the end conditions (:func:`end_code`) of the active ones. Stops after ``kmax``
    records, at a record where a simulation ends (``codes``, ``code_step``: its own step), or after a chunk
    where one failed (it is made inactive; ``state.failed`` says why). ``out``: the next step, the next
    record, the steps taken, the steps of the last chunk, flags (1: a failure, 2: an end)."""
    nsim = st.shape[0]
    steps = 0
    n = 0
    flags = 0
    nrec = 0
    while i < n_run and nrec < kmax:
        r = min(-(-i // every) * every, n_run - 1)
        n = r - i + 1
        for s in range(nsim):
            col0[s] = i + 1
        for s in range(nsim):
            was = st[s].failed
            taken[s] = N.steps_one(s, n, index, prm, inp, st, tab, addr, dm, fns, bad, steer, brake, col0)
            if was == 0 and st[s].failed != 0:
                st[s].active = 0
                flags |= 1
        if gathered:
            N.gather(addr, dm, st_active, qpos, qvel, xpos, xquat, site_xpos, site_xmat, subtree_com, sensordata)
        steps += n
        i = r + 1
        if r % every == 0:
            r_step[k] = r
            for s in range(nsim):
                take_one(k, s, qpos, qvel, xpos, xquat, site_xmat, site_xpos, sensordata, st_diag, st_liq, st_slosh,
                         bodies, sites_mat, sites_pos, wheel_bodies, r_qpos, r_qvel, r_xpos, r_xquat, r_site_mat,
                         r_site_pos, r_sens, r_diag, r_liq, r_slosh, r_wheel_xpos, r_wheel_xquat)
                if st[s].active != 0:
                    r_n[s] = k + 1
            k += 1
            nrec += 1
            for s in range(nsim):
                if hold[s]:
                    hold_drive(s, every, prm[0].dt, v_hold, e_int, brake_run[s, r], qvel, mass, r0, drive_sides,
                               inp[s].drive)
            for s in range(nsim):
                codes[s] = 0
                if st[s].active != 0:
                    codes[s] = end_code(s, r, n_own, wl, max_roll, min_speed, st_diag, qpos, qvel, xquat, trailer)
                    code_step[s] = r
                    if codes[s] != 0:
                        flags |= 2
        if flags:
            break
    out[0], out[1], out[2], out[3], out[4] = i, k, steps, n, flags
