"""DLF, LTR and RAR on hand-made wheel loads (eqs. 5.1-5.5)."""

import math

import numpy as np
import pytest

from tankmj.metrics import WheelLayout, dlf, ltr, peaks, rar, wheel_names

THESIS = WheelLayout([f"axle{k}" for k in range(1, 6)], ["tractor"] * 3 + ["trailer"] * 2)


def test_rest_and_lift_off():
    fz = np.array([30.0, 30.0, 50.0, 50.0, 50.0, 50.0, 60.0, 60.0, 60.0, 60.0])
    np.testing.assert_allclose(dlf(fz), 1.0)
    assert ltr(fz) == 0.0
    # every inner (left) wheel lifted: outer DLF 2, inner 0, LTR 1
    lifted = fz.copy()
    lifted[1::2] *= 2
    lifted[0::2] = 0.0
    np.testing.assert_allclose(dlf(lifted)[1::2], 2.0)
    np.testing.assert_allclose(dlf(lifted)[0::2], 0.0)
    assert ltr(lifted) == pytest.approx(1.0)


def test_ltr_is_load_weighted():
    """A light axle fully transferred counts by its load, not as one of five equal ratios."""
    fz = np.array([0.0, 20.0, 50.0, 50.0, 50.0, 50.0, 60.0, 60.0, 60.0, 60.0])
    assert ltr(fz) == pytest.approx(20.0 / fz.sum())
    assert ltr(fz, axles=[0]) == pytest.approx(1.0)


def test_peaks_and_rar():
    t = np.linspace(0, 1, 101)
    left = 50 + 10 * np.sin(2 * np.pi * t)
    fz = np.tile(np.stack([left, 100 - left], 1), (1, 5))
    p = peaks(fz, THESIS)
    assert p["dlf_peak"]["axle1_left"] == pytest.approx(1.2, abs=1e-3)
    assert p["dlf_min"]["axle1_left"] == pytest.approx(0.8, abs=1e-3)
    assert p["ltr_peak"] == pytest.approx(0.2, abs=1e-3)
    ay1 = np.sin(2 * np.pi * t)
    assert rar(ay1, 1.5 * ay1) == pytest.approx(1.5)


def test_rar_counts_only_the_sides_the_tractor_took():
    """A one-sided manoeuvre (a left ramp-step): the ratio of the left peaks, not of the opposite side's
    round-off (main's 1.879 beside peaks of 0.143 and 0.173 for case 4: 1e-4-level minima divided); a lane
    change: both sides, the larger ratio."""
    t = np.linspace(0, 10, 1001)
    left = 0.143 * np.clip(t - 1, 0, 1)
    noise = 1e-5 * np.sin(37 * t)
    ay1, ay2 = left + noise, 0.173 / 0.143 * left + 3 * noise
    assert rar(ay1, ay2) == pytest.approx(ay2.max() / ay1.max(), rel=1e-12)
    assert rar(ay1, ay2) == pytest.approx(0.173 / 0.143, rel=1e-3)
    lane = 0.2 * np.sin(t)
    assert rar(lane, np.where(lane > 0, 1.3, 1.7) * lane) == pytest.approx(1.7)
    assert math.isnan(rar(np.zeros(5), np.ones(5)))


def test_layout_drives_the_names_and_the_trailer_axles():
    """A 3-axle tractor with a tri-axle semitrailer: six axles, the trailer's three from the layout."""
    lay = WheelLayout(["steer", "drive1", "drive2", "tri1", "tri2", "tri3"], ["tractor"] * 3 + ["trailer"] * 3)
    assert lay.wheel_names[:2] == ["steer_left", "steer_right"] and len(lay.wheel_names) == 12
    assert lay.trailer_axles == [3, 4, 5] and lay.unit_wheels("trailer") == wheel_names(["tri1", "tri2", "tri3"])
    fz = np.full((3, 12), 50.0)
    fz[1, 6:] = [0.0, 100.0, 20.0, 80.0, 50.0, 50.0]  # the trailer transfers at t1; the tractor never
    p = peaks(fz, lay)
    assert set(p["dlf_peak"]) == set(lay.wheel_names)
    assert p["dlf_peak"]["tri1_right"] == pytest.approx(2.0) and p["dlf_min"]["tri1_left"] == pytest.approx(0.0)
    assert p["ltr_trailer_peak"] == pytest.approx((100 + 60) / 300)  # the three trailer axles only
    assert p["ltr_peak"] == pytest.approx((100 + 60) / 600)
    assert p["dlf_trailer_peak"] == pytest.approx(2.0) and p["dlf_trailer_min"] == pytest.approx(0.0)
    # the thesis layout would read the same loads differently: the layout is not decoration
    with pytest.raises(ValueError):
        peaks(fz, THESIS)


def test_lift_off_and_the_two_rollover_values():
    """First lift-off: the unit from the layout, its |ay| there (lift-off value) and its largest |ay|
    up to the end of the run (the peak reached before roll-over), named apart."""
    from tankmj.sim.results import run_metrics

    t = np.arange(6) * 0.01
    fz = np.full((6, 10), 50.0)
    fz[3, 7] = 0.0  # axle4_right lifts at record 3
    fz[4:, 7] = 0.0
    col = {"ay_tractor_g": np.array([0.1, 0.2, 0.3, 0.35, 0.3, 0.2]),
           "ay_trailer_g": -np.array([0.1, 0.2, 0.3, 0.33, 0.40, 0.38])}
    m = run_metrics(t, col, {}, fz, None, THESIS)
    assert m["lift_off_wheel"] == "axle4_right" and m["lift_off_unit"] == "trailer"
    assert m["lift_off_t_s"] == pytest.approx(0.03)
    assert m["rollover_threshold_liftoff_g"] == pytest.approx(0.33)
    assert m["rollover_ay_peak_g"] == pytest.approx(0.40)
    assert m["rollover_threshold_g"] == m["rollover_threshold_liftoff_g"]  # the documented alias
    assert m["rollover_quasi_static"]
    # the same loads on a layout where axle 4 is the tractor's: the tractor's ay is read
    other = WheelLayout(THESIS.axle_names, ["tractor"] * 4 + ["trailer"])
    m2 = run_metrics(t, col, {}, fz, None, other)
    assert m2["lift_off_unit"] == "tractor" and m2["rollover_threshold_liftoff_g"] == pytest.approx(0.35)
    fz[:] = 50.0
    assert "lift_off_wheel" not in run_metrics(t, col, {}, fz, None, THESIS)


def test_lift_off_cause_tells_roll_from_pitch():
    """The load transfer that emptied the wheel: across its axle (roll: the other side gained what it lost)
    or between axles (pitch: both sides of the axle lost it, another axle gained it); mixed, the larger part."""
    from tankmj.sim.results import lift_off_cause, run_metrics

    t = np.arange(3) * 0.01
    base = np.full((3, 10), 40e3)
    roll = base.copy()
    roll[2, 8], roll[2, 9] = 0.0, 80e3  # axle5 left emptied, its right side took the load
    assert lift_off_cause(roll, 2, 8, THESIS) == "roll"
    assert run_metrics(t, {}, {}, roll, None, THESIS)["lift_off_cause"] == "roll"
    pitch = base.copy()
    pitch[2, 8], pitch[2, 9] = 0.0, 5e3  # both sides of axle 5 unloaded (axle 1 took it)
    pitch[2, 0:2] = 77.5e3
    assert lift_off_cause(pitch, 2, 8, THESIS) == "pitch"
    assert run_metrics(t, {}, {}, pitch, None, THESIS)["lift_off_cause"] == "pitch"
    # 25 kN of axle-mean loss and 15 kN across: pitch; 15 and 25: roll
    mixed = base.copy()
    mixed[2, 8], mixed[2, 9] = 0.0, 30e3  # mean 15 kN (-25 kN), the wheel 15 kN below the mean
    assert lift_off_cause(mixed, 2, 8, THESIS) == "pitch"
    mixed[2, 9] = 50e3  # mean 25 kN (-15 kN), the wheel 25 kN below it
    assert lift_off_cause(mixed, 2, 8, THESIS) == "roll"


def test_longest_locked_run_matches_a_record_by_record_count():
    """wheel_lock_max_s's run length (results._longest_run) against counting the records one by one."""
    from tankmj.sim.results import _longest_run

    def by_hand(flags):
        best = 0
        for w in range(flags.shape[1]):
            run = 0
            for x in flags[:, w]:
                run = run + 1 if x else 0
                best = max(best, run)
        return best

    rng = np.random.default_rng(7)
    for _ in range(200):
        flags = rng.random((int(rng.integers(0, 40)), int(rng.integers(1, 5)))) < rng.random()
        assert _longest_run(flags) == by_hand(flags)
    assert _longest_run(np.ones((5, 2), bool)) == 5 and _longest_run(np.zeros((0, 3), bool)) == 0
