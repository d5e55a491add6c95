"""Validation against the thesis's dynamic results (section 5.3, Table 5.6, the LTR peaks of 5.3.5).

Two comparisons (``tankmj validate``):

1. **At the inputs as stated** (80 km/h, 50 % fill, 0.5 deg ramp-step steer at
   t = 0, 10 psi at t = 4 s, and the case 1-3 variants): our LTR and DLF peaks
   for T1..T5 beside the thesis's, and the thesis's qualitative claims
   evaluated on our model (T5 below T3, 50 % more severe than 70 %, liquid
   more severe than solid after braking, 30 psi more DLF variation than 10 psi).
2. **At a calibrated steer**: one scalar, the steer amplitude that makes T3's
   LTR peak equal the thesis's 0.813, found by root-finding (Brent). The
   recorded value is read from ``--calibration PATH`` or the packaged default
   ``tankmj/data/validation_calibration.toml``; ``--recalibrate`` writes the
   new one to ``--calibration PATH`` or ``<out>/validation_calibration.toml``,
   never into the installed package. The five tanks are then run at that
   amplitude and compared with the thesis's LTR peaks and Table 5.6's
   outer-side DLF peaks. A DLF of ours at 0 or 2 (a lifted wheel: eq. 5.4
   saturates) is flagged ``saturated`` and not counted as agreeing.

Table 5.6's indices, read against section 5.3: DLF2x is the semitrailer's
front wheel set (our axle 4), DLF3x its rear wheel set (axle 5); x = 1 is the
outer (loaded) side, x = 2 the inner side, whose "peak" is the minimum. Our
steer is positive to the left (ISO 8855), so the outer side is the right
(``axle4_right``); the thesis's figures show the left side as the outside, a
right turn in its axes.

Reference numbers, the mapping of Table 5.6 onto our wheel sets and the bands
are :mod:`tankmj.report.thesis_ref`'s (imported by this module and by
:mod:`tankmj.report.validation_doc`, which this module imports: no cycle).
"""

from __future__ import annotations

import math
import os
import time
from datetime import date
from pathlib import Path

import numpy as np

from ..errors import TankmjError
from .thesis_ref import (CAL_FILE, DLF_BAND, DLF_MAP, LTR_BAND, OUTER, SATURATION_TOL, T5_REDUCTION_BAND, TANKS,  # noqa: F401
                         THESIS_LTR, calibration, calibration_target, printed, reference, saturated, thesis_ltr)
from .thesis_ref import ours as _ours
from .validation_doc import write_doc
from ..units import G

BRAKE_START_S = 4.0  # section 5.3: braking at t = 4 s
STEER_KEY = "steer.amplitude_deg"
# the calibrated runs go on through a wheel lift-off (the tyre force is then 0), so that the LTR peak is a
# continuous function of the steer; a lift shows as a DLF of 0 in the tables
CAL_OVERRIDES = ["end.wheel_lift_off=false"]
STATED = {  # label -> scenario file under scenarios/ (the thesis's cases)
    **{t: f"thesis/case4_{t}.toml" for t in TANKS},
    "T3_solid": "thesis/case4_T3_solid.toml",
    # the input's shape and the text's other reading, for the sanity discussion
    "T3_step": ("thesis/case4_T3.toml", ["steer.ramp_s=0.0"]),
    "T3_1deg": ("thesis/case4_T3.toml", ["steer.amplitude_deg=1.0"]),
    "fill50": "thesis/case1_T5_steer0.5.toml",
    "fill50_solid": "thesis/case1_T5_steer0.5_solid.toml",
    "fill70": "thesis/case3_T5_fill70_steer0.5.toml",
    "fill70_solid": "thesis/case3_T5_fill70_steer0.5_solid.toml",
    # 70 % at the cargo mass of 50 % (density x 5/7): separates the fill level from the added mass
    "fill70_same_mass": ("thesis/case3_T5_fill70_steer0.5.toml", [f"density_kg_m3={1357.0 * 0.5 / 0.7!r}"]),
    "brake10": "thesis/case2_T5_brake10.toml",
    "brake10_solid": "thesis/case2_T5_brake10_solid.toml",
    "brake30": "thesis/case2_T5_brake30.toml",
    "brake30_solid": "thesis/case2_T5_brake30_solid.toml",
}


def scenarios_dir(path: str | Path | None = None) -> Path:
    """The shipped ``scenarios/`` folder: given, in the current directory, or next to the package."""
    cands = [Path(path)] if path else [Path.cwd() / "scenarios", Path(__file__).resolve().parents[2] / "scenarios"]
    for c in cands:
        if (c / "thesis" / "case4_T3.toml").is_file():
            return c
    raise TankmjError("scenarios", f"no thesis scenarios in {', '.join(map(str, cands))}; run from the repository root "
                                   "or pass the scenarios folder")


# --- runs ----------------------------------------------------------------------------------------------------
def _job(args) -> dict:
    """One run (in a worker process): metrics plus what the comparisons need from its records."""
    path, overrides, log = args
    from ..sim.runner import run_one as run
    from ..sim.scenario import load_scenario

    scn = load_scenario(path, overrides)
    r = run(scn, out=log, records=True)
    rec = r.pop("records", None)
    out = {k: r[k] for k in ("scenario", "status", "message", "simulated_s", "wall_s", "layout", "metrics")}
    out["overrides"] = list(overrides)
    if rec is not None:
        t = rec["t"]
        from .. import metrics

        from .thesis_ref import dlf_map

        dlf = metrics.dlf(rec["fz"])
        names = metrics.WheelLayout.of(r["layout"]).wheel_names
        dmap = dlf_map(r["layout"])
        after = t >= BRAKE_START_S
        before = (t >= BRAKE_START_S - 0.5) & (t < BRAKE_START_S)
        trailer_outer = [names.index(dmap[k][0]) for k in OUTER]
        # the thesis's LTR: the semitrailer's axles (thesis_ref.THESIS_LTR)
        ltr_tr = metrics.ltr(rec["fz"], metrics.WheelLayout.of(r["layout"]).trailer_axles)
        out["derived"] = {
            "ltr_after_brake_peak": float(np.max(ltr_tr[after])) if after.any() else None,
            "dlf_outer_variation_after_brake": (float(np.max(np.ptp(dlf[after][:, trailer_outer], axis=0)))
                                                if after.sum() > 1 else None),
            "ay_tractor_before_brake_g": float(np.mean(rec["ay_tractor_g"][before])) if before.any() else None,
            "speed_before_brake_kmh": float(np.mean(rec["speed_kmh"][before])) if before.any() else None,
        }
        out["series"] = {"t": t[::5].tolist(), "ltr": ltr_tr[::5].tolist(), "ltr_vehicle": rec["ltr"][::5].tolist(),
                         **{n: dlf[::5, names.index(dmap[n][0])].tolist() for n in dmap}}
    return out


def run_many(jobs: list, workers: int | None = None, progress=None) -> list[dict]:
    """Run (scenario path, overrides, log) jobs, in parallel processes when ``workers`` > 1
    (:func:`tankmj.procs.imap_unordered`: an interrupt stops them at once); results in the jobs' order."""
    from .. import procs

    workers = workers or min(len(jobs), os.cpu_count() or 1)
    t0 = time.perf_counter()
    out: list = [None] * len(jobs)
    for n, (i, r) in enumerate(procs.imap_unordered(_job, jobs, workers), start=1):
        out[i] = r
        if progress:
            el = time.perf_counter() - t0
            progress(f"  {n}/{len(jobs)} runs, {el:.0f} s, ETA {el / n * (len(jobs) - n):.0f} s")
    return out


# --- comparison 1: as stated ---------------------------------------------------------------------------------
def stated(scen_dir=None, workers=None, progress=None, ref=None) -> dict:
    ref = ref or reference()
    sd = scenarios_dir(scen_dir)
    labels = list(STATED)
    jobs = [(str(sd / v), [], None) if isinstance(v, str) else (str(sd / v[0]), list(v[1]), None)
            for v in (STATED[k] for k in labels)]
    runs = dict(zip(labels, run_many(jobs, workers, progress)))
    rows = []
    for t in TANKS:
        o = _ours(runs[t])
        th = printed(t, ref)
        rows.append({"tank": t, "status": runs[t]["status"], **{f"{k}_ours": o[k] for k in o},
                     **{f"{k}_thesis": th[k] for k in th}, **{f"{k}_saturated": saturated(o[k]) for k in DLF_MAP}})
    d = lambda k: runs[k]["derived"]  # noqa: E731
    ltr3, ltr5 = thesis_ltr(runs["T3"]["metrics"]), thesis_ltr(runs["T5"]["metrics"])
    claims = {
        "t5_lower_ltr_than_t3": {"holds": ltr5 < ltr3, "ours": f"T5 {ltr5:.3f} vs T3 {ltr3:.3f} ({(ltr3 - ltr5) / ltr3:.1%} lower)",
                                 "thesis": f"{ref['claims']['t5_lower_ltr_than_t3_percent']} % lower"},
        "fill_50_more_severe_than_70": _compare_claim(runs["fill50"], runs["fill70"], "50 %", "70 %"),
        "fill_50_more_severe_than_70_same_mass": _compare_claim(runs["fill50"], runs["fill70_same_mass"], "50 %",
                                                                "70 % at the same cargo mass"),
        "liquid_amplification_larger_at_50_than_70": _amplification_claim(runs),
        "liquid_more_severe_than_solid_after_braking": {
            "holds": d("brake10")["ltr_after_brake_peak"] > d("brake10_solid")["ltr_after_brake_peak"]
            and d("brake30")["ltr_after_brake_peak"] > d("brake30_solid")["ltr_after_brake_peak"],
            "ours": "LTR peak after braking, liquid vs solid: 10 psi {:.3f} vs {:.3f}, 30 psi {:.3f} vs {:.3f}".format(
                d("brake10")["ltr_after_brake_peak"], d("brake10_solid")["ltr_after_brake_peak"],
                d("brake30")["ltr_after_brake_peak"], d("brake30_solid")["ltr_after_brake_peak"]),
            "thesis": "liquid more severe than the equivalent solid after braking"},
        "higher_brake_pressure_larger_dlf_variation": {
            "holds": d("brake30")["dlf_outer_variation_after_brake"] > d("brake10")["dlf_outer_variation_after_brake"],
            "ours": "trailer outer DLF range after braking: 30 psi {:.3f}, 10 psi {:.3f}".format(
                d("brake30")["dlf_outer_variation_after_brake"], d("brake10")["dlf_outer_variation_after_brake"]),
            "thesis": "30 psi gives the larger DLF variation"},
    }
    u = 80 / 3.6
    L = 5.88  # the tractor wheelbase of Table 5.1 (front axle to the tandem centre)
    san = {
        "neutral_steer_ay_g": u**2 * math.radians(0.5) / L / G,
        "ours_ay_tractor_g": d("T3")["ay_tractor_before_brake_g"],
        "speed_before_brake_kmh": d("T3")["speed_before_brake_kmh"],
        "ltr_peak": ltr3,
        "ltr_peak_step_input": thesis_ltr(runs["T3_step"]["metrics"]),
        "ltr_peak_1deg": thesis_ltr(runs["T3_1deg"]["metrics"]),
        "ay_trailer_peak_g": runs["T3"]["metrics"]["ay_trailer_peak_g"],
    }
    return {"rows": rows, "claims": claims, "sanity": san, "runs": runs}


def _amplification_claim(runs: dict) -> dict:
    """The liquid's effect itself: LTR peak of liquid over the equivalent solid cargo, 50 % against 70 %."""
    amp = {f: thesis_ltr(runs[f"fill{f}"]["metrics"]) / thesis_ltr(runs[f"fill{f}_solid"]["metrics"]) - 1 for f in (50, 70)}
    return {"holds": amp[50] > amp[70], "ours": f"liquid over solid LTR peak: 50 % {amp[50]:+.1%}, 70 % {amp[70]:+.1%}",
            "thesis": "(our reading of why 50 % is more severe: the sloshing, Fig. 5.12)", "amplification": amp}


def _compare_claim(a: dict, b: dict, la: str, lb: str) -> dict:
    """'a more severe than b': a larger LTR peak and a larger trailer outer DLF peak."""
    oa, ob = _ours(a), _ours(b)
    holds = oa["ltr_peak"] > ob["ltr_peak"] and max(oa[k] for k in OUTER) > max(ob[k] for k in OUTER)
    return {"holds": holds, "ours": f"LTR peak {la} {oa['ltr_peak']:.3f} vs {lb} {ob['ltr_peak']:.3f}; trailer outer DLF "
                                    f"{max(oa[k] for k in OUTER):.3f} vs {max(ob[k] for k in OUTER):.3f}",
            "thesis": f"{la} more severe than {lb}"}


# --- comparison 2: calibrated steer ------------------------------------------------------------------------------
def calibrate(scen_dir=None, target=None, bracket=(1.0, 4.0), xtol=1e-3, progress=None, ref=None) -> dict:
    """The steer amplitude (deg) at which T3's trailer LTR peak (the thesis's measure, :data:`THESIS_LTR`) equals
    the thesis's, by Brent's method."""
    from scipy.optimize import brentq

    ref = ref or reference()
    target = ref["ltr_peak"]["T3"] if target is None else target
    path = str(scenarios_dir(scen_dir) / STATED["T3"])
    evals = []

    def f(a):
        r = _job((path, [f"{STEER_KEY}={a!r}", *CAL_OVERRIDES], None))
        ltr = thesis_ltr(r["metrics"])
        evals.append({"amplitude_deg": a, "ltr_peak": ltr, "status": r["status"]})
        if progress:
            progress(f"  steer {a:.4f} deg: T3 trailer LTR peak {ltr:.4f} ({r['status']})")
        return ltr - target

    a = brentq(f, *bracket, xtol=xtol)
    return {"amplitude_deg": a, "target_ltr": target, "method": f"scipy brentq on {bracket} deg, xtol {xtol} deg",
            "evaluations": evals, "date": date.today().isoformat()}


def write_calibration(cal: dict, path: Path) -> None:
    packaged = Path(path).resolve() == (Path(__file__).resolve().parents[1] / "data" / CAL_FILE)
    head = (["# The calibrated steer of the validation: the packaged default, read unless `tankmj validate --calibration PATH` "
             "names another",
             "# (in a source checkout, `tankmj validate --recalibrate --calibration tankmj/data/validation_calibration.toml` "
             "rewrites it)."] if packaged else
            ["# The calibrated steer of the validation, written by tankmj validate --recalibrate (read it with --calibration PATH)."])
    lines = [*head,
             "# One scalar: the front-wheel ramp-step amplitude at which T3's trailer LTR peak (the thesis's measure) in case 4",
             "# equals the thesis's.",
             "[calibration]",
             f"amplitude_deg = {cal['amplitude_deg']!r}",
             f"target_ltr = {cal['target_ltr']!r}",
             f"method = {cal['method']!r}",
             f"date = {cal['date']!r}",
             f"measure = {THESIS_LTR!r}",
             "evaluations = [  # T3's trailer LTR peak at each amplitude Brent tried",
             *[f"  {{amplitude_deg = {e['amplitude_deg']!r}, ltr_peak = {e['ltr_peak']!r}, status = \"{e['status']}\"}},"
               for e in cal["evaluations"]],
             "]",
             'source = "found by root-finding on the case-4 T3 scenario (scenarios/thesis/case4_T3.toml)"']
    from ..io import atomic_write_text

    atomic_write_text(path, "\n".join(lines) + "\n")


def calibrated(amplitude_deg: float, scen_dir=None, workers=None, progress=None, ref=None) -> dict:
    ref = ref or reference()
    sd = scenarios_dir(scen_dir)
    runs = dict(zip(TANKS, run_many([(str(sd / STATED[t]), [f"{STEER_KEY}={amplitude_deg!r}", *CAL_OVERRIDES], None) for t in TANKS],
                                    workers, progress)))
    return {"amplitude_deg": amplitude_deg, **compare_calibrated(runs, ref), "runs": runs}


def compare_calibrated(runs: dict, ref: dict) -> dict:
    """Rows and checks of the calibrated comparison from the five tanks' results. An outer DLF of ours at
    its bound 0 or 2 (a lifted wheel, within :data:`SATURATION_TOL`) is flagged ``saturated`` and left out
    of the within-band tally: a saturated factor agrees with nothing (``outer_dlf_saturated`` lists them)."""
    rows = []
    for t in TANKS:
        o = _ours(runs[t])
        th = printed(t, ref)
        rows.append({"tank": t, "status": runs[t]["status"], **{f"{k}_ours": o[k] for k in o},
                     **{f"{k}_thesis": th[k] for k in th},
                     **{f"{k}_diff": (o[k] - th[k]) / th[k] for k in ("ltr_peak", *OUTER)},
                     **{f"{k}_saturated": saturated(o[k]) for k in DLF_MAP}})
    by = {r["tank"]: r for r in rows}
    red_ours = (by["T3"]["ltr_peak_ours"] - by["T5"]["ltr_peak_ours"]) / by["T3"]["ltr_peak_ours"]
    outer = {f"{t} {k}": {"ours": by[t][f"{k}_ours"], "thesis": by[t][f"{k}_thesis"], "diff": by[t][f"{k}_diff"],
                          "saturated": by[t][f"{k}_saturated"]} for t in TANKS for k in OUTER}
    checks = {
        "ltr_within_15pct": {t: abs(by[t]["ltr_peak_diff"]) <= LTR_BAND for t in TANKS if t != "T3"},
        "outer_dlf_within_10pct": {key: abs(c["diff"]) <= DLF_BAND for key, c in outer.items() if not c["saturated"]},
        "outer_dlf_saturated": [key for key, c in outer.items() if c["saturated"]],
        "outer_dlf": outer,
        "t5_ltr_reduction": {"ours": red_ours, "thesis": ref["claims"]["t5_lower_ltr_than_t3_percent"] / 100,
                             "holds": T5_REDUCTION_BAND[0] <= red_ours <= T5_REDUCTION_BAND[1]},
    }
    return {"rows": rows, "checks": checks}


# --- the command ------------------------------------------------------------------------------------------------
def validate(out: Path | None = None, workers=None, recalibrate=False, scen_dir=None, progress=None,
             calibration_path: Path | None = None) -> dict:
    """Both comparisons. The calibrated steer is read from ``calibration_path`` (else the packaged
    default); ``recalibrate`` finds it again and writes it to ``calibration_path``, else to
    ``<out>/validation_calibration.toml`` (:func:`calibration_target`): never into the installed package."""
    ref = reference()
    if recalibrate:
        target = calibration_target(out, calibration_path)  # before the runs: a missing destination fails at once
    else:
        cal = calibration(calibration_path)  # before the runs too: a missing or broken file fails at once
    if progress:
        progress("comparison 1: the thesis's inputs as stated")
    s = stated(scen_dir, workers, progress, ref)
    if recalibrate:
        if progress:
            progress("calibrating the steer on T3's LTR peak")
        cal = calibrate(scen_dir, progress=progress, ref=ref)
        target.parent.mkdir(parents=True, exist_ok=True)
        write_calibration(cal, target)
        cal["file"] = str(target)
        if progress:
            progress(f"wrote the calibration to {target}")
    if progress:
        progress(f"comparison 2: the calibrated steer, {cal['amplitude_deg']:.4f} deg")
    c = calibrated(cal["amplitude_deg"], scen_dir, workers, progress, ref)
    result = {"stated": _strip(s), "calibration": {k: v for k, v in cal.items()}, "calibrated": _strip(c)}
    result["text"] = text_report(s, c, cal)
    if out is not None:
        result["files"] = [str(p) for p in write_doc(Path(out), s, c, cal, result["text"])]
    return result


def _strip(d: dict) -> dict:
    """The JSON-able summary (no time series)."""
    out = {k: v for k, v in d.items() if k != "runs"}
    out["runs"] = {k: {kk: vv for kk, vv in r.items() if kk != "series"} for k, r in d["runs"].items()}
    return out


def _pct(x):
    return f"{x:+.1%}"


def text_report(s: dict, c: dict, cal: dict) -> str:
    L = ["Comparison 1: the thesis's inputs as stated (0.5 deg ramp-step at 0 s, 10 psi at 4 s, 80 km/h, 50 %)",
         "(LTR: the trailer's, the thesis's measure; the whole vehicle's in docs/validation.md)",
         f"{'tank':5} {'LTR ours':>9} {'thesis':>7}  " + "  ".join(f"{n + ' ours':>11} {'thesis':>7}" for n in DLF_MAP)]
    for r in s["rows"]:
        L.append(f"{r['tank']:5} {r['ltr_peak_ours']:9.3f} {r['ltr_peak_thesis']:7.3f}  "
                 + "  ".join(f"{r[n + '_ours']:11.3f}{'*' if r.get(n + '_saturated') else ' '}{r[n + '_thesis']:7.3f}" for n in DLF_MAP))
    if any(r.get(n + "_saturated") for r in s["rows"] for n in DLF_MAP):
        L.append("  * saturated (wheel lifted): not a value that agrees with the thesis's")
    sa = s["sanity"]
    L.append(f"sanity: neutral-steer U^2 delta / L = {sa['neutral_steer_ay_g']:.3f} g; our tractor before braking "
             f"{sa['ours_ay_tractor_g']:.3f} g at {sa['speed_before_brake_kmh']:.1f} km/h")
    L.append("thesis claims on our model:")
    for k, v in s["claims"].items():
        L.append(f"  {'holds ' if v['holds'] else 'FAILS '} {k}: {v['ours']} (thesis: {v['thesis']})")
    L.append("")
    L.append(f"Comparison 2: steer calibrated to T3's trailer LTR peak: {cal['amplitude_deg']:.4f} deg")
    L.append(f"{'tank':5} {'status':15} {'LTR ours':>9} {'thesis':>7} {'diff':>7}  "
             + "  ".join(f"{n + ' ours':>11} {'thesis':>7} {'diff':>7}" for n in OUTER))
    for r in c["rows"]:
        L.append(f"{r['tank']:5} {r['status']:15} {r['ltr_peak_ours']:9.3f} {r['ltr_peak_thesis']:7.3f} {_pct(r['ltr_peak_diff']):>7}  "
                 + "  ".join(f"{r[n + '_ours']:11.3f} {r[n + '_thesis']:7.3f} "
                             + (f"{'saturated (wheel lifted)':>7}" if r.get(n + "_saturated") else f"{_pct(r[n + '_diff']):>7}")
                             for n in OUTER))
    ch = c["checks"]
    L.append("  LTR within 15 %: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in ch["ltr_within_15pct"].items()))
    L.append("  outer DLF within 10 %: " + (", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in ch["outer_dlf_within_10pct"].items())
                                            or "none compared"))
    if ch.get("outer_dlf_saturated"):
        L.append("  outer DLF saturated (wheel lifted), not counted: " + ", ".join(ch["outer_dlf_saturated"]))
    t5 = ch["t5_ltr_reduction"]
    L.append(f"  T5 LTR reduction against T3: ours {t5['ours']:.1%}, thesis {t5['thesis']:.2%}, "
             f"band {T5_REDUCTION_BAND[0]:.0%}-{T5_REDUCTION_BAND[1]:.0%}: {'yes' if t5['holds'] else 'NO'}")
    return "\n".join(L)
