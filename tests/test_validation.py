"""Comparisons with the thesis's dynamic results (section 5.3.5, Table 5.6): docs/validation.md explains them.

Reference numbers are read from tests/data/thesis_results.toml (the thesis's tables), never retyped.
The runs are the shipped thesis scenarios; two module fixtures run them once, in two processes.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tankmj.report import validate as V

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]
REF = V.reference(DATA / "thesis_results.toml")


@pytest.fixture(scope="module")
def stated():
    return V.stated(ROOT / "scenarios", workers=2, ref=REF)


@pytest.fixture(scope="module")
def calibrated():
    return V.calibrated(V.calibration()["amplitude_deg"], ROOT / "scenarios", workers=2, ref=REF)


def test_package_reference_is_the_test_reference():
    assert V.reference() == REF  # the package copy that `tankmj validate` reads is the same table


def test_table_5_6_inner_side_is_a_minimum():
    """Our reading: x = 2 is the inner side, whose printed peak is a minimum (the two sides sum to ~2)."""
    names = REF["dlf_peak"]["names"]
    for t in V.TANKS:
        d = dict(zip(names, REF["dlf_peak"][t]))
        assert d["DLF22"] < 1 < d["DLF21"] and d["DLF32"] < 1 < d["DLF31"]
        assert d["DLF21"] + d["DLF22"] == pytest.approx(2.0, abs=0.1)


def test_stated_input_gives_the_neutral_steer_lateral_acceleration(stated):
    """0.5 deg at 80 km/h: U^2 delta / L = 0.075 g; the loaded combination understeers a little."""
    s = stated["sanity"]
    assert s["neutral_steer_ay_g"] == pytest.approx((80 / 3.6) ** 2 * math.radians(0.5) / 5.88 / 9.80665)
    assert 0.7 * s["neutral_steer_ay_g"] < s["ours_ay_tractor_g"] < s["neutral_steer_ay_g"]
    # far from the thesis's LTR (the trailer's, measured 0.310 against 0.813; the whole vehicle's 0.20): what
    # docs/validation.md explains
    assert s["ltr_peak"] < 0.45 * REF["ltr_peak"]["T3"]


def test_every_stated_run_completes(stated):
    """Every stated run but case 2's 30 psi (below) runs its 12 s without a wheel lift or a roll-over."""
    assert {r["status"] for k, r in stated["runs"].items() if k != "brake30"} == {"completed"}


# Vehicle v2 (issue 10): T5 at 50 %, 0.5 deg, 30 psi at 4 s lifts the trailer's inner rear wheel (axle5_left) at
# 4.37 s, in the transient of the brake step, and the run ends there; v1 completed it. The thesis plots this case to
# 12 s (Figs. 5.6-5.9) with no lift-off. docs/validation.md says so beside the braking claims.
@pytest.mark.xfail(strict=True, reason="docs/validation.md: on vehicle v2 case 2 at 30 psi lifts axle5_left at 4.37 s "
                                       "(the trailer's rear axle unloads in the brake step's pitch transient)")
def test_case_2_at_30_psi_completes_like_the_thesis(stated):
    assert stated["runs"]["brake30"]["status"] == "completed"


def test_t5_lower_ltr_than_t3(stated):
    assert stated["claims"]["t5_lower_ltr_than_t3"]["holds"]


def test_liquid_more_severe_than_solid_after_braking(stated):
    assert stated["claims"]["liquid_more_severe_than_solid_after_braking"]["holds"]


def test_30_psi_larger_dlf_variation_than_10_psi(stated):
    assert stated["claims"]["higher_brake_pressure_larger_dlf_variation"]["holds"]


def test_liquid_effect_larger_at_50_than_at_70_percent(stated):
    """The physics behind the thesis's fill claim: the liquid's amplification over solid cargo (its slosh)."""
    assert stated["claims"]["liquid_amplification_larger_at_50_than_70"]["holds"]
    lat = {k: stated["runs"][k]["metrics"]["liquid_shift_peak_m"][1] for k in ("fill50", "fill70")}
    assert lat["fill50"] > lat["fill70"]  # the lateral cg shift is larger at 50 % (thesis Fig. 5.12)


@pytest.mark.xfail(strict=True, reason="docs/validation.md: at the same density 70 % carries 40 % more cargo with a "
                                       "higher cg, so its LTR peak is higher than 50 %'s in our model")
def test_thesis_claim_50_percent_more_severe_than_70(stated):
    assert stated["claims"]["fill_50_more_severe_than_70"]["holds"]


def test_calibration_is_reproduced(calibrated):
    """The recorded calibrated steer still gives T3 the thesis's LTR peak (the record matches the code)."""
    t3 = next(r for r in calibrated["rows"] if r["tank"] == "T3")
    assert t3["ltr_peak_ours"] == pytest.approx(REF["ltr_peak"]["T3"], abs=0.005)


def test_calibrated_ltr_peaks_within_15_percent(calibrated):
    assert all(calibrated["checks"]["ltr_within_15pct"].values()), calibrated["checks"]["ltr_within_15pct"]


def _outer_dlf_agrees(calibrated, name):
    """Table 5.6's outer DLF ``name`` within 10 % for every tank, each a value that can agree: a DLF
    saturated at 2 (the inner wheel lifted) agrees with nothing, so a saturated tank fails the claim
    (an empty comparison is not a pass)."""
    ch = calibrated["checks"]
    sat = [k for k in ch["outer_dlf_saturated"] if k.endswith(name)]
    ok = {k: v for k, v in ch["outer_dlf_within_10pct"].items() if k.endswith(name)}
    assert not sat, f"saturated (wheel lifted), no agreement possible: {sat}"
    assert len(ok) == len(V.TANKS) and all(ok.values()), ok


# The steer is calibrated on the trailer's LTR, the thesis's measure (section 5.3.5: "the maximum deflection values of
# the trailer"); calibrated on the whole vehicle's (before issue 22) every trailer's inner wheel lifted and no outer DLF
# could be compared. Now no wheel lifts: the DLFs are comparisons.
@pytest.mark.xfail(strict=True, reason="docs/validation.md: at the calibrated steer T5's DLF21 is 1.700 against the "
                                       "thesis's 1.902 (-10.6 %, the band 10 %); T1..T4 agree within 6.6-7.3 %")
def test_calibrated_front_trailer_axle_dlf_within_10_percent(calibrated):
    _outer_dlf_agrees(calibrated, "DLF21")


def test_calibrated_rear_trailer_axle_dlf_within_10_percent(calibrated):
    """DLF31 within 10 % on every tank (measured +6.6 to +9.2 %)."""
    _outer_dlf_agrees(calibrated, "DLF31")


def test_calibrated_front_trailer_axle_dlf_within_11_percent(calibrated):
    """DLF21 within 11 % on every tank, no wheel lifted: the tanks but T5 are inside the thesis band of 10 % (above),
    T5 at -10.6 %; this pins the comparison as it stands so that a change that moves it shows."""
    ch = calibrated["checks"]
    assert not [k for k in ch["outer_dlf_saturated"] if k.endswith("DLF21")]
    diffs = {k: c["diff"] for k, c in ch["outer_dlf"].items() if k.endswith("DLF21")}
    assert len(diffs) == len(V.TANKS) and all(abs(d) <= 0.11 for d in diffs.values()), diffs


def test_calibrated_ltrs_name_which_is_which(calibrated):
    """The calibrated rows carry the thesis's measure (the trailer's LTR) as ltr_peak and the whole vehicle's beside
    it; the trailer's is the larger (the tractor's axles carry less of the transfer)."""
    for r in calibrated["rows"]:
        assert math.isfinite(r["ltr_peak_ours"]) and r["ltr_vehicle_peak_ours"] < r["ltr_peak_ours"]
        assert r["ltr_peak_ours"] == pytest.approx(calibrated["runs"][r["tank"]]["metrics"]["ltr_trailer_peak"])


def test_calibrated_t5_ltr_reduction_in_band(calibrated):
    t5 = calibrated["checks"]["t5_ltr_reduction"]
    assert t5["holds"], t5


def test_validation_doc_is_written(stated, calibrated, tmp_path):
    from tankmj.report.validation_doc import write_doc

    cal = V.calibration()
    files = write_doc(tmp_path, stated, calibrated, cal, V.text_report(stated, calibrated, cal))
    md = (tmp_path / "validation.md").read_text()
    assert "Comparison 2" in md and f"{cal['amplitude_deg']:.4f}" in md
    # T5's DLF21 taken apart: at the thesis's T5 LTR with our front-axle share it would be inside the 10 % band
    t5 = next(r for r in calibrated["rows"] if r["tank"] == "T5")
    at_thesis_ltr = 1 + (t5["DLF21_ours"] - 1) / t5["ltr_peak_ours"] * t5["ltr_peak_thesis"]
    assert f"DLF21 would be {at_thesis_ltr:.3f}" in md and abs(at_thesis_ltr / t5["DLF21_thesis"] - 1) < 0.10
    for f in files:
        assert Path(f).stat().st_size > 1000


# --- fast parts: no simulation ------------------------------------------------------------------------------
def _synthetic_runs(lift: dict):
    """Five tanks' results from synthetic wheel-load series through the run's own metrics
    (tankmj.sim.results): ``lift[tank]`` is how far the inner (left) load of the trailer axles drops (1 =
    the wheel lifts: DLF 0 inside, 2 outside)."""
    import numpy as np

    from tankmj.metrics import WheelLayout
    from tankmj.sim.results import run_metrics

    lay = WheelLayout([f"axle{k}" for k in range(1, 6)], ["tractor"] * 3 + ["trailer"] * 2)
    runs = {}
    for t in V.TANKS:
        s = np.linspace(0, 1, 50)[:, None]
        fz = np.full((50, 10), 50.0)
        fz[:, 6::2] = 50.0 * (1 - lift[t] * s)  # trailer left (inner) sides
        fz[:, 7::2] = 50.0 * (1 + lift[t] * s)  # trailer right (outer) sides
        fz[:, 0:6:2], fz[:, 1:6:2] = 50.0 * (1 - 0.9 * s), 50.0 * (1 + 0.9 * s)
        m = run_metrics(np.arange(50) * 0.01, {}, {}, fz, None, lay)
        runs[t] = {"status": "completed", "layout": lay.as_dict(), "metrics": m}
    return runs


def test_saturated_dlf_is_flagged_and_not_counted_as_agreeing():
    """An outer DLF of 2.0 (the inner wheel lifted) is 4.6 % from the thesis's 1.912, 'within 10 %', yet it
    agrees with nothing: it must come out flagged and out of the tally."""
    runs = _synthetic_runs({"T1": 1.0, "T2": 0.9996, "T3": 0.95, "T4": 0.9, "T5": 0.9})
    assert runs["T1"]["metrics"]["dlf_peak"]["axle4_right"] == pytest.approx(2.0)
    c = V.compare_calibrated(runs, REF)
    by = {r["tank"]: r for r in c["rows"]}
    assert by["T1"]["DLF21_saturated"] and by["T2"]["DLF21_saturated"]  # 2.0 and 1.9996: within 1e-3 of 2
    assert by["T1"]["DLF22_saturated"]  # the inner side at 0
    assert not by["T3"]["DLF21_saturated"] and not by["T5"]["DLF31_saturated"]
    ch = c["checks"]
    assert set(ch["outer_dlf_saturated"]) == {"T1 DLF21", "T1 DLF31", "T2 DLF21", "T2 DLF31"}
    assert not set(ch["outer_dlf_saturated"]) & set(ch["outer_dlf_within_10pct"])
    assert ch["outer_dlf"]["T1 DLF21"]["saturated"] is True and abs(ch["outer_dlf"]["T1 DLF21"]["diff"]) < DLF_BAND_
    assert ch["outer_dlf_within_10pct"]["T3 DLF21"] is True  # 1.95 vs 1.912, counted
    s = {"rows": [], "claims": {}, "sanity": {"neutral_steer_ay_g": 0.075, "ours_ay_tractor_g": 0.07, "speed_before_brake_kmh": 80.0}}
    text = V.text_report(s, {"amplitude_deg": 2.9, **c}, {"amplitude_deg": 2.9})
    assert "saturated (wheel lifted), not counted: T1 DLF21, T1 DLF31, T2 DLF21, T2 DLF31" in text
    t1 = next(line for line in text.splitlines() if line.startswith("T1 "))
    assert "saturated (wheel lifted)" in t1 and "+4.6%" not in t1


DLF_BAND_ = V.DLF_BAND


def test_recalibrate_writes_to_the_out_folder_not_the_package(tmp_path, monkeypatch):
    """--recalibrate writes <out>/validation_calibration.toml (or --calibration PATH), the packaged default
    stays untouched, and the reader takes the written file by path."""
    from importlib import resources

    from tankmj.cli import main
    from tankmj.errors import TankmjError

    pkg = resources.files("tankmj.data").joinpath(V.CAL_FILE)
    before = pkg.read_bytes()
    assert V.calibration_target(tmp_path, None) == tmp_path / "validation_calibration.toml"
    assert V.calibration_target(tmp_path, tmp_path / "x.toml") == tmp_path / "x.toml"
    with pytest.raises(TankmjError):
        V.calibration_target(None, None)
    # the expensive parts mocked: what is tested is where the result goes
    cal = {"amplitude_deg": 2.5, "target_ltr": 0.813, "method": "mock", "date": "2026-01-01",
           "evaluations": [{"amplitude_deg": 2.5, "ltr_peak": 0.813, "status": "completed"}]}
    seen = {}
    monkeypatch.setattr(V, "stated", lambda *a, **k: {"runs": {}})
    monkeypatch.setattr(V, "calibrate", lambda *a, **k: dict(cal))
    monkeypatch.setattr(V, "calibrated", lambda amp, *a, **k: seen.setdefault("amp", amp) and {"runs": {}})
    monkeypatch.setattr(V, "text_report", lambda *a: "text")
    monkeypatch.setattr(V, "write_doc", lambda out, s, c, cal, text: [])
    res = V.validate(out=tmp_path / "docs", recalibrate=True)
    written = tmp_path / "docs" / "validation_calibration.toml"
    assert written.is_file() and res["calibration"]["file"] == str(written) and seen["amp"] == 2.5
    assert V.calibration(written)["amplitude_deg"] == 2.5 and V.calibration(written)["file"] == str(written)
    assert pkg.read_bytes() == before  # the package's file was not written
    assert V.calibration()["amplitude_deg"] != 2.5
    # with --calibration PATH it goes there; without a destination the command refuses in one line
    V.validate(out=None, recalibrate=True, calibration_path=tmp_path / "mine.toml")
    assert V.calibration(tmp_path / "mine.toml")["amplitude_deg"] == 2.5
    assert main(["validate", "--recalibrate"]) == 2
    assert pkg.read_bytes() == before


def test_validation_doc_does_not_import_validate():
    """validation_doc takes its constants from thesis_ref: no import cycle with validate."""
    import subprocess
    import sys

    code = ("import sys, tankmj.report.validation_doc; "
            "assert 'tankmj.report.validate' not in sys.modules, 'validation_doc imported validate'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
