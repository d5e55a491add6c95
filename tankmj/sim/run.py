"""Headless scenario runs: settle, apply the inputs, record, end conditions, metrics, MCAP log.

A run first settles for ``settle_s`` at constant speed with the suspension
damping raised tenfold (the springs start unloaded; without that the
combination takes ~8 s to stop bouncing), then runs ``duration_s`` with the
scenario's steer and brake inputs. Brakes (thesis section 4.2.5): the
chamber pressure follows the treadle pressure after a transport lag with a
first-order rise (63 % rise time), less the push-out pressure, times the
torque gain per wheel end. A wheel lift-off (vertical force 0), a roll angle
beyond the limit, the speed falling below the limit or a divergence end the
run with that status, never with a crash; the log is finalised either way.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from scipy.signal import lfilter

from .. import metrics
from ..errors import TankmjError
from ..liquid.solve import LiquidSolver
from ..liquid.table import LiquidTable
from ..vehicle.model import Vehicle
from .scenario import Scenario

RECORD_EVERY_S = 0.01  # record and log at 100 Hz
SURFACE_EVERY = 20  # the free surface in the 3D scene at 5 Hz (a mesh cut: ~2 ms each)
DRIVE_AXLES = (1, 2)  # tractor tandem (0-based), driven when the scenario holds its speed
HOLD_TAU_S = 2.0  # assumed: speed-hold time constant (PI, critically damped), slow against the manoeuvres
VEHICLE_FIELDS = ("speed_kmh", "steer_deg", "chamber_pressure_kPa", "ay_tractor_g", "ay_trailer_g", "roll_tractor_deg",
                  "roll_trailer_deg", "articulation_deg", "ltr", "ax_trailer_g", "pitch_trailer_deg", "yaw_tractor_deg",
                  "yaw_rate_tractor_deg_s", "x_m", "y_m", "x_axle5_m", "y_axle5_m", "ay_axle1_g", "x_axle1_m", "y_axle1_m")
LIQUID_FIELDS = ("cg_x_m", "cg_y_m", "cg_z_m", "shift_x_m", "shift_y_m", "shift_z_m", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2",
                 "Ixy_kgm2", "Ixz_kgm2", "Iyz_kgm2", "roll_moment_kNm", "pitch_moment_kNm")
SETTLE_DAMPING_FACTOR = 10.0


def _roll_pitch_yaw(q):
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def build(scn: Scenario, progress=None):
    """The vehicle for a scenario, with its cargo (liquid table or equivalent solid)."""
    params = scn.load_vehicle()
    tank = scn.load_tank()
    solver = LiquidSolver(tank, scn.density_kg_m3)
    if progress:
        progress(f"building the liquid table for {tank.name} at {scn.fill:.0%} fill")
    table = LiquidTable(solver, scn.fill)
    static = table.lookup(0.0, 0.0, -1.0)
    veh = Vehicle(params, liquid=table if scn.liquid else None, timestep_s=scn.timestep_s)
    veh.set_cargo(table.mass_kg, table.static_cg_m, static[3:9])
    return veh, table, tank


def run(scn: Scenario, out=None, progress=None, records: bool = False) -> dict:
    """Run a scenario; the result holds status, metrics and timing, and with ``records`` the 100 Hz
    records as arrays (``t``, ``fz`` (n, 10), the /vehicle and /liquid fields by name)."""
    t_wall = time.perf_counter()
    veh, table, tank = build(scn, progress)
    m, d = veh.model, veh.data
    br = veh.p["brakes"]
    gain = np.repeat(np.asarray(br["torque_gain_Nm_per_Pa"]), 2)
    lag, tau, p_out = br["lag_s"], br["rise_time_s"], br["pushout_pressure_Pa"]
    dt = scn.timestep_s
    n_settle = int(round(scn.settle_s / dt))
    n_run = int(round(scn.duration_s / dt))
    every = max(1, int(round(RECORD_EVERY_S / dt)))
    veh.reset(scn.speed_m_s)
    D0 = veh.D.copy()
    sensor = lambda nm: m.sensor_adr[m.sensor(nm).id]  # noqa: E731
    a_tr, a_tl, a_ax1 = sensor("tractor_accel"), sensor("trailer_accel"), sensor("axle1_accel")
    s_ax1, s_ax5 = m.site("axle1_center").id, m.site("axle5_center").id
    s_tr, s_tl = m.site("tractor_cg").id, m.site("trailer_cg").id
    yaw_q = m.jnt_qposadr[m.joint("fifth_wheel_yaw").id]
    trailer = m.body("trailer").id
    log = None
    if out is not None:
        from ..log import RunLog

        log = RunLog(out, metadata={"scenario": scn.as_dict(), "overrides": list(scn.overrides), "tank_volume_m3": tank.volume,
                                    "liquid_table": table.summary(), "vehicle": veh.p.name})
        log.__enter__()
    if log is not None:
        _log_scene(log, veh, tank)
        section_mesh = tank.mesh(n_around=32, n_along=40)
    b_tractor, b_liquid = m.body("tractor").id, m.body("liquid").id
    a_tk = veh.accel_adr
    veh_mass = float(m.body_subtreemass[1])
    static = table.lookup(0.0, 0.0, -1.0)
    rec = {"t": [], "fz": [], "v": [], "liquid": [], "kappa": []}
    if log is not None:
        names = metrics.wheel_set_names()
        w_vehicle = log.row_writer("/vehicle", VEHICLE_FIELDS)
        w_wheels = log.row_writer("/wheels", [f"fz_{n}_kN" for n in names] + [f"dlf_{n}" for n in names])
        w_liquid = log.row_writer("/liquid", LIQUID_FIELDS)
        w_tyres = log.row_writer("/tyres", [f"kappa_{n}" for n in names] + [f"alpha_{n}_deg" for n in names]
                                 + [f"fx_{n}_kN" for n in names] + [f"fy_{n}_kN" for n in names])
        w_tf = log.frames_writer([("world", "tractor"), ("world", "trailer"), ("world", "tank"), ("tank", "liquid_cg")])
    status, message = "completed", ""
    pressure = 0.0
    t = 0.0
    steps = 0
    t_loop = time.perf_counter()
    try:
        veh.D = D0 * SETTLE_DAMPING_FACTOR
        for _ in range(n_settle):
            veh.step()
        veh.D = D0
        static_state = _trailer_roll_plane(veh)
        # the inputs over the whole run, computed once: steer angle, and the chamber pressure (treadle
        # pressure after the transport lag, through the first-order rise, exact for a sampled input)
        t_in = np.arange(n_run) * dt
        steer_in = np.asarray(scn.steer(t_in), float)
        treadle = np.asarray(scn.brake(t_in - lag), float)
        chamber = lfilter([1.0 - math.exp(-dt / tau)], [1.0, -math.exp(-dt / tau)], treadle)
        brake_in = np.maximum(chamber - p_out, 0.0)
        bt = veh.brake_torque
        drive = veh.drive_torque
        drive_sides = np.isin(veh.wheel_axle, DRIVE_AXLES)
        v_hold, e_int = scn.speed_m_s, 0.0
        for i in range(n_run):
            t = (i + 1) * dt  # the time of the state after this step (what a record holds)
            veh.steer_cmd = steer_in[i]
            np.multiply(gain, brake_in[i], out=bt)
            pressure = chamber[i]
            veh.step()
            steps = i + 1
            if i % every == 0:
                r1, _, yaw1 = _roll_pitch_yaw(d.qpos[3:7])
                r2, p2, _ = _roll_pitch_yaw(d.xquat[trailer])
                fz = veh.fz.copy()
                ltr_now = float(metrics.ltr(fz))
                rear = d.site_xpos[s_ax5]
                front = d.site_xpos[s_ax1]
                if scn.hold_speed:  # PI drive torque on the tractor tandem, off while braking (100 Hz)
                    err = v_hold - math.hypot(d.qvel[0], d.qvel[1])
                    if brake_in[i] > 0.0:
                        drive[:] = 0.0
                    else:
                        e_int += err * every * dt
                        tq = max(0.0, veh_mass * veh.r0 * (err / HOLD_TAU_S + e_int / HOLD_TAU_S**2 / 4))
                        drive[:] = np.where(drive_sides, tq / drive_sides.sum(), 0.0)
                vrow = [3.6 * math.hypot(d.qvel[0], d.qvel[1]), math.degrees(steer_in[i]), pressure / 1e3,
                        _lateral_g(d, a_tr, s_tr), _lateral_g(d, a_tl, s_tl), math.degrees(r1), math.degrees(r2),
                        math.degrees(d.qpos[yaw_q]), ltr_now, _longitudinal_g(d, a_tl, s_tl), math.degrees(p2),
                        math.degrees(yaw1), math.degrees(d.qvel[5]), float(d.qpos[0]), float(d.qpos[1]),
                        float(rear[0]), float(rear[1]), _lateral_g(d, a_ax1, s_ax1), float(front[0]), float(front[1])]
                liq = veh.liquid_state if scn.liquid else static
                f_body = -d.sensordata[a_tk:a_tk + 3] * table.mass_kg  # the liquid's body force, tank frame
                cg = liq[:3]
                mx = cg[1] * f_body[2] - cg[2] * f_body[1]
                my = cg[2] * f_body[0] - cg[0] * f_body[2]
                lrow = [*cg.tolist(), *(cg - table.static_cg_m).tolist(), *liq[3:9].tolist(), mx / 1e3, my / 1e3]
                rec["t"].append(t)
                rec["fz"].append(fz)
                rec["kappa"].append(veh.kappa.copy())
                rec["v"].append(vrow)
                rec["liquid"].append(lrow)
                if log is not None:
                    w_vehicle(t, vrow)
                    w_wheels(t, (fz / 1e3).tolist() + metrics.dlf(fz).tolist())
                    w_liquid(t, lrow)
                    w_tyres(t, veh.kappa.tolist() + np.degrees(veh.alpha).tolist() + (veh.tire_fx / 1e3).tolist()
                            + (veh.tire_fy / 1e3).tolist())
                    if (i // every) % SURFACE_EVERY == 0 and scn.liquid:
                        _log_free_surface(log, t, section_mesh, table, -d.sensordata[a_tk:a_tk + 3])
                    w_tf(t, [*d.xpos[b_tractor], *d.xquat[b_tractor], *d.xpos[trailer], *d.xquat[trailer],
                             *d.xpos[b_liquid], *d.xquat[b_liquid], *cg, 1.0, 0.0, 0.0, 0.0])
                if scn.end.wheel_lift_off and np.any(veh.fz <= 0.0):
                    status, message = "wheel_lift_off", f"a wheel lifted off at t = {t:.2f} s"
                    break
                if max(abs(r1), abs(r2)) > scn.end.max_roll_rad:
                    status, message = "rolled_over", f"roll beyond {scn.end.max_roll_deg:g} deg at t = {t:.2f} s"
                    break
                lim = scn.min_speed_end_m_s
                if lim is not None and math.hypot(d.qvel[0], d.qvel[1]) < lim:
                    status, message = "stopped", f"speed below {scn.end.min_speed_kmh:g} km/h at t = {t:.2f} s"
                    break
            if progress and i % 2000 == 0 and i:
                progress(f"  t = {t:5.1f} / {scn.duration_s:g} s")
    except TankmjError as e:
        status, message = "diverged", str(e)
    finally:
        loop_s = time.perf_counter() - t_loop
        if log is not None:
            log.extra_status = {"simulation": status, "simulation_message": message,
                                "simulated_s": float(rec["t"][-1]) if rec["t"] else 0.0}
            log.close(sys.exc_info()[1])
    fz = np.array(rec["fz"]) if rec["fz"] else np.zeros((0, 10))
    out_metrics = {}
    if len(fz):
        V = np.array(rec["v"])
        col = {k: V[:, j] for j, k in enumerate(VEHICLE_FIELDS)}
        Lq = np.array(rec["liquid"])
        lcol = {k: Lq[:, j] for j, k in enumerate(LIQUID_FIELDS)}
        ay1, ay2 = col["ay_tractor_g"], col["ay_trailer_g"]
        out_metrics = metrics.peaks(fz)
        out_metrics.update({
            "ay_tractor_peak_g": float(np.max(np.abs(ay1))), "ay_trailer_peak_g": float(np.max(np.abs(ay2))),
            "rwa": metrics.rar(ay1, ay2) if np.max(np.abs(ay1)) > 1e-3 else None,
            "articulation_peak_deg": float(np.max(np.abs(col["articulation_deg"]))),
            "roll_tractor_peak_deg": float(np.max(np.abs(col["roll_tractor_deg"]))),
            "roll_trailer_peak_deg": float(np.max(np.abs(col["roll_trailer_deg"]))),
            "speed_end_kmh": float(col["speed_kmh"][-1]),
            "ax_trailer_min_g": float(np.min(col["ax_trailer_g"])),
            "liquid_shift_peak_m": np.max(np.abs(Lq[:, 3:6]), axis=0).tolist(),
            "liquid_roll_moment_peak_kNm": float(np.max(np.abs(lcol["roll_moment_kNm"]))),
            "liquid_pitch_moment_peak_kNm": float(np.max(np.abs(lcol["pitch_moment_kNm"]))),
        })
        out_metrics.update(_manoeuvre_metrics(scn, np.array(rec["t"]), col, fz, np.array(rec["kappa"]), brake_in, dt))
        if status == "wheel_lift_off":
            # the lateral acceleration of the unit whose wheel lifted, at the lift-off record (quasi-static
            # only when the input was slow: see scenarios/standard/rollover_threshold.toml)
            k = int(np.argmin(fz[-1]))
            unit = "tractor" if veh.wheel_axle[k] < 3 else "trailer"
            out_metrics["lift_off_wheel"] = metrics.wheel_set_names()[k]
            out_metrics["lift_off_unit"] = unit
            ay_unit = np.abs(col[f"ay_{unit}_g"])
            out_metrics["rollover_threshold_g"] = float(ay_unit[-1])
            # quasi-static when the unit lifted at (near) its largest lateral acceleration; not so when it
            # swung out first (tyres saturated: e.g. an overloaded trailer), then the value is no threshold
            out_metrics["rollover_quasi_static"] = bool(ay_unit[-1] >= 0.9 * ay_unit.max())
            out_metrics["lift_off_t_s"] = float(rec["t"][-1])
            out_metrics.update(_static_rollover_estimate(veh, static_state))
    wall = time.perf_counter() - t_wall
    return {"scenario": scn.name, "status": status, "message": message, "simulated_s": float(rec["t"][-1]) if rec["t"] else 0.0,
            "wall_s": wall, "metrics": out_metrics, "log": str(out) if out else None,
            **({"records": {"t": np.array(rec["t"]), "fz": fz, **{k: V[:, j] for j, k in enumerate(VEHICLE_FIELDS)},
                            **{k: Lq[:, j] for j, k in enumerate(LIQUID_FIELDS)}}} if records and len(fz) else {}),
            "timing": {"loop_s": loop_s, "steps": n_settle + steps, "us_per_step": loop_s / max(n_settle + steps, 1) * 1e6}}


def _lateral_g(d, adr, site):
    """Lateral acceleration (g) of a unit's cg in the road plane, normal to the combination's velocity: the
    accelerometer's proper acceleration turned to the world frame plus gravity (a body-frame reading would
    also carry g sin(roll))."""
    a = d.site_xmat[site].reshape(3, 3) @ d.sensordata[adr:adr + 3]
    a[2] -= 9.80665
    vx, vy = d.qvel[0], d.qvel[1]
    n = math.hypot(vx, vy)
    if n < 1e-9:
        return 0.0
    return float((-vy * a[0] + vx * a[1]) / n / 9.80665)


def _trailer_roll_plane(veh) -> dict:
    """The semitrailer's roll-plane geometry now: cg height of everything it carries (body, tank cargo,
    axles 4-5), its lateral offset from the centre of the axles' tracks (in the road plane, + left), and
    the track of axles 4-5 (between the lumped wheel centres)."""
    m, d = veh.model, veh.data
    b = m.body("trailer").id
    com = d.subtree_com[b]
    hubs = d.site_xpos[veh.hub_site[6:10]]  # axle 4 left/right, axle 5 left/right
    mid = hubs.mean(0)
    lat = hubs[0] - hubs[1] + hubs[2] - hubs[3]
    lat[2] = 0.0
    track = float(np.linalg.norm(lat) / 2)
    lat /= np.linalg.norm(lat)
    return {"h_m": float(com[2]), "offset_m": float((com - mid) @ lat), "track_m": track}


def _static_rollover_estimate(veh, static: dict) -> dict:
    """Roll-plane statics of the semitrailer at lift-off: T / (2 h) at rest (rigid), and (T / 2 - dy) / h
    with the cg's lateral offset dy measured at lift-off (suspension roll, tyre deflection and liquid shift
    all in it). Neither counts the roll moment the fifth wheel passes to the tractor."""
    now = _trailer_roll_plane(veh)
    rigid = static["track_m"] / (2 * static["h_m"])
    # the offset toward the outside of the turn: the lifting side is the one the offset points away from
    dy = abs(now["offset_m"] - static["offset_m"])
    return {"rollover_static_rigid_g": rigid, "rollover_static_compliant_g": (now["track_m"] / 2 - dy) / now["h_m"],
            "trailer_cg_height_m": static["h_m"], "trailer_track_m": static["track_m"], "trailer_cg_offset_at_lift_m": dy}


def _manoeuvre_metrics(scn, t, col, fz, kappa, brake_in, dt) -> dict:
    """Measures of the standard manoeuvres, from the records (see scenarios/standard/)."""
    out = {}
    speed = col["speed_kmh"]
    steering = np.max(np.abs(col["steer_deg"])) > 1e-6
    if steering and len(t) > 10:
        # J2179's RMS is over the manoeuvre: from the first to the last record with a steer input
        act = np.flatnonzero(np.abs(col["steer_deg"]) > 1e-6)
        w = slice(act[0], act[-1] + 1)
        out["rwa_j2179"] = metrics.rwa_j2179(col["ay_axle1_g"][w], col["ay_trailer_g"])
        off = metrics.offtracking(np.c_[col["x_axle1_m"], col["y_axle1_m"]], np.c_[col["x_axle5_m"], col["y_axle5_m"]])
        if np.isfinite(off).any():
            out["offtracking_peak_m"] = float(np.nanmax(np.abs(off)))
            out["offtracking_end_m"] = float(off[np.isfinite(off)][-1])
    moving = speed > 5.0
    locked = (kappa < -0.9) & moving[:, None]
    out["wheels_locked"] = [n for n, k in zip(metrics.wheel_set_names(), locked.any(0)) if k]
    on = np.flatnonzero(brake_in > 0)
    if len(on):
        t_b = on[0] * dt  # the chamber pressure's first rise (after the lag)
        braking = t >= t_b
        if braking.sum() > 5:
            v = speed[braking] / 3.6
            tb = t[braking]
            stop = np.flatnonzero(v < 1.0)
            k_end = stop[0] if len(stop) else len(v) - 1
            out["brake_start_s"] = float(t_b)
            if k_end > 5:
                out["decel_mean_g"] = float((v[0] - v[k_end]) / (tb[k_end] - tb[0]) / 9.80665)
            axle = fz[:, 0::2] + fz[:, 1::2]
            ref = axle[max(int(np.searchsorted(t, t_b)) - 1, 0)]
            ratio = axle[braking] / ref
            out["axle_load_ratio_max"] = {f"axle{k + 1}": float(r) for k, r in enumerate(ratio.max(0))}
            out["axle_load_ratio_min"] = {f"axle{k + 1}": float(r) for k, r in enumerate(ratio.min(0))}
            # braking in a turn: deviation of each unit from the circle it was on before the brakes acted
            pre = (t >= t_b - 1.5) & (t < t_b)
            if steering and pre.sum() > 20 and abs(col["yaw_rate_tractor_deg_s"][pre].mean()) > 0.5:
                dev = {}
                for unit, (xk, yk) in (("tractor", ("x_axle1_m", "y_axle1_m")), ("trailer", ("x_axle5_m", "y_axle5_m"))):
                    cx, cy, r = metrics.fit_circle(np.c_[col[xk][pre], col[yk][pre]])
                    rr = np.hypot(col[xk][braking] - cx, col[yk][braking] - cy) - r
                    dev[unit] = float(rr[np.argmax(np.abs(rr))])
                out["turn_radius_before_brake_m"] = r
                out["lateral_deviation_m"] = dev
    return out


def _longitudinal_g(d, adr, site):
    """Longitudinal acceleration (g) of a unit's cg along the combination's velocity, in the road plane
    (negative when braking)."""
    a = d.site_xmat[site].reshape(3, 3) @ d.sensordata[adr:adr + 3]
    vx, vy = d.qvel[0], d.qvel[1]
    n = math.hypot(vx, vy)
    if n < 1e-9:
        return 0.0
    return float((vx * a[0] + vy * a[1]) / n / 9.80665)


def _log_scene(log, veh, tank):
    """The 3D scene for Foxglove: the tank mesh in the tank frame, the units as boxes, the liquid cg as a sphere."""
    from ..log import entity, mesh_triangles, pose

    mesh = tank.mesh(n_around=40, n_along=60)
    tank_mesh = mesh_triangles(mesh.vertices, mesh.faces, color={"r": 0.7, "g": 0.75, "b": 0.8, "a": 0.35})
    p = veh.p
    L = p["semitrailer"]["wheelbase_m"]
    log.scene(0.0, [
        entity("tank", "tank", triangles=[tank_mesh]),
        entity("tractor", "tractor", cubes=[{"pose": pose((1.6, 0.0, 0.6)), "size": {"x": 2.4, "y": 2.4, "z": 1.2},
                                             "color": {"r": 0.7, "g": 0.1, "b": 0.1, "a": 0.8}}]),
        entity("trailer", "trailer", cubes=[{"pose": pose((-L / 2 - 0.5, 0.0, 0.0)), "size": {"x": L + 3.0, "y": 2.44, "z": 0.2},
                                             "color": {"r": 0.5, "g": 0.5, "b": 0.55, "a": 0.8}}]),
        entity("liquid_cg", "liquid_cg", spheres=[{"size": {"x": 0.3, "y": 0.3, "z": 0.3}, "color": {"r": 0.1, "g": 0.3, "b": 0.9, "a": 1.0}}]),
    ])


def _log_free_surface(log, t, mesh, table, f):
    """The liquid's free surface as a filled polygon in the tank frame: the plane normal to the body
    force ``f`` at the table's level, cut by the tank's wall."""
    from ..log import entity, mesh_triangles

    if f[2] >= 0:
        return
    n, z0 = table.free_surface(*f)
    try:
        sec = mesh.section(plane_origin=[0.0, 0.0, z0], plane_normal=n)
    except Exception:  # pragma: no cover - a degenerate cut: skip this frame
        sec = None
    if sec is None or not len(sec.discrete):
        return
    loop = max(sec.discrete, key=len)
    k = len(loop)
    faces = np.array([[0, j, j + 1] for j in range(1, k - 1)])
    log.scene(t, [entity("free_surface", "tank", triangles=[mesh_triangles(loop, faces, color={"r": 0.15, "g": 0.45, "b": 0.95, "a": 0.6})])])


def stderr_progress(msg):
    print(msg, file=sys.stderr, flush=True)
