"""Figures and peak tables read back from MCAP run logs (tankmj.report.runplots), and the Foxglove layout."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tankmj.errors import TankmjError
from tankmj.log import RunLog, read_run, read_timeseries
from tankmj.report.runplots import compare, report
from tankmj.sim.derive import DRIVER_FIELDS, RSC_FIELDS
from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "thesis" / "case4_T3.toml"
LAYOUT = ROOT / "docs" / "foxglove" / "tankmj_layout.json"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """One short case-4 run (2 s of the manoeuvre) logged to MCAP."""
    path = tmp_path_factory.mktemp("runlog") / "case4_T3_short.mcap"
    res = run_one(load_scenario(SCENARIO, overrides=["duration_s=2"]), out=path)
    assert res["status"] == "completed"
    return path


def _is_png(p: Path) -> bool:
    return p.is_file() and p.stat().st_size > 10_000 and p.read_bytes()[:8] == PNG_MAGIC


def test_report_writes_figures_and_summary(log, tmp_path):
    out = tmp_path / "fig"  # created by report()
    res = report(log, out)
    files = [Path(f) for f in res["files"]]
    stem = log.stem
    for kind in ("inputs", "dlf", "ltr", "ay", "roll", "liquid", "liquid_moments"):
        p = out / f"{stem}_{kind}.png"
        assert p in files and _is_png(p), p
    s = res["summary"]
    assert json.loads((out / f"{stem}_summary.json").read_text()) == s
    md = (out / f"{stem}_summary.md").read_text()
    assert "LTR" in md and "axle4_right" in md

    # the peaks, read independently from the log (10 significant digits). The run's metrics are over its
    # 100 Hz records, the log's plot channels are at 50 Hz (the viewer's limit): a log peak is at most the
    # run's and within 0.002 of it (a DLF or LTR moves < 0.002 in 10 ms here)
    t, veh = read_timeseries(log, "/vehicle")
    assert s["metrics_source"] == "run"
    log_ltr = float(np.max(np.abs(veh["ltr"])))
    assert log_ltr <= s["ltr_peak"] + 1e-9 and s["ltr_peak"] == pytest.approx(log_ltr, abs=2e-3)
    assert s["ltr_peak_t_s"] == pytest.approx(float(t[np.argmax(veh["ltr"])]), abs=0.011)
    assert s["ltr_peak"] > 0.01  # the steer loads the right side within 2 s
    assert s["t_start_s"] == pytest.approx(t[0]) and s["t_end_s"] == pytest.approx(t[-1])
    assert s["ended_early"] is False
    assert s["speed_end_kmh"] == pytest.approx(veh["speed_kmh"][-1])
    assert s["ay_trailer_peak_g"] == pytest.approx(float(np.max(np.abs(veh["ay_trailer_g"]))))
    assert s["articulation_peak_deg"] == pytest.approx(float(np.max(np.abs(veh["articulation_deg"]))))
    _, wh = read_timeseries(log, "/wheels")
    assert set(s["dlf"]) == {k[4:] for k in wh if k.startswith("dlf_")}
    for ws, d in s["dlf"].items():
        assert d["max"] == pytest.approx(float(np.max(wh[f"dlf_{ws}"])), abs=2e-3)
        assert d["min"] == pytest.approx(float(np.min(wh[f"dlf_{ws}"])), abs=2e-3)
    _, liq = read_timeseries(log, "/liquid")
    assert set(s["liquid"]) == set(liq)  # every numeric field, present or added later
    assert s["liquid"]["cg_y_m"]["max"] == pytest.approx(float(np.max(liq["cg_y_m"])))
    # the liquid shift is the run's (from the static cg), not one from the first sample
    assert s["liquid_shift_peak_m"][1] == pytest.approx(float(np.max(np.abs(liq["shift_y_m"]))), rel=1e-9)


def test_report_peaks_are_the_runs_metrics(tmp_path):
    """The report's peak table holds the metrics the run computed for the same log, and a log without
    stored metrics gets the same numbers from the same functions (tankmj.sim.results) on its columns."""
    import tankmj.report.runplots as rp

    path = tmp_path / "lane.mcap"
    res = run_one(load_scenario(SCENARIO, overrides=["duration_s=2", "steer.amplitude_deg=2.0"]), out=path)
    m = res["metrics"]
    s = report(path, tmp_path / "fig")["summary"]
    assert s["metrics_source"] == "run"
    for k in ("ltr_peak", "ltr_trailer_peak", "ay_tractor_peak_g", "ay_trailer_peak_g", "rwa", "roll_tractor_peak_deg",
              "roll_trailer_peak_deg", "articulation_peak_deg", "speed_end_kmh", "liquid_shift_peak_m"):
        assert s[k] == m[k], k
    assert {ws: d["max"] for ws, d in s["dlf"].items()} == m["dlf_peak"]
    assert {ws: d["min"] for ws, d in s["dlf"].items()} == m["dlf_min"]
    row = compare([path], tmp_path / "cmp")["rows"][0]
    trailer = [f"axle{k}_{side}" for k in (4, 5) for side in ("left", "right")]
    assert {ws: row[f"dlf_max_{ws}"] for ws in trailer} == {ws: m["dlf_peak"][ws] for ws in trailer}
    assert row["ltr_peak"] == m["ltr_peak"] and row["liquid_dy_peak_m"] == m["liquid_shift_peak_m"][1]

    # the same log read as an old one (no stored metrics): recomputed by the same functions from the log's
    # 50 Hz columns (the run's metrics are over its 100 Hz records): peaks within what 10 ms moves them
    r = rp.load_run(path)
    del r.metadata["run_status"]["metrics"]
    s2 = rp.summarize(r)
    assert s2["metrics_source"] == "recomputed from the log"
    for k in ("ltr_peak", "ltr_trailer_peak", "ay_trailer_peak_g", "roll_trailer_peak_deg", "articulation_peak_deg"):
        assert s2[k] == pytest.approx(m[k], rel=5e-3, abs=2e-3), k
    for ws, v in m["dlf_peak"].items():
        assert s2["dlf"][ws]["max"] == pytest.approx(v, abs=2e-3)
    # (rwa by eqs. 5.1-5.3 is left out: its min-branch divides the units' smallest lateral accelerations,
    # ~1e-4 g at the start of this 2 s ramp, so it follows the sampling; rwa_j2179 is an RMS and does not)
    assert s2["metrics"]["rwa_j2179"] == pytest.approx(m["rwa_j2179"], rel=1e-2)


def test_wheel_units_come_from_the_logs_layout(log):
    """The report groups the wheel sets by the unit the log's layout names, not by an axle-number rule;
    a log without a layout (older) falls back to the thesis vehicle's rule."""
    import tankmj.report.runplots as rp

    r = rp.load_run(log)
    assert r.layout.unit_wheels("trailer") == ["axle4_left", "axle4_right", "axle5_left", "axle5_right"]
    # a layout that calls axle 3 the trailer's (as a log of another vehicle would): the grouping follows it
    r.metadata["tankmj"]["layout"] = json.dumps({"axle_names": [f"axle{k}" for k in range(1, 6)],
                                                 "axle_unit": ["tractor", "tractor", "trailer", "trailer", "trailer"]})
    r._layout = None
    g = rp._group_sets(r, r.wheel_sets())
    assert g[("trailer", "left")] == ["axle3_left", "axle4_left", "axle5_left"]
    assert rp.trailer_sets([r])[:2] == ["axle3_left", "axle3_right"]
    del r.metadata["tankmj"]["layout"]
    r._layout = None
    assert r.layout.axle_unit == ["tractor"] * 3 + ["trailer"] * 2


def test_compare_two_logs(log, tmp_path):
    other = tmp_path / "copy_of_run.mcap"
    shutil.copy(log, other)
    res = compare([log, other], tmp_path / "cmp")
    for name in ("compare_ltr", "compare_dlf_trailer", "compare_ay_trailer", "compare_liquid_y"):
        assert _is_png(tmp_path / "cmp" / f"{name}.png")
    with open(tmp_path / "cmp" / "compare_peaks.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and len(res["rows"]) == 2
    # the same scenario twice: the default labels still tell the runs apart
    assert rows[0]["label"] != rows[1]["label"]
    assert float(rows[0]["ltr_peak"]) == pytest.approx(float(rows[1]["ltr_peak"]))
    md = (tmp_path / "cmp" / "compare_peaks.md").read_text()
    assert sum(line.startswith("| ") for line in md.splitlines()) == 3  # header + two rows

    res = compare([log, other], tmp_path / "cmp2", labels=["T3", "T3 again"])
    assert [r["label"] for r in res["rows"]] == ["T3", "T3 again"]
    with pytest.raises(TankmjError) as e:
        compare([log, other], tmp_path / "cmp3", labels=["just one"])
    assert e.value.field == "labels"


def test_errors_name_the_file(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("this is not an MCAP file\n")
    with pytest.raises(TankmjError) as e:
        report(bad, tmp_path / "out")
    assert str(bad) in str(e.value)
    missing = tmp_path / "nothing_here.mcap"
    with pytest.raises(TankmjError) as e:
        report(missing, tmp_path / "out")
    assert str(missing) in str(e.value)
    with pytest.raises(TankmjError):
        compare([missing], tmp_path / "out")
    with pytest.raises(TankmjError) as e:
        compare([], tmp_path / "out")
    assert e.value.field == "mcap_paths"


def test_foreign_mcap_is_an_error(tmp_path):
    """An MCAP file that RunLog wrote but without the vehicle channels is not a run log."""
    p = tmp_path / "other.mcap"
    with RunLog(p, metadata={"scenario": "x"}) as lg:
        lg.timeseries("/something", 0.0, {"a": 1.0})
    with pytest.raises(TankmjError) as e:
        report(p, tmp_path / "out")
    assert str(p) in str(e.value) and "/vehicle" in str(e.value)


def test_moment_fields_added_later_are_plotted(tmp_path):
    """A /liquid channel with extra numeric fields (e.g. moments) and a /vehicle without some signals."""
    p = tmp_path / "synthetic.mcap"
    with RunLog(p, metadata={"scenario": {"name": "synthetic", "duration_s": 1.0}}) as lg:
        for i in range(101):
            t = i * 0.01
            lg.timeseries("/vehicle", t, {"speed_kmh": 50.0, "steer_deg": 0.5, "ltr": 0.1 * np.sin(3 * t)})
            lg.timeseries("/liquid", t, {"cg_x_m": 0.1 * t, "cg_y_m": -0.02 * t, "cg_z_m": 0.6,
                                         "Mx_Nm": 1e3 * t, "My_Nm": -2e3 * t, "Ixx_kgm2": 1e4})
    res = report(p, tmp_path / "out")
    assert _is_png(tmp_path / "out" / "synthetic_liquid_moments.png")
    s = res["summary"]
    assert s["scenario"] == "synthetic"
    assert s["liquid"]["Mx_Nm"]["max"] == pytest.approx(1e3)
    assert s["ay_tractor_peak_g"] is None and s["dlf"] == {}  # not in the log: left out, no failure
    assert s["ltr_peak"] == pytest.approx(0.1, abs=1e-3)


def test_foxglove_layout_matches_the_log(log):
    layout = json.loads(LAYOUT.read_text())
    cfg = layout["configById"]

    def panels(node):
        if isinstance(node, str):
            return [node]
        return panels(node["first"]) + panels(node["second"])

    ids = panels(layout["layout"])
    assert sorted(ids) == sorted(cfg)
    runs = read_run(log)
    fields = {topic: set(msgs[0][1]) for topic, msgs in runs.items()}
    frames = {tf["child_frame_id"] for tf in runs["/tf"][0][1]["transforms"]} | {
        tf["parent_frame_id"] for tf in runs["/tf"][0][1]["transforms"]}
    three = [cfg[i] for i in ids if i.startswith("3D!")]
    assert len(three) == 1
    assert three[0]["followTf"] in frames
    assert set(three[0]["topics"]) <= set(runs)
    assert {"/scene", "/scene/static", "/scene/wheels"} <= set(three[0]["topics"])
    # titles under both viewers' keys (Lichtblick reads lichtblickPanelTitle, Foxglove foxglovePanelTitle)
    for i in ids:
        assert cfg[i]["foxglovePanelTitle"] == cfg[i]["lichtblickPanelTitle"] != "", i
    paths = [p["value"] for i in ids if i.startswith("Plot!") for p in cfg[i]["paths"]]
    assert {"/vehicle.ltr", "/wheels.dlf_axle4_left", "/wheels.dlf_axle5_right", "/liquid.shift_y_m",
            "/vehicle.steer_deg", "/vehicle.chamber_pressure_kPa", "/vehicle.speed_kmh",
            "/vehicle.articulation_deg", "/vehicle.roll_trailer_deg"} <= set(paths)
    closed_loop = set(DRIVER_FIELDS + RSC_FIELDS)  # in the /vehicle rows of a run with a driver / an RSC only
    assert {"/vehicle.path_error_m", "/vehicle.rsc_pressure_kPa"} <= set(paths)
    for value in paths:
        topic, field = value.split(".", 1)
        assert topic in runs and (field in fields[topic] or (topic == "/vehicle" and field in closed_loop)), value
