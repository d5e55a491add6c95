"""A run's records -> its named columns: the one definition of every field a run reports (the /vehicle and
/liquid fields of the log, the wheel records the metrics read), vectorised over the records.

The records (:class:`tankmj.sim.kernel.state.Records`) are raw state at 100 Hz: qpos, qvel, sensors, the
picked bodies' poses and sites' frames, the kernel's per-wheel diagnostics, the liquid's cg and inertia
and the slosh mode records. Record ``k`` of a run is taken after its own step ``k * every``: its time is
``(k * every + 1) dt`` since the end of settling.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import metrics
from ..units import G
from ..vehicle import liquid_step as L
from ..vehicle import physics as P
from .kernel.control import signals as G_
from .kernel.control.signals import SIG_ABS
from .kernel.state import B_TRAILER, M_FRONT_AXLE, M_TRACTOR, M_TRAILER, P_FRONT_AXLE, P_REAR_AXLE, PICK_BODIES, Records

VEHICLE_FIELDS = ("speed_kmh", "steer_deg", "road_wheel_deg", "chamber_pressure_kPa", "ay_tractor_g", "ay_trailer_g", "roll_tractor_deg",
                  "roll_trailer_deg", "articulation_deg", "ltr", "ax_trailer_g", "pitch_trailer_deg", "yaw_tractor_deg",
                  "yaw_rate_tractor_deg_s", "x_m", "y_m", "x_rear_axle_m", "y_rear_axle_m", "ay_front_axle_g", "x_front_axle_m",
                  "y_front_axle_m", "brake_min_kPa", "brake_max_kPa")
LIQUID_FIELDS = ("cg_x_m", "cg_y_m", "cg_z_m", "shift_x_m", "shift_y_m", "shift_z_m", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2",
                 "Ixy_kgm2", "Ixz_kgm2", "Iyz_kgm2", "roll_moment_kNm", "pitch_moment_kNm",
                 # the dynamic liquid (liquid_model = "slosh"; 0 for the kineto-static one): per direction x, y
                 # the modal slope's deviation from the kineto-static slope (with compartments: the mean of the
                 # compartments' weighted by their liquid) and the offset of the liquid's cg it makes (m; the
                 # sum over the compartments); per compartment (``slosh_fields``) the same of each
                 "slosh_x", "slosh_y", "slosh_cg_x_m", "slosh_cg_y_m")


class Columns(NamedTuple):
    """A run's derived columns over records k0..k1: ``t`` (s since the end of settling), ``vehicle`` and
    ``liquid`` (field name -> (n,) array: :data:`VEHICLE_FIELDS`, :data:`LIQUID_FIELDS` and
    :func:`slosh_fields`), ``diag`` (n, N_DIAG, w) the per-wheel kernel records (rows
    ``tankmj.vehicle.physics.D_*``, the layout's wheel order), ``surface_force`` (n, 3) the body force (tank
    frame, per unit mass) whose kineto-static free surface the liquid has (the measured one; with the
    dynamic liquid the one at the modes' effective slopes; None for solid cargo), ``body_pos`` /
    ``body_quat`` (n, 3, 3 | 4) the frames of the bodies ``bodies`` names in that order (the tractor, the
    trailer and the liquid body), ``wheel_pos`` / ``wheel_quat`` (n, w, 3 | 4) the wheel bodies' (empty when
    not recorded)."""

    t: np.ndarray
    vehicle: dict
    liquid: dict
    diag: np.ndarray
    surface_force: np.ndarray | None
    body_pos: np.ndarray
    body_quat: np.ndarray
    wheel_pos: np.ndarray
    wheel_quat: np.ndarray
    bodies: tuple = PICK_BODIES  # the names of body_pos / body_quat's second axis

    @property
    def fz(self) -> np.ndarray:
        return self.diag[:, P.D_FZ]

    @property
    def kappa(self) -> np.ndarray:
        return self.diag[:, P.D_KAPPA]


def one_run(R: Records, s: int, n: int) -> Records:
    """Slot ``s``'s first ``n`` records as one run's (copies: the slot's next run overwrites them)."""
    return Records(*(f[:n, s:s + 1].copy() for f in R))


def derive(R: Records, s: int, k0: int, k1: int, built, lay, every: int) -> Columns:
    """The columns of records k0..k1 of slot ``s`` of ``R``: a :class:`~tankmj.sim.build.Built` run's
    (``built``: its schedule, liquid table and modes), on a :class:`~tankmj.sim.layout.Layout`."""
    sl = slice(k0, k1)
    dt = built.scn.timestep_s
    step = np.arange(k0, k1) * every  # the own step each record was taken after
    qpos, qvel = R.qpos[sl, s], R.qvel[sl, s]
    sens = R.sens[sl, s]
    mat = R.site_mat[sl, s]
    vxy = qvel[:, :2]
    ay1, _ = _planar_g(mat[:, M_TRACTOR], sens[:, lay.a_tractor:lay.a_tractor + 3], vxy)
    ay2, ax2 = _planar_g(mat[:, M_TRAILER], sens[:, lay.a_trailer:lay.a_trailer + 3], vxy)
    ay0, _ = _planar_g(mat[:, M_FRONT_AXLE], sens[:, lay.a_front_axle:lay.a_front_axle + 3], vxy)
    r1, _, yaw1 = _rpy(qpos[:, 3:7])  # the tractor's free joint: position, then its quaternion
    r2, p2, _ = _rpy(R.xquat[sl, s, B_TRAILER])
    diag = R.diag[sl, s]
    fz = diag[:, P.D_FZ]
    pos = R.site_pos[sl, s]
    sch = built.schedule
    col = {
        "speed_kmh": 3.6 * np.hypot(vxy[:, 0], vxy[:, 1]), "steer_deg": np.degrees(sch.steer[step]),
        "road_wheel_deg": np.degrees(qpos[:, lay.steer_q].mean(axis=1)),
        # the demand (the treadle through the brake system's lag) and what the wheel ends got above their
        # push-out pressure, lowest and highest (ABS lowers a regulating modulator's wheels)
        "chamber_pressure_kPa": sch.chamber[step] / 1e3, "brake_min_kPa": R.brake[sl, s].min(axis=1) / 1e3,
        "brake_max_kPa": R.brake[sl, s].max(axis=1) / 1e3, "ay_tractor_g": ay1, "ay_trailer_g": ay2,
        "roll_tractor_deg": np.degrees(r1), "roll_trailer_deg": np.degrees(r2),
        "articulation_deg": np.degrees(qpos[:, lay.yaw_q]), "ltr": metrics.ltr(fz), "ax_trailer_g": ax2,
        "pitch_trailer_deg": np.degrees(p2), "yaw_tractor_deg": np.degrees(yaw1),
        "yaw_rate_tractor_deg_s": np.degrees(qvel[:, 5]), "x_m": qpos[:, 0], "y_m": qpos[:, 1],
        "x_rear_axle_m": pos[:, P_REAR_AXLE, 0], "y_rear_axle_m": pos[:, P_REAR_AXLE, 1], "ay_front_axle_g": ay0,
        "x_front_axle_m": pos[:, P_FRONT_AXLE, 0], "y_front_axle_m": pos[:, P_FRONT_AXLE, 1],
    }
    if built.scn.driver is not None:  # the closed loop: the steer it applied and the driver's signals
        col.update(driver_columns(R.ctl[sl, s]))
    if built.scn.abs:
        col["abs_regulating"] = R.ctl[sl, s, SIG_ABS].copy()
    if built.scn.rsc is not None:  # roll stability control: its pressure and the lateral acceleration it sees
        col.update(rsc_columns(R.ctl[sl, s]))
    table = built.table
    liq = R.liq[sl, s] if built.liquid else np.broadcast_to(built.static9, (k1 - k0, 9))
    cg = liq[:, :3]
    accel = sens[:, lay.a_tank:lay.a_tank + 3]
    f = -accel * table.mass_kg  # the liquid's body force (weight and inertia), tank frame
    static_cg = table.static_cg_m
    lcol = {
        "cg_x_m": cg[:, 0], "cg_y_m": cg[:, 1], "cg_z_m": cg[:, 2],
        "shift_x_m": cg[:, 0] - static_cg[0], "shift_y_m": cg[:, 1] - static_cg[1], "shift_z_m": cg[:, 2] - static_cg[2],
        "Ixx_kgm2": liq[:, 3], "Iyy_kgm2": liq[:, 4], "Izz_kgm2": liq[:, 5], "Ixy_kgm2": liq[:, 6], "Ixz_kgm2": liq[:, 7],
        "Iyz_kgm2": liq[:, 8],
        "roll_moment_kNm": (cg[:, 1] * f[:, 2] - cg[:, 2] * f[:, 1]) / 1e3,
        "pitch_moment_kNm": (cg[:, 2] * f[:, 0] - cg[:, 0] * f[:, 2]) / 1e3,
    }
    sm = R.slosh[sl, s]
    modes = built.modes
    npair = 1 if modes is None else modes.n_modes // 2  # the run's own mode records (a slot may hold more)
    for k, c in enumerate("xy"):
        if npair == 1:
            lcol[f"slosh_{c}"] = sm[:, k, L.SL_S] - sm[:, k, L.SL_KS]
            lcol[f"slosh_cg_{c}_m"] = sm[:, k, L.SL_D]
            continue
        lcol[f"slosh_{c}"] = sm[:, k:2 * npair:2, L.SL_E].sum(axis=1)
        lcol[f"slosh_cg_{c}_m"] = sm[:, k:2 * npair:2, L.SL_D].sum(axis=1)
        for j in range(npair):  # per compartment, c1 ... rear to front (names: slosh_fields)
            lcol[f"slosh_{c}_c{j + 1}"] = sm[:, 2 * j + k, L.SL_S] - sm[:, 2 * j + k, L.SL_KS]
            lcol[f"slosh_cg_{c}_c{j + 1}_m"] = sm[:, 2 * j + k, L.SL_D]
    # the body force the kernel read the liquid table at (the free surface is normal to it: the kineto-static
    # drive's, or with the dynamic liquid the modes' effective slopes; tankmj.vehicle.liquid_step)
    surface = R.liq_force[sl, s].copy() if built.liquid else None
    return Columns(t=(step + 1) * dt, vehicle=col, liquid=lcol, diag=diag, surface_force=surface,
                   body_pos=R.xpos[sl, s], body_quat=R.xquat[sl, s], wheel_pos=R.wheel_xpos[sl, s],
                   wheel_quat=R.wheel_xquat[sl, s])


#: the closed-loop runs' own /vehicle fields (:func:`driver_columns`)
DRIVER_FIELDS = ("station_m", "lateral_m", "path_error_m", "preview_m", "target_speed_kmh")
#: an ABS run's own /vehicle field: how many modulators regulate (not passing the demand)
ABS_FIELDS = ("abs_regulating",)
#: a run with roll stability control: its own /vehicle fields (:func:`rsc_columns`)
RSC_FIELDS = ("rsc_pressure_kPa", "rsc_ay_g")


def driver_columns(ctl) -> dict:
    """The driver's columns from its records' signals (``Records.ctl``, (n, N_SIG)): the steer it applied
    (``steer_deg``, in place of the open-loop schedule's), its reference point's station, lateral offset
    and offset from its path, its look-ahead and the speed controller's target."""
    return {"steer_deg": np.degrees(ctl[:, G_.SIG_STEER]), "station_m": ctl[:, G_.SIG_STATION].copy(),
            "lateral_m": ctl[:, G_.SIG_LATERAL].copy(), "path_error_m": ctl[:, G_.SIG_PATH_ERROR].copy(),
            "preview_m": ctl[:, G_.SIG_PREVIEW].copy(), "target_speed_kmh": 3.6 * ctl[:, G_.SIG_TARGET_SPEED]}


def logged_vehicle_fields(scn) -> tuple:
    """The /vehicle fields a run's log holds: :data:`VEHICLE_FIELDS`, with a driver also
    :data:`DRIVER_FIELDS`, with ABS :data:`ABS_FIELDS`, with roll stability control :data:`RSC_FIELDS` (the
    columns :func:`derive` gives that run)."""
    return (VEHICLE_FIELDS + (DRIVER_FIELDS if scn.driver is not None else ()) + (ABS_FIELDS if scn.abs else ())
            + (RSC_FIELDS if scn.rsc is not None else ()))


def rsc_columns(ctl) -> dict:
    """The RSC's columns from its records' signals: its brake pressure (chamber pressure above push-out,
    kPa; 0 while it does not brake) and its filtered lateral acceleration of the trailer (g)."""
    return {"rsc_pressure_kPa": ctl[:, G_.SIG_RSC] / 1e3, "rsc_ay_g": ctl[:, G_.SIG_RSC_AY].copy()}


def slosh_fields(modes) -> tuple:
    """The per-compartment /liquid fields of a vehicle's slosh modes (a
    :class:`tankmj.liquid.slosh.VehicleSlosh`; none for a tank of one compartment or the kineto-static
    liquid), named from its compartments' labels: ``slosh_x_c1``, ``slosh_cg_x_c1_m`` ... (as :func:`derive`
    makes them)."""
    if modes is None or not modes.labels:
        return ()
    return tuple(f for lb in modes.labels for c in "xy" for f in (f"slosh_{c}_{lb}", f"slosh_cg_{c}_{lb}_m"))


def trailer_roll_plane(subtree_com, site_xpos, lay) -> dict:
    """The semitrailer's roll-plane geometry now (from one slot's gathered subtree_com and site_xpos): cg
    height of everything it carries (body, tank cargo, its axles), its lateral offset from the centre of
    its axles' tracks (in the road plane, + left), and the mean track of its axles (between the wheel
    centres)."""
    com = subtree_com[lay.trailer]
    hubs = site_xpos[lay.trailer_hubs]  # per trailer axle: left, right
    mid = hubs.mean(0)
    lat = (hubs[0::2] - hubs[1::2]).sum(0)
    lat[2] = 0.0
    track = float(np.linalg.norm(lat) / (len(hubs) // 2))
    lat /= np.linalg.norm(lat)
    return {"h_m": float(com[2]), "offset_m": float((com - mid) @ lat), "track_m": track}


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
