"""``docs/validation.md`` and its plots, from the results of :mod:`tankmj.report.validate`.

Imports :mod:`tankmj.report.thesis_ref` only (the constants), never :mod:`tankmj.report.validate`,
which imports this module: no cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_write, atomic_write_text
from .thesis_ref import DLF_BAND, DLF_MAP, LTR_BAND, OUTER, SATURATION_TOL, T5_REDUCTION_BAND, TANKS, thesis_ltr

BRAKE_START_S = 4.0  # section 5.3: braking at t = 4 s (as tankmj.report.validate)
COLORS = {"T1": "tab:blue", "T2": "tab:orange", "T3": "tab:green", "T4": "tab:red", "T5": "tab:purple"}

def _trailer_share(ltr, dlf21):
    """How much of the total lateral load transfer the trailer's front axle carries: (DLF21 - 1) / LTR (1: as
    much as the whole vehicle's average)."""
    return (dlf21 - 1.0) / ltr


def _first_lift(c, tank, name="DLF21"):
    """(time, total LTR) when the trailer's outer DLF ``name`` first saturates in a calibrated run, or None."""
    ser = c["runs"][tank].get("series") if "runs" in c else None
    if not ser:
        return None
    for t, ltr, d in zip(ser["t"], ser["ltr"], ser[name]):
        if abs(d - 2.0) <= SATURATION_TOL:
            return t, ltr
    return None


def _fig(w=10, h=6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
    return path


def plot_peaks(s, c, path: Path) -> Path:
    fig = _fig(11, 5)
    ax1, ax2 = fig.subplots(1, 2)
    x = np.arange(len(TANKS))
    for ax, res, title in ((ax1, s, "inputs as stated (0.5 deg)"), (ax2, c, f"calibrated steer ({c['amplitude_deg']:.3f} deg)")):
        ours = [r["ltr_peak_ours"] for r in res["rows"]]
        th = [r["ltr_peak_thesis"] for r in res["rows"]]
        ax.bar(x - 0.2, th, 0.4, label="thesis (section 5.3.5)", color="0.6")
        ax.bar(x + 0.2, ours, 0.4, label="tankmj", color="tab:blue")
        for xi, v in zip(x, ours):
            ax.text(xi + 0.2, v + 0.01, f"{v:.3f}", ha="center", fontsize=8)
        ax.set_xticks(x, TANKS)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("LTR peak (-)")
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle("Peak load transfer ratio, case 4 (80 km/h, 50 % fill, 10 psi at 4 s)")
    fig.tight_layout()
    return _save(fig, path)


def plot_series(c, path: Path) -> Path:
    fig = _fig(11, 7)
    axs = fig.subplots(2, 1, sharex=True)
    for t in TANKS:
        ser = c["runs"][t]["series"]
        axs[0].plot(ser["t"], ser["ltr"], color=COLORS[t], label=t)
        axs[1].plot(ser["t"], ser["DLF21"], color=COLORS[t], label=f"{t} DLF21 (axle 4 outer)")
        axs[1].plot(ser["t"], ser["DLF31"], color=COLORS[t], ls="--", label=f"{t} DLF31 (axle 5 outer)")
    for ax in axs:
        ax.axvline(4.0, color="0.5", ls=":", lw=1)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("LTR (-)")
    axs[0].legend(ncol=5, fontsize=8, loc="lower right")
    axs[0].set_title(f"Calibrated steer {c['amplitude_deg']:.3f} deg ramp-step at 0 s, 10 psi braking at 4 s (dotted line)")
    axs[1].set_ylabel("DLF, trailer outer wheels (-)")
    axs[1].set_xlabel("time t (s)")
    axs[1].legend(ncol=2, fontsize=7, loc="lower right")
    fig.tight_layout()
    return _save(fig, path)


def plot_calibration(cal, path: Path) -> Path:
    ev = sorted(cal.get("evaluations", []), key=lambda e: e["amplitude_deg"])
    fig = _fig(8, 5)
    ax = fig.subplots()
    if ev:
        ax.plot([e["amplitude_deg"] for e in ev], [e["ltr_peak"] for e in ev], "o-", label="T3 trailer LTR peak (Brent evaluations)")
    ax.axhline(cal["target_ltr"], color="0.4", ls="--", label=f"thesis T3 LTR peak {cal['target_ltr']}")
    ax.axvline(cal["amplitude_deg"], color="tab:red", ls=":", label=f"calibrated {cal['amplitude_deg']:.3f} deg")
    ax.axvline(0.5, color="0.6", ls=":", label="stated 0.5 deg")
    ax.set_xlabel("front-wheel ramp-step amplitude (deg)")
    ax.set_ylabel("LTR peak (-)")
    ax.set_title("Calibrating the steer on T3 (case 4)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _dlf(r: dict, n: str) -> str:
    """Our DLF ``n`` of a row, marked when it is saturated (a lifted wheel)."""
    return f"{r[n + '_ours']:.3f}" + (" saturated (wheel lifted)" if r.get(n + "_saturated") else "")


def _row_md(cells):
    return "| " + " | ".join(cells) + " |"


def write_doc(out: Path, s: dict, c: dict, cal: dict, text: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    fig_dir = out / "validation"
    fig_dir.mkdir(exist_ok=True)
    files = [plot_peaks(s, c, fig_dir / "ltr_peaks.png"), plot_series(c, fig_dir / "calibrated_series.png")]
    if cal.get("evaluations"):
        files.append(plot_calibration(cal, fig_dir / "calibration.png"))
    sa = s["sanity"]
    cl = s["claims"]
    by = {r["tank"]: r for r in c["rows"]}
    bys = {r["tank"]: r for r in s["rows"]}
    ns, oy = sa["neutral_steer_ay_g"], sa["ours_ay_tractor_g"]
    steer_word = ("understeers a little (tyre load sensitivity, the tandems' scrub), as a loaded tractor-semitrailer does"
                  if oy < ns else "oversteers (more lateral acceleration than a neutral-steer vehicle)")
    cal_run = c.get("runs", {}).get("T3", {}).get("derived", {}) if "runs" in c else {}
    ay_cal = cal_run.get("ay_tractor_before_brake_g")
    L = ["# Validation against the thesis", "",
         "Generated by `tankmj validate --out docs/` (numbers and plots from this run; the prose explains them).",
         "Reference values are read from `thesis_results.toml` (the thesis's section 5.3.5 LTR peaks, Table 5.6).",
         "The vehicle is vehicle v2 (issue 10); what moved against vehicle v1 is in the last section.", "",
         "## Reading Table 5.6", "",
         "DLF2x is the semitrailer's front wheel set (our axle 4), DLF3x its rear wheel set (axle 5); x = 1 is the",
         "outer, loaded side and x = 2 the inner side, whose printed \"peak\" is its minimum (0.145 cannot be a",
         "maximum of a load factor that starts at 1). Section 5.3.2 calls the left side the outside, i.e. the",
         "thesis turns right; our steer is positive to the left (ISO 8855), so its outer side is our right:",
         "DLF21 = `axle4_right` peak, DLF22 = `axle4_left` minimum, DLF31 = `axle5_right` peak, DLF32 =",
         "`axle5_left` minimum. The thesis's own numbers support this: DLF21 + DLF22 = 2.07, close to the 2",
         "that the two sides of one axle sum to at any instant.", "",
         "## Sanity check of the stated input", "",
         f"At 80 km/h a 0.5 deg front-wheel angle on the 5.88 m tractor wheelbase gives, for a neutral-steer",
         f"vehicle, U² δ / L = **{ns:.3f} g**. Our tractor reaches **{oy:.3f} g** just before braking",
         f"(at {sa['speed_before_brake_kmh']:.1f} km/h; the steer is the road-wheel angle, held by the steering",
         f"servo): the combination {steer_word}. That lateral acceleration brings the trailer's LTR to",
         f"only **{sa['ltr_peak']:.3f}** (T3), against the thesis's 0.813 and its trailer DLFs of ~1.9"
         + (f", which in our model need {ay_cal:.2f} g (the tractor's lateral acceleration before braking at the calibrated steer)."
            if ay_cal is not None else "."),
         "What else the input could have been, measured on T3:", "",
         f"- the shape of the ramp-step: a true step (ramp 0 s) instead of our assumed 0.5 s ramp gives an LTR",
         f"  peak of {sa['ltr_peak_step_input']:.3f}: the transient overshoot is small, the shape cannot explain a",
         f"  factor of {0.813 / sa['ltr_peak_step_input']:.1f};",
         f"- the text's other reading, 1.0 deg: LTR peak {sa['ltr_peak_1deg']:.3f};",
         "- steering-system compliance would reduce the road-wheel angle, i.e. make the response smaller still;",
         "- a steering-wheel angle of 0.5 deg would be a road-wheel angle twenty times smaller.", "",
         "So the thesis's dynamic results cannot come from a 0.5 deg front-wheel angle at 80 km/h on this",
         f"vehicle; in our model they need about {cal['amplitude_deg']:.1f} deg (comparison 2). We do not know",
         "what the thesis's simulation really used; its figures print no lateral acceleration values.", "",
         "## Comparison 1: the inputs as stated", "",
         _row_md(["tank", "trailer LTR ours", "LTR thesis", "whole-vehicle LTR ours"] + [f"{n} ours | {n} thesis" for n in DLF_MAP]),
         _row_md(["---"] * (4 + 2 * len(DLF_MAP)))]
    for r in s["rows"]:
        L.append(_row_md([r["tank"], f"{r['ltr_peak_ours']:.3f}", f"{r['ltr_peak_thesis']:.3f}",
                          f"{r['ltr_vehicle_peak_ours']:.3f}" if r.get("ltr_vehicle_peak_ours") is not None else ""]
                         + [f"{_dlf(r, n)} | {r[n + '_thesis']:.3f}" for n in DLF_MAP]))
    L += ["", "The thesis's qualitative claims, evaluated on our model (the tests assert the ones that hold, and",
          "the physics behind those that do not):", ""]
    for k, v in cl.items():
        L.append(f"- **{k.replace('_', ' ')}**: {'holds' if v['holds'] else '**does not hold**'}. {v['ours']}. Thesis: {v['thesis']}.")
    short = {k: r for k, r in s.get("runs", {}).items() if r.get("status") != "completed"}
    if short:
        L += ["", "Stated runs that did not run their full time (a claim that uses them reads only what was simulated):", ""]
        for k, r in short.items():
            m = r.get("metrics", {})
            L.append(f"- `{k}` ({r['scenario']}): {r['status']}, {r.get('message', '')}"
                     + (f" ({m['lift_off_wheel']}, the {m.get('lift_off_unit', '')}'s)" if m.get("lift_off_wheel") else "")
                     + (f"; after the brakes at {BRAKE_START_S:g} s it covers only {m['lift_off_t_s'] - BRAKE_START_S:.2f} s"
                        if m.get("lift_off_t_s") and m["lift_off_t_s"] > BRAKE_START_S else "") + ".")
        if "brake30" in short:
            L += ["", "The 30 psi case lifts the inner rear trailer wheel in the brake step's transient: the liquid, a",
                  "kineto-static model, surges forward as fast as the deceleration builds, and the softer v2 suspension lets",
                  "the trailer's rear axle unload almost fully for a few tenths of a second (straight braking at 30 psi, in",
                  "`docs/standard_manoeuvres.md`, dips the same axle to a few % of its load before it settles at about a",
                  "third). The thesis plots this case to 12 s with no lift-off; its braking claims "
                  + ("hold" if all(cl[k]["holds"] for k in ("liquid_more_severe_than_solid_after_braking",
                                                            "higher_brake_pressure_larger_dlf_variation")) else "do not all hold")
                  + " here on the runs",
                  "as far as they go (the 30 psi DLF range includes the lifted wheel's), and a test (a strict expected",
                  "failure) records that this run stops."]
    amp = cl["liquid_amplification_larger_at_50_than_70"]["amplification"]
    f50, f70 = cl["fill_50_more_severe_than_70"], cl["fill_50_more_severe_than_70_same_mass"]
    ltr_of = lambda k: thesis_ltr(s["runs"][k]["metrics"]) if "runs" in s and k in s["runs"] else None  # noqa: E731
    l50, l70, l70m = ltr_of("fill50"), ltr_of("fill70"), ltr_of("fill70_same_mass")
    L += ["", "On the fill level: with the same tank and density, 70 % carries 40 % more cargo with a higher cg, so"]
    L += (["its LTR peak is higher than 50 %'s in our model, against the thesis."] if not f50["holds"] else
          ["yet 50 % comes out more severe in our model, as the thesis says."])
    L += [f"What is more severe at 50 % is the liquid's own contribution: over the equivalent solid cargo it raises the",
          f"LTR peak by {amp[50]:+.1%} at 50 % and by {amp[70]:+.1%} at 70 %"
          + (" (the lateral cg shift is larger at 50 %, as the thesis's Fig. 5.12 says)." if amp[50] > amp[70] else ".")]
    if l50 is not None and l70m is not None:
        gap = (l50 - l70m) / l70m
        L += [f"At the same cargo mass (70 % at 5/7 of the density) the two fills are close (LTR peak {l50:.3f} at 50 %,",
              f"{l70m:.3f} at 70 %, {gap:+.1%}): the taller liquid column offsets the smaller slosh, and the thesis's claim "
              + ("holds there, by a margin of the order of the model's own uncertainty (it is not asserted by a test)."
                 if f70["holds"] else "does not hold there either."),
              "The thesis does not say whether its comparison kept the mass."]
    L += ["", "## Comparison 2: the steer calibrated on T3", "",
          f"One scalar, the ramp-step amplitude, found by Brent's method so that T3's trailer LTR peak (the thesis's",
          f"measure: section 5.3.5 prints \"the maximum deflection values of the trailer\") equals 0.813:",
          f"**{cal['amplitude_deg']:.4f} deg** ({cal.get('method', '')}; read from",
          f"`{cal.get('file', 'tankmj/data/validation_calibration.toml')}`; `tankmj validate --recalibrate` writes a new one",
          "to `--calibration PATH` or `<out>/validation_calibration.toml`, never into the installed package). These runs go on",
          "through a wheel lift-off (the tyre force is then zero) so that the LTR peak is a continuous function of",
          "the input; a DLF of 0 / 2 in the table is a lifted inner wheel.", "",
          _row_md(["tank", "status", "trailer LTR ours", "thesis", "diff", "whole-vehicle LTR ours"]
                  + [f"{n} ours | thesis | diff" for n in OUTER]),
          _row_md(["---"] * (6 + 3 * len(OUTER)))]
    for r in c["rows"]:
        L.append(_row_md([r["tank"], r["status"], f"{r['ltr_peak_ours']:.3f}", f"{r['ltr_peak_thesis']:.3f}",
                          f"{r['ltr_peak_diff']:+.1%}", f"{r['ltr_vehicle_peak_ours']:.3f}"]
                         + [f"{_dlf(r, n)} | {r[n + '_thesis']:.3f} | "
                            + ("saturated (wheel lifted)" if r.get(n + "_saturated") else f"{r[n + '_diff']:+.1%}") for n in OUTER]))
    ch = c["checks"]
    t5 = ch["t5_ltr_reduction"]
    ltr_ok = [k for k, v in ch["ltr_within_15pct"].items() if v]
    ltr_no = [k for k, v in ch["ltr_within_15pct"].items() if not v]

    def tally(name):
        got = {k: v for k, v in ch["outer_dlf_within_10pct"].items() if k.endswith(name)}
        sat = [k.split()[0] for k in ch.get("outer_dlf_saturated", []) if k.endswith(name)]
        yes = [k.split()[0] for k, v in got.items() if v]
        return (f"{len(yes)} of {len(got)} compared" + (f" ({', '.join(yes)})" if yes else "")
                + (f"; saturated (wheel lifted), not counted: {', '.join(sat)}" if sat else ""))

    sat_tanks = sorted({k.split()[0] for k in ch.get("outer_dlf_saturated", [])})
    L += ["", f"- LTR peaks within {LTR_BAND:.0%} of the thesis's: {len(ltr_ok)} of {len(ch['ltr_within_15pct'])}"
          + (f" ({', '.join(ltr_ok)})" if ltr_ok else "") + (f"; outside: {', '.join(ltr_no)}" if ltr_no else "") + ".",
          f"- DLF21 (trailer front axle, outer) within {DLF_BAND:.0%}: {tally('DLF21')}.",
          f"- DLF31 (trailer rear axle, outer) within {DLF_BAND:.0%}: {tally('DLF31')}.",
          f"- A DLF of ours within {SATURATION_TOL:g} of 0 or 2 is a lifted wheel (eq. 5.4 saturates): it is",
          "  marked \"saturated (wheel lifted)\" and not counted as agreeing with the thesis's value.",
          f"- T5's LTR reduction against T3: ours {t5['ours']:.1%}, thesis {t5['thesis']:.2%} "
          f"(accepted band {T5_REDUCTION_BAND[0]:.0%}-{T5_REDUCTION_BAND[1]:.0%}): {'inside' if t5['holds'] else 'outside'}.", ""]
    # what differs: computed from the runs
    share = {t: _trailer_share(bys[t]["ltr_peak_ours"], bys[t]["DLF21_ours"]) for t in bys}
    share_th = {t: _trailer_share(bys[t]["ltr_peak_thesis"], bys[t]["DLF21_thesis"]) for t in bys}
    lifts = {t: _first_lift(c, t) for t in TANKS}
    lifted = [t for t in TANKS if lifts[t] is not None]
    t3 = by["T3"]
    L += ["**What differs, and why.**"]
    if sat_tanks:
        rng = [lifts[t][1] for t in lifted]
        L += [f"At the calibrated steer the trailer's inner wheels lift on {', '.join(sat_tanks)} (outer DLF saturated at 2),",
              (f"first at a total LTR of {min(rng):.2f}-{max(rng):.2f}, " if rng else "")
              + "while the thesis's inner DLFs at the same total LTR stay at 0.14-0.37 (Table 5.6): so no outer DLF of",
              "ours can be compared with Table 5.6's, and both DLF tests are strict expected failures pointing here. The cause is",
              "how the transfer is shared between the units: at the stated input, where nothing lifts, the trailer's front",
              f"axle carries (DLF21 - 1) / LTR = {share['T3']:.2f} times the vehicle's average transfer on T3 "
              f"(T1..T5 {min(share.values()):.2f}-{max(share.values()):.2f}),",
              f"against {share_th['T3']:.2f} in the thesis's printed numbers (T1..T5 {min(share_th.values()):.2f}-{max(share_th.values()):.2f}):",
              "in our model the tractor carries less of the transfer than the thesis's does, so the trailer reaches",
              (f"lift-off while the total LTR is still {min(rng):.2f}-{max(rng):.2f}. " if rng else "lift-off first. ")
              + "The thesis prints no tractor DLFs, so which unit differs",
              "cannot be checked."]
    same = abs(t3["DLF21_ours"] - t3["DLF31_ours"]) < 0.03 * t3["DLF21_ours"]
    b3 = bys["T3"]
    L += ["", f"The trailer's two tandem axles carry {'nearly the same transfer' if same else 'similar transfers'} in our model "
          f"(at the stated input on T3, DLF21 {b3['DLF21_ours']:.3f}, DLF31 {b3['DLF31_ours']:.3f}; calibrated "
          f"{t3['DLF21_ours']:.3f} and {t3['DLF31_ours']:.3f}):",
          "they have the same springs, roll-centre height and track, and the semitrailer is one rigid body. The thesis",
          f"prints a rear axle well below the front ({t3['DLF31_thesis']:.3f} against {t3['DLF21_thesis']:.3f} on T3), "
          f"a difference of {1 - t3['DLF31_thesis'] / t3['DLF21_thesis']:.0%} that our model",
          "has no mechanism for: a roll stiffness or roll-centre difference between axles 4 and 5 that Tables 5.4-5.5",
          "do not print, or pitch-plane effects in its equations that we do not reproduce. The LTR peaks and T5's",
          "reduction are asserted by the tests.", ""]
    L += _t5_front_axle(by)
    L += ["![LTR peaks](validation/ltr_peaks.png)", "",
          "![Calibrated runs](validation/calibrated_series.png)", ""]
    if cal.get("evaluations"):
        L += ["![Calibration](validation/calibration.png)", ""]
    L += _what_moved_measure(c, cal, by)
    L += ["## The same, as `tankmj validate` prints it", "", "```", text, "```", ""]
    md = out / "validation.md"
    atomic_write_text(md, "\n".join(L))
    return [md, *files]


def _t5_front_axle(by) -> list[str]:
    """The paragraph on T5's DLF21 at the calibrated steer: what part of its difference from Table 5.6 is the
    trailer's LTR and what part the front axle's share of the trailer's transfer, (DLF21 - 1) / trailer LTR."""
    r = by.get("T5")
    if r is None or not all(np.isfinite([r["DLF21_ours"], r["ltr_peak_ours"]])):
        return []
    k = {t: (by[t]["DLF21_ours"] - 1.0) / by[t]["ltr_peak_ours"] for t in by}
    k_th = {t: (by[t]["DLF21_thesis"] - 1.0) / by[t]["ltr_peak_thesis"] for t in by}
    rest = [t for t in by if t != "T5"]
    at_thesis_ltr = 1.0 + k["T5"] * r["ltr_peak_thesis"]
    return [f"**DLF21 on T5** ({r['DLF21_ours']:.3f} against the thesis's {r['DLF21_thesis']:.3f}, "
            f"{r['DLF21_ours'] / r['DLF21_thesis'] - 1:+.1%}: the one outer DLF outside the {DLF_BAND:.0%} band) has two "
            f"parts. At the T3 calibration our T5 trailer's LTR is {r['ltr_peak_ours']:.3f} against the thesis's "
            f"{r['ltr_peak_thesis']:.3f} ({r['ltr_peak_ours'] / r['ltr_peak_thesis'] - 1:+.1%}); and our trailer's front "
            f"axle carries (DLF21 - 1) / trailer LTR = {k['T5']:.3f} of the trailer's mean transfer on T5 "
            f"({min(k[t] for t in rest):.3f}-{max(k[t] for t in rest):.3f} on the other tanks), the thesis's "
            f"{k_th['T5']:.3f} on T5 ({min(k_th[t] for t in rest):.3f}-{max(k_th[t] for t in rest):.3f} on the others): "
            "T5 has the thesis's widest front/rear split, which our model has no mechanism for (above). With our share "
            f"at the thesis's T5 LTR, DLF21 would be {at_thesis_ltr:.3f} ({at_thesis_ltr / r['DLF21_thesis'] - 1:+.1%}); "
            "the rest is the split. The test of DLF21 within the band stays a strict expected failure on T5; DLF21 "
            "within 11 % on every tank is asserted.", ""]


WHOLE_VEHICLE_CAL = {"amplitude_deg": 2.3895697814338526,
                     "ltr": {"T1": 0.812, "T2": 0.808, "T3": 0.813, "T4": 0.817, "T5": 0.733}}


def _what_moved_measure(c, cal, by) -> list[str]:
    """The section 'What moved with the thesis's LTR measure': the calibration on the whole vehicle's LTR
    (:data:`WHOLE_VEHICLE_CAL`, every trailer's inner wheel lifted) beside this one on the trailer's."""
    L = ["## What moved with the thesis's LTR measure (issue 22)", "",
         "Until issue 22 the steer was calibrated on the whole vehicle's LTR (eq. 5.5 over all five axles), while",
         "section 5.3.5's figures are the trailer's. Calibrated on the whole vehicle's, the trailer carried more than",
         "the thesis's transfer and its inner wheels lifted on every tank (each outer DLF saturated at 2: no DLF",
         "could be compared). Calibrated on the trailer's, no wheel lifts and every outer DLF is a comparison. (The",
         "vehicle v1 -> v2 comparison of issue 10 is in this file's history, commit 65ca6b5.)", "",
         "| figure | whole-vehicle LTR calibration | trailer LTR calibration |", "| --- | --- | --- |",
         _row_md(["calibrated steer (deg)", f"{WHOLE_VEHICLE_CAL['amplitude_deg']:.4f}", f"{cal['amplitude_deg']:.4f}"])]
    for t in TANKS:
        r = by[t]
        L.append(_row_md([f"{t}: whole-vehicle LTR / trailer LTR / DLF21 / DLF31",
                          f"{WHOLE_VEHICLE_CAL['ltr'][t]:.3f} / - / 2.000 (lifted) / 2.000 (lifted)",
                          f"{r['ltr_vehicle_peak_ours']:.3f} / {r['ltr_peak_ours']:.3f} / {r['DLF21_ours']:.3f} / {r['DLF31_ours']:.3f}"]))
    return L + [""]
