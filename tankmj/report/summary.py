"""What the commands print: a run's summary fitted to its manoeuvre, an optimum's readable record, a
partitioned tank's slosh modes (``tankmj.cli`` prints these lines; the functions take plain records, so
that they are tested without a run). A run's name after its overrides is :func:`tankmj.sim.naming.run_name`."""

from __future__ import annotations

import math


def _inputs_of(scenario: dict) -> tuple[bool, bool]:
    """(steers, brakes): whether a resolved scenario has a steer input and a brake input."""
    def active(sig, amp_key):
        if not isinstance(sig, dict) or sig.get("kind", "none") == "none":
            return False
        amp = sig.get(amp_key)
        return not (isinstance(amp, (int, float)) and amp == 0)

    return active(scenario.get("steer"), "amplitude_deg"), active(scenario.get("brake"), "pressure_psi")


def summary_lines(res: dict, scenario: dict) -> list[str]:
    """The lines ``tankmj run`` prints for a run's result, fitted to its manoeuvre: a steering run its LTR,
    lateral accelerations, trailer DLFs, roll and articulation; a braking run its deceleration, braking
    distance, the axle loads' range against their values before braking and the liquid's fore-aft shift;
    a run with both inputs both; a lift-off in either (names in ``--json``'s ``metrics``)."""
    m = res["metrics"]
    out = [f"{res['scenario']}: {res['status']} {res['message']}".rstrip(),
           f"  simulated {res['simulated_s']:.2f} s in {res['wall_s']:.1f} s wall"]
    if not m:
        return out
    steers, brakes = _inputs_of(scenario)
    braking = brakes and "brake_start_s" in m
    if steers or not braking:
        out.append(f"  LTR peak {m['ltr_peak']:.3f} (trailer {m['ltr_trailer_peak']:.3f}); lateral acceleration peaks "
                   f"tractor {m['ay_tractor_peak_g']:.3f} g, trailer {m['ay_trailer_peak_g']:.3f} g")
        from ..metrics import WheelLayout

        trailer = WheelLayout.of(res["layout"]).unit_wheels("trailer")
        out.append("  DLF peak / min (trailer): " + ", ".join(f"{k} {m['dlf_peak'][k]:.3f}/{m['dlf_min'][k]:.3f}" for k in trailer))
    if braking:
        v0 = m.get("braking_start_speed_kmh", scenario.get("speed_kmh", float("nan")))
        dec = f"mean deceleration {m['decel_mean_g']:.3f} g" if m.get("decel_mean_g") is not None else "no deceleration measured"
        if m.get("ax_trailer_min_g") is not None:
            dec += f", peak {-m['ax_trailer_min_g']:.3f} g (trailer accelerometer)"
        out.append(f"  braking from {v0:.1f} km/h, the brakes acting at {m['brake_start_s']:.2f} s: {dec}")
        if "braking_distance_m" in m:
            end = m["braking_end_speed_kmh"]
            to = "to a stop (3.6 km/h)" if end < 3.6 + 1e-9 else f"to {end:.1f} km/h at the run's end"
            out.append(f"  braking distance {m['braking_distance_m']:.1f} m in {m['braking_time_s']:.2f} s, {to}")
        lo, hi = m.get("axle_load_ratio_min") or {}, m.get("axle_load_ratio_max") or {}
        if lo:
            out.append("  axle loads while braking, min / max of their load before braking: "
                       + ", ".join(f"{k} {lo[k]:.2f}/{hi.get(k, float('nan')):.2f}" for k in lo))
        if m.get("wheels_locked"):
            out.append(f"  wheels locked (slip < -0.9 above 5 km/h): {', '.join(m['wheels_locked'])}")
        sh = m.get("liquid_shift_peak_m")
        if sh:
            out.append(f"  liquid cg shift peak x {sh[0]:.3f} m, z {sh[2]:.3f} m"
                       + (f"; liquid pitch moment peak {m['liquid_pitch_moment_peak_kNm']:.0f} kN m"
                          if m.get("liquid_pitch_moment_peak_kNm") is not None else ""))
    if "lift_off_wheel" in m:
        out.append(f"  wheel lift-off: {m['lift_off_wheel']} ({m['lift_off_unit']}"
                   + (f", {m['lift_off_cause']} load transfer" if m.get("lift_off_cause") else "") + f") at {m['lift_off_t_s']:.2f} s"
                   + (f"; rollover threshold at lift-off {m['rollover_threshold_liftoff_g']:.3f} g, peak |ay| of the "
                      f"{m['lift_off_unit']} up to the end {m['rollover_ay_peak_g']:.3f} g" if "rollover_ay_peak_g" in m else ""))
    elif braking:
        out.append("  no wheel lifted off")
    if steers or not braking:
        out.append(f"  articulation peak {m['articulation_peak_deg']:.2f} deg, roll peaks tractor {m['roll_tractor_peak_deg']:.2f} / "
                   f"trailer {m['roll_trailer_peak_deg']:.2f} deg, end speed {m['speed_end_kmh']:.1f} km/h")
    else:
        out.append(f"  end speed {m['speed_end_kmh']:.1f} km/h")
    return out


# the optimum's numbers in groups, with units (the record's keys: tankmj.optimize.pitch / roll ``record``)
_DESIGN = {"pitch": ("H", "L", "R1", "R2", "R3", "R4", "R5", "Z3", "Z4", "Zc3"),
           "roll": ("H", "W", "R1", "R2", "R3", "R4", "R5", "Z3", "Z4", "Zc3")}
_LABELS = {"dX_m": "cg shift dX (m)", "dZ_m": "cg shift dZ (m)", "Zcg_m": "cg height (m)", "Zcg0_m": "static cg height (m)",
           "volume_m3": "volume (m3)", "wall_area_m2": "wall area (m2)",
           "perimeter_m": "cross-section perimeter at full height (m; the DOT 406 limit 6.63 m, 3D tanks only)",
           "long_perimeter_m": "longitudinal section's perimeter (m; the figure's)", "area_m2": "section area (m2)",
           "dY_m": "cg shift dY per fill (m)", "Z_m": "cg height per fill (m)",
           "half_width_at_25pc_m": "half-width at 25 % of the height (m)", "half_width_at_75pc_m": "half-width at 75 % of the height (m)",
           "taper": "taper (w25 - w75) / w25", "centroid_height_fraction": "centroid height / H"}


def optimum_lines(what: str, objective: str, rec: dict) -> list[str]:
    """The readable summary of an optimum (``--json`` prints ``rec`` itself)."""
    def f(v):
        if isinstance(v, (list, tuple)):
            return ", ".join(f(x) for x in v)
        return "inf" if isinstance(v, float) and not math.isfinite(v) else f"{v:.4g}"

    design = _DESIGN[what]
    out = [f"{what} optimum, objective {objective}: {f(rec['objective'])}",
           "  design (m): " + ", ".join(f"{k} {f(rec[k])}" for k in design if k in rec)]
    for k, v in rec.items():
        if k in design or k == "objective":
            continue
        out.append(f"  {_LABELS.get(k, k)}: {f(v)}")
    return out


def partitioned_lines(d: dict) -> list[str]:
    """The readable form of :func:`tankmj.liquid.slosh.partitioned_modes`' record."""
    out = []
    parts = []
    if d["bulkheads_m"]:
        parts.append(f"bulkheads at {', '.join(f'{x:g}' for x in d['bulkheads_m'])} m")
    if d["baffles_m"]:
        parts.append(f"baffles at {', '.join(f'{x:g}' for x in d['baffles_m'])} m")
    how = (["each compartment sloshes on its own"] if d["bulkheads_m"] else []) + (
        ["each bay between baffles longitudinally on its own (the liquid passes the baffles' openings)"] if d["baffles_m"] else [])
    out.append(f"tank {d['config']} ({'; '.join(parts)}): liquid {d['liquid_mass_kg']:.1f} kg; {', '.join(how)}")
    hz = lambda v: ", ".join(f"{x:.4f}" for x in v)  # noqa: E731
    for j, c in enumerate(d["compartments"], 1):
        x0, x1 = c["x_range_m"]
        head = f"compartment {j}, x {x0:+.3f}..{x1:+.3f} m, fill {c['fill']:.4g}, {c['liquid_mass_kg']:.1f} kg"
        if not c["free_surface"]:
            out.append(f"{head}: no free surface (empty or full), no sloshing")
            continue
        out.append(f"{head}, static free surface z = {c['free_surface_level_m']:.4f} m")
        out.append(f"  lateral (roll-plane section at its mid-station, y): {hz(c['lateral_hz'])} Hz")
        for b in c["bays"]:
            bx0, bx1 = b["x_range_m"]
            how = "rectangle of its length and mean depth" if b["closed_form"] else "FE of its centre-plane piece"
            out.append(f"  longitudinal, bay x {bx0:+.3f}..{bx1:+.3f} m ({b['free_surface_length_m']:.3f} m of free surface; "
                  f"{how}): {hz(b['longitudinal_hz'])} Hz")
    out.append("frequencies lowest first, symmetric and antisymmetric modes alike (tankmj slosh --json: masses, heights, pendulums)")
    return out
