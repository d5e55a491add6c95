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
    # far from the thesis's LTR: what docs/validation.md explains
    assert s["ltr_peak"] < 0.3 * REF["ltr_peak"]["T3"]


def test_every_stated_run_completes(stated):
    assert {r["status"] for r in stated["runs"].values()} == {"completed"}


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


def test_calibrated_front_trailer_axle_dlf_within_10_percent(calibrated):
    ok = {k: v for k, v in calibrated["checks"]["outer_dlf_within_10pct"].items() if k.endswith("DLF21")}
    assert all(ok.values()), ok


@pytest.mark.xfail(strict=True, reason="docs/validation.md: our trailer tandem's two axles carry the same transfer; "
                                       "the thesis prints the rear axle's DLF31 ~10 % below DLF21")
def test_calibrated_rear_trailer_axle_dlf_within_10_percent(calibrated):
    ok = {k: v for k, v in calibrated["checks"]["outer_dlf_within_10pct"].items() if k.endswith("DLF31")}
    assert all(ok.values()), ok


def test_calibrated_t5_ltr_reduction_in_band(calibrated):
    t5 = calibrated["checks"]["t5_ltr_reduction"]
    assert t5["holds"], t5


def test_validation_doc_is_written(stated, calibrated, tmp_path):
    from tankmj.report.validation_doc import write_doc

    cal = V.calibration()
    files = write_doc(tmp_path, stated, calibrated, cal, V.text_report(stated, calibrated, cal))
    md = (tmp_path / "validation.md").read_text()
    assert "Comparison 2" in md and f"{cal['amplitude_deg']:.4f}" in md
    for f in files:
        assert Path(f).stat().st_size > 1000
