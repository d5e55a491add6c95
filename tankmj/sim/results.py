"""A run's metrics: the one definition of every number a run reports.

:func:`summarize` turns the raw records of one simulation (a single run's or
one of a batch's) into the run's result dict; the metrics themselves are
computed by :func:`run_metrics` from named columns (the ``/vehicle`` and
``/liquid`` fields of :mod:`tankmj.sim.derive`, the wheel loads and slips in
the layout's wheel order). The reports (:mod:`tankmj.report.runplots`) read
the metrics a run stored in its log's ``run_status`` record, and for a log
without them call :func:`run_metrics` on the log's own columns: one
definition either way.

Lift-off and rollover: the first record at which a wheel's
vertical force reaches 0 is the lift-off; its unit is the lifting wheel's
(from the layout). Two values are reported, named for what they are:

- ``rollover_threshold_liftoff_g``: that unit's |a_y| at the first lift-off
  (the thesis-style value: what ``docs/validation.md`` and the standard
  manoeuvre's tables compare). ``rollover_threshold_g`` is an alias of it
  (the sweeps' tables' name);
- ``rollover_ay_peak_g``: the largest |a_y| of that unit from the start to the
  roll-over when the run goes on through the lift-off
  (``--set end.wheel_lift_off=false``), or to where it first falls back after
  the lift-off (a unit that rolls up and falls back onto its wheels would
  read the landing's impact as lateral acceleration): what many sources call
  the SRT.

``lift_off_cause`` (``"roll"`` or ``"pitch"``): which load transfer emptied the lifting wheel. Its load
change from the first record to the lift-off is split into its axle's mean change (the transfer between
axles: pitch, braking) and its own departure from that mean (the transfer across the axle: roll); the
cause is the part that took more load off it (:func:`lift_off_cause`).
"""

from __future__ import annotations

import numpy as np

from .. import metrics
from ..units import G
from ..vehicle.layout import WheelLayout

__all__ = ["summarize", "run_metrics", "lift_off_index", "lift_off_cause", "LIFTOFF_KEY", "AY_PEAK_KEY"]
LIFTOFF_KEY = "rollover_threshold_liftoff_g"
AY_PEAK_KEY = "rollover_ay_peak_g"

#: a wheel is locked at a longitudinal slip below this while the vehicle moves faster than
#: :data:`LOCK_SPEED_KMH` (the braking metrics' ``wheels_locked`` and ``wheel_lock_max_s``)
LOCK_SLIP = -0.9
LOCK_SPEED_KMH = 5.0


def locked_wheels(col: dict, kappa) -> np.ndarray:
    """(n, w) True where a wheel is locked (:data:`LOCK_SLIP`, :data:`LOCK_SPEED_KMH`)."""
    moving = np.asarray(col["speed_kmh"], float) > LOCK_SPEED_KMH
    return (np.asarray(kappa, float) < LOCK_SLIP) & moving[:, None]


def summarize(built, cols, lay, status, message, static_state, lift_state, records=False) -> dict:
    """The run's result dict (status, simulated time, layout, metrics) from its derived columns ``cols``
    (:class:`tankmj.sim.derive.Columns` of all its records) of a :class:`~tankmj.sim.build.Built` run."""
    wl = WheelLayout.of(lay)
    n = len(cols.t)
    out = {"scenario": built.scn.name, "status": status, "message": message,
           "simulated_s": float(cols.t[-1]) if n else 0.0, "layout": wl.as_dict(), "metrics": {}}
    if not n or status == "diverged":  # a diverged run's numbers are not a result
        return out
    dt = built.scn.timestep_s
    on = np.flatnonzero(built.schedule.brake > 0)
    brake_start_s = float(on[0] * dt) if len(on) else None  # the chamber pressure's first rise (after the lag)
    out["metrics"] = run_metrics(cols.t, cols.vehicle, cols.liquid, cols.fz, cols.kappa, wl, brake_start_s,
                                 static_state=static_state,
                                 lift_state=lift_state if status == "wheel_lift_off" else None)
    from .course import course_metrics

    out["metrics"].update(course_metrics(built, cols))  # a road with cones: cones_hit
    if (built.scn.road is not None or built.scn.abs) and out["metrics"]:
        out["metrics"].update(braking_control_metrics(cols.t, cols.vehicle, cols.kappa, out["metrics"]))
    if built.scn.rsc is not None and out["metrics"]:
        out["metrics"].update(rsc_metrics(cols.t, cols.vehicle))
    if records:
        out["records"] = {"t": cols.t, "fz": cols.fz, **cols.vehicle, **cols.liquid}
    return out


def run_metrics(t, col: dict, lcol: dict, fz, kappa, layout, brake_start_s=None, static_state=None, lift_state=None) -> dict:
    """The metrics of one run from its columns: ``t`` (s), ``col`` the /vehicle fields, ``lcol`` the /liquid
    fields, ``fz`` and ``kappa`` (T, n_wheels) in ``layout``'s wheel order (or None), ``brake_start_s`` the
    time the applied brake pressure first rises, ``static_state`` / ``lift_state`` the semitrailer's
    roll-plane geometry at rest and at a lift-off that ended the run (for the static estimates). A metric
    whose columns are missing (a partial log) is left out."""
    lay = WheelLayout.of(layout)
    t = np.asarray(t, float)
    m: dict = {}
    if fz is not None:
        m.update(metrics.peaks(fz, lay))
    elif "ltr" in col:
        m["ltr_peak"] = _nanmax_abs(col["ltr"])
    for key, name in (("ay_tractor_g", "ay_tractor_peak_g"), ("ay_trailer_g", "ay_trailer_peak_g")):
        if key in col:
            m[name] = _nanmax_abs(col[key])
    if "ay_tractor_g" in col and "ay_trailer_g" in col:
        ay1, ay2 = np.asarray(col["ay_tractor_g"], float), np.asarray(col["ay_trailer_g"], float)
        ok = np.isfinite(ay1) & np.isfinite(ay2)
        m["rwa"] = metrics.rar(ay1[ok], ay2[ok]) if ok.any() and np.max(np.abs(ay1[ok])) > 1e-3 else None
    for key in ("articulation", "roll_tractor", "roll_trailer"):
        if f"{key}_deg" in col:
            m[f"{key}_peak_deg"] = _nanmax_abs(col[f"{key}_deg"])
    if "speed_kmh" in col:
        m["speed_end_kmh"] = float(col["speed_kmh"][-1])
    if "ax_trailer_g" in col:
        m["ax_trailer_min_g"] = float(np.nanmin(col["ax_trailer_g"]))
    if all(f"shift_{c}_m" in lcol for c in "xyz"):
        m["liquid_shift_peak_m"] = [_nanmax_abs(lcol[f"shift_{c}_m"]) for c in "xyz"]
        if "slosh_cg_x_m" in lcol:  # the dynamic liquid's own part of the shift (0 when kineto-static)
            m["slosh_cg_peak_m"] = [_nanmax_abs(lcol[f"slosh_cg_{c}_m"]) for c in "xy"]
    for key in ("roll", "pitch"):
        if f"{key}_moment_kNm" in lcol:
            m[f"liquid_{key}_moment_peak_kNm"] = _nanmax_abs(lcol[f"{key}_moment_kNm"])
    if _has(col, "speed_kmh", "steer_deg", "ay_front_axle_g", "ay_trailer_g", "yaw_rate_tractor_deg_s", "x_front_axle_m",
            "y_front_axle_m", "x_rear_axle_m", "y_rear_axle_m") and fz is not None and kappa is not None:
        m.update(_manoeuvre_metrics(t, col, fz, kappa, lay, brake_start_s))
    if fz is not None:
        m.update(_lift_off_metrics(t, col, fz, lay))
        if "lift_off_wheel" in m and lift_state is not None and static_state is not None:
            m.update(_static_rollover_estimate(lift_state, static_state))
    if "path_error_m" in col:
        m.update(driving_metrics(col))
    return m




def braking_control_metrics(t, col: dict, kappa, m: dict) -> dict:
    """A run on a road or with ABS: ``wheel_lock_max_s``, the longest time any wheel spent locked (slip
    below :data:`LOCK_SLIP` while the vehicle moved faster than 5 km/h; records are 10 ms apart), and
    ``stopping_distance_m``, the braking distance (``m["braking_distance_m"]``) when the run braked to a
    stop (to 1 m/s, where the braking metrics end; else None)."""
    t = np.asarray(t, float)
    locked = locked_wheels(col, kappa)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    longest = _longest_run(locked)
    stop = m.get("braking_distance_m") if (m.get("braking_end_speed_kmh") is not None
                                           and m["braking_end_speed_kmh"] < 3.6) else None
    return {"wheel_lock_max_s": longest * dt, "stopping_distance_m": stop}


def _longest_run(flags) -> int:
    """The most consecutive True records of any column of ``flags`` (n, w)."""
    f = np.zeros((flags.shape[0] + 2, flags.shape[1]), np.int8)
    f[1:-1] = flags
    d = np.diff(f, axis=0)  # +1 where a run starts, -1 after it ends (record index)
    longest = 0
    for w in range(flags.shape[1]):
        starts, ends = np.flatnonzero(d[:, w] == 1), np.flatnonzero(d[:, w] == -1)
        if len(starts):
            longest = max(longest, int((ends - starts).max()))
    return longest


def rsc_metrics(t, col: dict) -> dict:
    """A run with roll stability control (:func:`tankmj.sim.derive.rsc_columns`): ``rsc_active_s``, the time
    its brake pressure was on (records are 10 ms apart), ``rsc_first_s`` when it first braked (None: never),
    ``rsc_pressure_peak_kPa`` its largest pressure."""
    t = np.asarray(t, float)
    p = np.asarray(col["rsc_pressure_kPa"], float)
    on = p > 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return {"rsc_active_s": float(on.sum() * dt), "rsc_first_s": float(t[on][0]) if on.any() else None,
            "rsc_pressure_peak_kPa": float(p.max()) if len(p) else 0.0}


def driving_metrics(col: dict) -> dict:
    """A closed-loop run's metrics (its driver's columns, :func:`tankmj.sim.derive.driver_columns`):
    ``path_deviation_max_m``, the largest offset of the driver's reference point (the front axle's centre)
    from its path; ``speed_loss_kmh``, the first record's speed less the lowest."""
    e = np.asarray(col["path_error_m"], float)
    v = np.asarray(col["speed_kmh"], float)
    return {"path_deviation_max_m": _nanmax_abs(e), "speed_loss_kmh": float(v[0] - np.nanmin(v)) if len(v) else 0.0}


def static_tyre_metrics(veh) -> dict:
    """The most loaded tyre at rest against its file's FZMAX (tankmj.sim.overload refuses a threshold past
    it): the static equilibrium of the printed geometry with the run's cargo (tankmj.vehicle.statics)."""
    ratio = veh.statics.tyre_load_N / veh.fz_max
    k = int(np.argmax(ratio))
    return {"static_tire_load_max_N": float(veh.statics.tyre_load_N[k]), "tire_fzmax_N": float(veh.fz_max[k])}


def lift_off_index(fz) -> int | None:
    """The first record at which a wheel's vertical force is 0 (lifted), or None."""
    hit = np.flatnonzero(np.nanmin(np.asarray(fz, float), axis=1) <= 0.0)
    return int(hit[0]) if len(hit) else None


def lift_off_cause(fz, k: int, w: int, lay: WheelLayout) -> str:
    """``"roll"`` or ``"pitch"``: the load transfer that emptied wheel side ``w`` at record ``k`` of ``fz``
    (T, n_wheels, N) in ``lay``'s order. The wheel's load change since the first record is its axle's mean
    change (pitch: load moved between axles) plus its departure from the axle's mean (roll: load moved
    across the axle); the cause is the more negative part (a tie: roll)."""
    fz = np.asarray(fz, float)
    same = np.flatnonzero(lay.wheel_axle == lay.wheel_axle[w])
    mean0, mean1 = float(np.mean(fz[0, same])), float(np.mean(fz[k, same]))
    pitch = mean1 - mean0
    roll = (float(fz[k, w]) - mean1) - (float(fz[0, w]) - mean0)
    return "pitch" if pitch < roll else "roll"


def _lift_off_metrics(t, col, fz, lay: WheelLayout) -> dict:
    """The lifting wheel and unit, the load transfer that lifted it, and the two rollover values (module
    docstring)."""
    k = lift_off_index(fz)
    if k is None:
        return {}
    w = int(np.nanargmin(fz[k]))
    unit = lay.wheel_unit[w]
    out = {"lift_off_wheel": lay.wheel_names[w], "lift_off_unit": unit, "lift_off_t_s": float(t[k]),
           "lift_off_cause": lift_off_cause(fz, k, w, lay)}
    if f"ay_{unit}_g" not in col:
        return out
    ay = np.abs(np.asarray(col[f"ay_{unit}_g"], float))
    lift = float(ay[k])
    out[LIFTOFF_KEY] = lift
    out["rollover_threshold_g"] = lift  # alias of rollover_threshold_liftoff_g (the lift-off value)
    # up to the roll-over, or to where the unit first falls back after the lift-off: one that rolls up and
    # falls back onto its wheels reads the landing's impact afterwards (0.91 g on T3 at 50 %), no threshold
    out[AY_PEAK_KEY] = float(np.nanmax(ay[:_first_fall_back(col.get(f"roll_{unit}_deg"), k, len(ay))]))
    # quasi-static when the unit lifted at (near) its largest lateral acceleration so far; not so when it
    # swung out first (tyres saturated: e.g. an overloaded trailer), then the value is no threshold
    out["rollover_quasi_static"] = bool(lift >= 0.9 * np.nanmax(ay[:k + 1]))
    return out


FALL_BACK_DEG = 0.5  # a unit's roll this far below its running maximum after the lift-off: it is falling back


def _first_fall_back(roll_deg, k: int, n: int) -> int:
    """The end (exclusive) of the records over which the peak before roll-over is taken: the first record
    after the lift-off ``k`` at which the unit's |roll| has dropped FALL_BACK_DEG below its running
    maximum, else all ``n``."""
    if roll_deg is None:
        return n
    r = np.abs(np.asarray(roll_deg, float))[k:]
    back = np.flatnonzero(r < np.maximum.accumulate(r) - FALL_BACK_DEG)
    return k + int(back[0]) if len(back) else n


def _static_rollover_estimate(now: dict, static: dict) -> dict:
    """Roll-plane statics of the semitrailer at lift-off: T / (2 h) at rest (rigid), and (T / 2 - dy) / h
    with the cg's lateral offset dy measured at lift-off (suspension roll, tyre deflection and liquid shift
    all in it). Neither counts the roll moment the fifth wheel passes to the tractor."""
    rigid = static["track_m"] / (2 * static["h_m"])
    # the offset toward the outside of the turn: the lifting side is the one the offset points away from
    dy = abs(now["offset_m"] - static["offset_m"])
    return {"rollover_static_rigid_g": rigid, "rollover_static_compliant_g": (now["track_m"] / 2 - dy) / now["h_m"],
            "trailer_cg_height_m": static["h_m"], "trailer_track_m": static["track_m"], "trailer_cg_offset_at_lift_m": dy}


def _manoeuvre_metrics(t, col, fz, kappa, lay: WheelLayout, brake_start_s) -> dict:
    """Measures of the standard manoeuvres, from the records (see scenarios/standard/)."""
    out = {}
    speed = np.asarray(col["speed_kmh"], float)
    steer = np.asarray(col["steer_deg"], float)
    steering = np.nanmax(np.abs(steer)) > 1e-6
    if steering and len(t) > 10:
        # J2179's RMS is over the manoeuvre: from the first to the last record with a steer input
        act = np.flatnonzero(np.abs(steer) > 1e-6)
        w = slice(act[0], act[-1] + 1)
        out["rwa_j2179"] = metrics.rwa_j2179(col["ay_front_axle_g"][w], col["ay_trailer_g"])
        off = metrics.offtracking(np.c_[col["x_front_axle_m"], col["y_front_axle_m"]], np.c_[col["x_rear_axle_m"], col["y_rear_axle_m"]])
        if np.isfinite(off).any():
            out["offtracking_peak_m"] = float(np.nanmax(np.abs(off)))
            out["offtracking_end_m"] = float(off[np.isfinite(off)][-1])
    locked = locked_wheels(col, kappa)
    out["wheels_locked"] = [n for n, k in zip(lay.wheel_names, locked.any(0)) if k]
    if brake_start_s is not None:
        t_b = brake_start_s
        braking = t >= t_b
        if braking.sum() > 5:
            v = speed[braking] / 3.6
            tb = t[braking]
            stop = np.flatnonzero(v < 1.0)
            k_end = stop[0] if len(stop) else len(v) - 1
            out["brake_start_s"] = float(t_b)
            if k_end > 5:
                out["decel_mean_g"] = float((v[0] - v[k_end]) / (tb[k_end] - tb[0]) / G)
            if "x_m" in col and "y_m" in col:  # the path from the brakes' first rise to the stop (or the run's end)
                xb, yb = np.asarray(col["x_m"], float)[braking][:k_end + 1], np.asarray(col["y_m"], float)[braking][:k_end + 1]
                out["braking_distance_m"] = float(np.sum(np.hypot(np.diff(xb), np.diff(yb))))
                out["braking_start_speed_kmh"] = float(speed[braking][0])
                out["braking_end_speed_kmh"] = float(speed[braking][k_end])
                out["braking_time_s"] = float(tb[k_end] - tb[0])
            axle = fz[:, 0::2] + fz[:, 1::2]
            ref = axle[max(int(np.searchsorted(t, t_b)) - 1, 0)]
            ratio = axle[braking] / ref
            out["axle_load_ratio_max"] = {a: float(r) for a, r in zip(lay.axle_names, ratio.max(0))}
            out["axle_load_ratio_min"] = {a: float(r) for a, r in zip(lay.axle_names, ratio.min(0))}
            # braking in a turn: deviation of each unit from the circle it was on before the brakes acted
            pre = (t >= t_b - 1.5) & (t < t_b)
            if steering and pre.sum() > 20 and abs(np.mean(col["yaw_rate_tractor_deg_s"][pre])) > 0.5:
                dev = {}
                for unit, (xk, yk) in (("tractor", ("x_front_axle_m", "y_front_axle_m")), ("trailer", ("x_rear_axle_m", "y_rear_axle_m"))):
                    cx, cy, r = metrics.fit_circle(np.c_[col[xk][pre], col[yk][pre]])
                    rr = np.hypot(col[xk][braking] - cx, col[yk][braking] - cy) - r
                    dev[unit] = float(rr[np.argmax(np.abs(rr))])
                out["turn_radius_before_brake_m"] = r
                out["lateral_deviation_m"] = dev
    return out


def _has(d: dict, *keys) -> bool:
    return all(k in d for k in keys)


def _nanmax_abs(v) -> float:
    a = np.abs(np.asarray(v, float))
    return float(np.nanmax(a)) if np.isfinite(a).any() else float("nan")
