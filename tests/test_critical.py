"""The critical-speed search (tankmj.sim.critical): the bisection as a state machine against known
thresholds, and a sweep's ``[critical_speed]`` table: one search per row, on the batch engine in rounds and
on the serial engine run after run, the same rows."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tankmj.errors import TankmjError
from tankmj.sim.critical import Search, max_runs
from tankmj.sweep import load_sweep, read_results, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def _result(failed: bool) -> dict:
    return {"status": "wheel_lift_off" if failed else "completed",
            "metrics": {"lift_off_wheel": "axle5_left" if failed else None, "lift_off_cause": "roll" if failed else None}}


def _search(threshold, lo=20.0, hi=120.0, tol=0.5):
    s = Search(lo, hi, tol)
    while (v := s.next_speed()) is not None:
        s.record(v, _result(v >= threshold))
    return s


@pytest.mark.parametrize("threshold", [20.3, 47.0, 61.37, 119.9])
def test_search_brackets_a_known_threshold_to_its_tolerance(threshold):
    s = _search(threshold)
    r = s.result()
    lo, hi = r["bracket_kmh"]
    assert lo < threshold <= hi and hi - lo <= 0.5
    assert r["critical_speed_kmh"] == hi and len(r["runs"]) <= max_runs(20.0, 120.0, 0.5) == 10
    assert [x["speed_kmh"] for x in r["runs"][:2]] == [20.0, 120.0]  # the bracket's ends first
    m = s.metrics()
    assert m["critical_speed_kmh"] == hi and m["critical_bracket_lo_kmh"] == lo and m["critical_runs"] == len(r["runs"])
    assert m["critical_lift_off_wheel"] == "axle5_left" and m["critical_lift_off_cause"] == "roll"


def test_search_without_a_bracket_says_which_end():
    low = _search(10.0).result()
    assert low["critical_speed_kmh"] is None and low["bracket_kmh"] == [None, 20.0] and len(low["runs"]) == 1
    assert "already at 20" in low["note"]
    high = _search(math.inf).result()
    assert high["critical_speed_kmh"] is None and high["bracket_kmh"] == [120.0, None] and len(high["runs"]) == 2
    assert "up to 120" in high["note"] and "no wheel lifts" in high["note"]
    assert _search(math.inf).metrics()["critical_speed_kmh"] is None


@pytest.mark.parametrize("table,field", [('lo_kmh = 90\nhi_kmh = 80', "critical_speed.lo_kmh/hi_kmh"),
                                         ("tol_kmh = 0", "critical_speed.tol_kmh"),
                                         ("tol = 1", "critical_speed.tol"), ('lo_kmh = "slow"', "critical_speed.lo_kmh/hi_kmh")])
def test_bad_critical_speed_tables_are_one_line_errors(tmp_path, table, field):
    p = tmp_path / "s.toml"
    p.write_text(f'base = "{ROOT / "scenarios/standard/exit_ramp.toml"}"\n[critical_speed]\n{table}\n[axes]\nfill = [0.5]\n')
    with pytest.raises(TankmjError) as e:
        load_sweep(p)
    assert e.value.field == field


def test_the_speed_cannot_also_be_swept(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(f'base = "{ROOT / "scenarios/standard/exit_ramp.toml"}"\n[critical_speed]\n[axes]\nspeed_kmh = [50, 60]\n')
    with pytest.raises(TankmjError, match="critical-speed search's own variable") as e:
        load_sweep(p)
    assert e.value.field == "axes.speed_kmh"


def test_critical_speed_sweep_batch_rounds_give_the_serial_rows(tmp_path):
    """Two searches (solid cargo at two fills) on the exit ramp, a coarse bracket (5 runs each): the batch
    engine's rounds and the serial engine's run-after-run give the same critical speeds and runs, and the
    heavier load has the lower critical speed."""
    p = tmp_path / "s.toml"
    p.write_text(f'name = "crit"\nbase = "{ROOT / "scenarios/standard/exit_ramp.toml"}"\n[set]\ncargo = "solid"\n'
                 "[critical_speed]\nlo_kmh = 40\nhi_kmh = 88\ntol_kmh = 6\n[axes]\nfill = [0.3, 0.7]\n")
    rows = {}
    for engine in ("batch", "serial"):
        res = run_sweep(p, tmp_path / engine, engine=engine, workers=1, progress=False)
        assert res["complete"]
        rows[engine] = {r["run_id"]: r for r in read_results(tmp_path / engine)}
    keys = ("status", "critical_speed_kmh", "critical_bracket_lo_kmh", "critical_runs", "critical_lift_off_wheel",
            "critical_lift_off_cause")
    for rid in ("r0000", "r0001"):
        assert {k: rows["batch"][rid][k] for k in keys} == {k: rows["serial"][rid][k] for k in keys}
        assert int(rows["batch"][rid]["critical_runs"]) == max_runs(40, 88, 6) == 5
    v30, v70 = (float(rows["batch"][r]["critical_speed_kmh"]) for r in ("r0000", "r0001"))
    assert 40 < v70 < v30 <= 88
    # the same folder with another bracket: refused before any run (its rows are of the other searches)
    p.write_text(p.read_text().replace("tol_kmh = 6", "tol_kmh = 3"))
    with pytest.raises(TankmjError, match=r"changed \[critical_speed\]"):
        run_sweep(p, tmp_path / "batch", engine="batch", workers=1, progress=False)


def test_the_shipped_critical_speed_sweep_plans():
    from tankmj.sweep import plan

    s = load_sweep(ROOT / "scenarios/sweeps/exit_ramp_critical_speeds.toml")
    assert s.critical == {"lo_kmh": 30.0, "hi_kmh": 110.0, "tol_kmh": 0.5} and len(s.runs) == 10
    jobs = plan(s)
    assert not any(j["error"] for j in jobs) and all(j["critical"] == s.critical for j in jobs)


def test_the_shipped_iso3888_2_search_plans():
    from tankmj.sweep import plan

    s = load_sweep(ROOT / "scenarios/sweeps/iso3888_2_first_cone.toml")
    assert s.critical == {"lo_kmh": 10.0, "hi_kmh": 60.0, "tol_kmh": 1.0} and len(s.runs) == 6
    assert not any(j["error"] for j in plan(s))
