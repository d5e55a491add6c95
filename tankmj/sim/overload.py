"""Overload at rest: a vehicle that lifts a wheel before its manoeuvre begins, or whose static tyre loads
pass the tyre file's FZMAX, was never in a state to have a rollover threshold. Such a run gets the status
``overloaded`` (its metrics stay, the rollover-threshold fields go) and says why."""

from __future__ import annotations

THRESHOLD_KEYS = ("rollover_threshold_g", "rollover_threshold_liftoff_g", "rollover_ay_peak_g", "rollover_quasi_static", "rollover_static_rigid_g",
                  "rollover_static_compliant_g", "trailer_cg_offset_at_lift_m")


def manoeuvre_start_s(scn, step_s: float = 0.001) -> float:
    """When the first input (steer or brake) leaves zero, in s after settling; inf when neither does; 0 with a
    driver (it steers from the start: a closed-loop run's lift-off is the manoeuvre's, not an overload)."""
    import numpy as np

    if getattr(scn, "driver", None) is not None:
        return 0.0

    t = np.arange(0.0, float(scn.duration_s) + step_s, step_s)
    start = float("inf")
    for sig in (scn.steer, scn.brake):
        if getattr(sig, "kind", "none") == "none":
            continue
        on = np.nonzero(np.abs(np.asarray(sig(t), dtype=float)) > 0)[0]
        if len(on):
            start = min(start, float(t[on[0]]))
    return start


#: a lift-off within this long of the first input (one record at 100 Hz) is still "at rest"
AT_REST_S = 0.01


def apply_overload(scn, res: dict) -> dict:
    """``res`` (a run's result) with status ``overloaded`` when the vehicle was overloaded at rest."""
    m = res.get("metrics") or {}
    why = None
    if res.get("status") == "wheel_lift_off":
        t = m.get("lift_off_t_s")
        start = manoeuvre_start_s(scn)
        if isinstance(t, (int, float)) and t <= start + AT_REST_S:
            when = f"starts at {start:.2f} s" if start != float("inf") else "no steer or brake input"
            why = (f"{m.get('lift_off_wheel', 'a wheel')} lifted off at t = {t:.2f} s, before the manoeuvre "
                   f"({when}): the vehicle is overloaded at rest; no rollover threshold")
    fz = m.get("static_tire_load_max_N")
    fzmax = m.get("tire_fzmax_N")
    if why is None and isinstance(fz, (int, float)) and isinstance(fzmax, (int, float)) and fz > fzmax:
        why = f"a static tyre load of {fz:.0f} N exceeds the tyre file's FZMAX {fzmax:.0f} N: overloaded at rest"
    if why is None:
        return res
    res = dict(res)
    res["status"], res["message"] = "overloaded", why
    res["metrics"] = {k: v for k, v in m.items() if k not in THRESHOLD_KEYS}
    return res
