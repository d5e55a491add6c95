"""Sweeps under faults (issue 11): interrupts, killed parents and workers, hung runs, full disks, edited
design files, huge ranges, hand-edited results, one bad run in a batch, strict JSON."""

from __future__ import annotations

import errno
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tankmj.errors import TankmjError
from tankmj.io import atomic_write_text, read_toml, strict_json
from tankmj.sweep import expand_axis, load_sweep, run_sweep
from tankmj.sweep import store as st

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "thesis" / "case4_T3.toml"
TINY_SET = f'base = "{BASE}"\n[set]\nduration_s = 0.3\nsettle_s = 0.2\ncargo = "solid"\n'


def _sweep(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _harness():
    spec = importlib.util.spec_from_file_location("sweep_faults", ROOT / "benchmarks" / "sweep_faults.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# --- size checks and the results file (no simulation) ------------------------------------------------


def test_huge_ranges_are_refused_before_expansion_and_duplicates_checked_linearly(tmp_path):
    t = time.perf_counter()
    with pytest.raises(TankmjError, match="more than 1000000"):
        expand_axis("fill", {"start": 0, "stop": 1, "num": 10**9})
    with pytest.raises(TankmjError, match="more than 1000000"):
        expand_axis("fill", {"start": 0, "stop": 1, "step": 1e-12})
    with pytest.raises(TankmjError, match="more than 1000000 runs"):
        load_sweep(_sweep(tmp_path, TINY_SET + "[axes]\nspeed_kmh = {start = 0, stop = 100, num = 2000}\n"
                                                "fill = {start = 0, stop = 1, num = 2000}\n"))
    assert len(expand_axis("speed_kmh", list(range(20000)))) == 20000
    with pytest.raises(TankmjError, match="appears twice"):
        expand_axis("speed_kmh", list(range(20000)) + [5])
    assert time.perf_counter() - t < 5


def test_empty_status_row_is_not_done_and_bad_csv_is_one_line(tmp_path):
    p = tmp_path / st.RESULTS
    p.write_text("run_id,status,message\nr0000,completed,\nr0001,,\nr0002,bogus,\n")
    assert set(st.Results(p, ["run_id", "status", "message"]).rows) == {"r0000"}
    p.write_bytes(b"run_id,status\nr0000,\xff\xfe\n")
    with pytest.raises(st.StoreError, match="not UTF-8"):
        st.Results(p, ["run_id", "status"])


def test_csv_write_on_a_full_disk_is_one_line_and_no_row(tmp_path, monkeypatch):
    res = st.Results(tmp_path / st.RESULTS, ["run_id", "status"])

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(st.os, "fsync", full)
    with pytest.raises(st.StoreError, match="No space left on device"):
        res.append({"run_id": "r0000", "status": "completed"})
    assert "r0000" not in res.rows


def test_io_one_toml_reader_and_atomic_writes(tmp_path):
    p = tmp_path / "a.toml"
    p.write_bytes(b"\xef\xbb\xbfx = 1\n")
    assert read_toml(p, "scenario") == {"x": 1}  # a UTF-8 BOM is fine
    p.write_text("x = [1,\n2")
    with pytest.raises(TankmjError) as e:
        read_toml(p, "scenario")
    assert "\n" not in str(e.value)
    with pytest.raises(TankmjError, match="is a folder"):
        atomic_write_text(tmp_path, "x", what="--mesh")
    (tmp_path / "f").write_text("")
    with pytest.raises(TankmjError, match="is a file, not a folder"):
        atomic_write_text(tmp_path / "f" / "x.stl", "x", what="--mesh")
    atomic_write_text(tmp_path / "ok.txt", "x")
    assert (tmp_path / "ok.txt").stat().st_mode & 0o044  # not 0600


def test_full_disk_or_read_only_output_is_one_line(tmp_path, monkeypatch):
    from tankmj.io import atomic_write

    def full(tmp):
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(TankmjError, match="--mesh: cannot write .*No space left on device"):
        atomic_write(tmp_path / "t.stl", full, what="--mesh")
    assert list(tmp_path.iterdir()) == []  # the temporary file went too
    p = _sweep(tmp_path, TINY_SET + "[axes]\nspeed_kmh = [60, 61]\n")

    def read_only(self, *a, **k):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(Path, "mkdir", read_only)
    with pytest.raises(TankmjError, match="out: cannot create the folder .*Read-only file system"):
        run_sweep(p, tmp_path / "ro" / "out", engine="serial", progress=False)


def test_strict_json_has_no_nan_or_infinity():
    text = strict_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}})

    def bad(tok):
        raise AssertionError(tok)

    obj = json.loads(text, parse_constant=bad)
    assert obj["a"] is None and obj["b"] == [1.0, None] and obj["null_reasons"]["b.1"] == "+infinity"


# --- environment failures, edited design files, killed and hung workers, batches ----------------------


def test_environment_failure_is_not_a_row_and_is_retried_on_resume(tmp_path, monkeypatch):
    import tankmj.sim.runner as run_mod

    def full_disk(scn, out=None, progress=None, **kw):
        if scn.speed_kmh > 61:
            raise OSError(errno.ENOSPC, "No space left on device")
        return {"status": "completed", "message": "", "simulated_s": 0.5, "wall_s": 0.01, "metrics": {}}

    monkeypatch.setattr(run_mod, "run_one", full_disk)
    p = _sweep(tmp_path, TINY_SET + "[axes]\nspeed_kmh = [60, 61, 62]\n")
    with pytest.raises(TankmjError, match="1 runs did not finish.*No space left"):
        run_sweep(p, tmp_path / "out", engine="serial", progress=False)
    assert [r["run_id"] for r in st.read_results(tmp_path / "out")] == ["r0000", "r0001"]
    monkeypatch.setattr(run_mod, "run_one", lambda scn, out=None, progress=None, **kw: {
        "status": "completed", "message": "", "simulated_s": 0.5, "wall_s": 0.01, "metrics": {}})
    res = run_sweep(p, tmp_path / "out", engine="serial", progress=False)
    assert res["complete"] and res["ran"] == 1


def test_design_file_edited_during_the_sweep_is_reported(tmp_path, monkeypatch):
    import tankmj.sim.runner as run_mod

    design = tmp_path / "tank.toml"
    shutil.copy(ROOT / "docs" / "examples" / "generic_design_vector.toml", design)
    calls = []

    def editing_run(scn, out=None, progress=None, **kw):
        calls.append(scn.speed_kmh)
        if len(calls) == 2:
            design.write_text(design.read_text() + "\n# edited\n")
        return {"status": "completed", "message": "", "simulated_s": 0.5, "wall_s": 0.01, "metrics": {}}

    monkeypatch.setattr(run_mod, "run_one", editing_run)
    p = _sweep(tmp_path, TINY_SET + 'tank = "tank.toml"\n[axes]\nspeed_kmh = [60, 61, 62, 63]\n')
    with pytest.raises(TankmjError, match="tank.toml changed during the sweep"):
        run_sweep(p, tmp_path / "out", engine="serial", progress=False)
    assert [r["run_id"] for r in st.read_results(tmp_path / "out")] == ["r0000"]  # the run that saw the edit: no row
    assert len(calls) == 2


def test_killed_worker_retried_then_failed_row_and_hung_run_timeout_row(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        from _sweep_fault_runners import die_hang_or_finish
    finally:
        sys.path.pop(0)
    p = _sweep(tmp_path, TINY_SET + "[axes]\nspeed_kmh = [60, 61, 62, 63]\n")
    t = time.perf_counter()
    res = run_sweep(p, tmp_path / "out", engine="processes", workers=2, progress=False, run_timeout_s=3,
                    runner=die_hang_or_finish)
    assert time.perf_counter() - t < 60
    rows = {r["run_id"]: r for r in st.read_results(tmp_path / "out")}
    assert res["complete"] and rows["r0000"]["status"] == rows["r0003"]["status"] == "completed"
    assert rows["r0001"]["status"] == "failed" and "died in this run 3 times" in rows["r0001"]["message"]
    assert rows["r0002"]["status"] == "timeout"


def test_one_bad_run_in_a_batch_is_only_its_own_row(tmp_path):
    (tmp_path / "bad.toml").write_text('name = "bad"\n[longitudinal]\nH_m = "tall"\n')
    p = _sweep(tmp_path, TINY_SET + '[axes]\ntank = ["T3", "bad.toml"]\n')
    res = run_sweep(p, tmp_path / "out", engine="batch", workers=1, progress=False)
    rows = {r["run_id"]: r for r in st.read_results(tmp_path / "out")}
    assert res["complete"] and rows["r0000"]["status"] == "completed"
    assert rows["r0001"]["status"] == "failed" and "H_m" in rows["r0001"]["message"]



def test_a_batch_stops_when_told_even_with_its_long_run_in_flight(tmp_path, monkeypatch):
    """The batch engine told to stop (``ctl.stop``, as an edited design file or a swallowed interrupt
    leaves it) at its first row: the runs in flight that end within ``grace_s`` are rows, the long one
    (600 s simulated, about ten seconds of stepping) is dropped then instead of being stepped to its end
    (without the check it was a row)."""
    from tankmj.sweep import engines, plan

    p = _sweep(tmp_path, TINY_SET.replace("duration_s = 0.3\n", 'brake = {kind = "none"}\n')
               + "[axes]\nduration_s = [0.3, 600.0, 0.4]\n")
    ctl = engines.Control(grace_s=0.5)
    got = []

    def on_result(r):
        got.append(r["run_id"])
        ctl.stop("told to stop")

    monkeypatch.setattr(engines, "BATCH_SIZE", 2)  # two slots: r0002 takes r0000's when it ends
    engines.batch(plan(load_sweep(p)), on_result, 1, ctl)
    assert got[0] == "r0000" and "r0001" not in got


def test_short_duration_and_bad_reference_volume_are_refused(tmp_path):
    from tankmj.sim.scenario import load_scenario
    from tankmj.tank.configs import load_design

    with pytest.raises(TankmjError, match="duration_s"):
        load_scenario(BASE, ["duration_s=1e-5"])
    text = (ROOT / "docs" / "examples" / "generic_design_vector.toml").read_text()
    d = tmp_path / "t.toml"
    d.write_text("reference_volume_m3 = -1\n" + text)
    with pytest.raises(TankmjError, match="reference_volume_m3"):
        load_design(d)
    d.write_text('roll = "circular"\n' + text.split("[roll]")[0])
    with pytest.raises(TankmjError, match="roll: must be a table"):
        load_design(d)


def test_overload_at_rest_is_its_own_status_without_a_threshold():
    from tankmj.sim.overload import apply_overload
    from tankmj.sim.scenario import load_scenario

    scn = load_scenario(BASE)  # steer ramp from t = 0
    lifted = {"status": "wheel_lift_off", "message": "a wheel lifted off at t = 0.00 s", "metrics": {
        "lift_off_t_s": 0.001, "lift_off_wheel": "axle4_left", "rollover_threshold_g": 0.07,
        "rollover_quasi_static": True, "ltr_peak": 1.0}}
    res = apply_overload(scn, lifted)
    assert res["status"] == "overloaded" and "overloaded at rest" in res["message"]
    assert "rollover_threshold_g" not in res["metrics"] and res["metrics"]["ltr_peak"] == 1.0
    during = {**lifted, "metrics": {**lifted["metrics"], "lift_off_t_s": 2.5}}
    assert apply_overload(scn, during)["status"] == "wheel_lift_off"


def test_python_api_type_errors_and_design_fields_are_one_clear_error(tmp_path):
    from tankmj.liquid.solve import LiquidSolver
    from tankmj.liquid.table import LiquidTable
    from tankmj.tank.configs import load_design, resolve

    with pytest.raises(TankmjError, match="tank: must be a Tank"):
        LiquidSolver("T3")
    with pytest.raises(TankmjError, match="solver: must be a LiquidSolver"):
        LiquidTable(resolve("T3"), 0.5)
    for kw in ({"n_check": 0}, {"max_nodes": 0}):
        with pytest.raises(TankmjError, match=next(iter(kw))):
            LiquidTable(LiquidSolver(resolve("T3")), 0.5, **kw)
    text = (ROOT / "docs" / "examples" / "generic_design_vector.toml").read_text()
    for old, new, field in (("H_m = 2.04", "H_m = 0", "longitudinal.H_m"), ("R2_m = 0.39", "R2_m = -0.39", "longitudinal.R2_m")):
        d = tmp_path / "d.toml"
        d.write_text(text.replace(old, new))
        with pytest.raises(TankmjError, match=field):
            load_design(d)


def test_table_lookup_refuses_a_body_force_that_does_not_point_down():
    import numpy as np

    from tankmj.liquid.table import LiquidTable

    tb = LiquidTable.__new__(LiquidTable)  # the check comes before any use of the grid
    for fz in (0.0, np.float64(0.0), 1.0, float("nan")):
        with pytest.raises(TankmjError, match="point down"):
            tb.lookup(0.0, 0.0, fz)
    with pytest.raises(TankmjError, match="point down"):
        tb.lookup_many(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.5]]))


# --- signals: a few trials of benchmarks/sweep_faults.py (it runs 21 for docs/sweeps.md) ----------


def test_interrupted_sweep_then_resume_loses_nothing_and_leaves_no_process(tmp_path):
    """Ctrl-C, then SIGTERM, then SIGKILL, each at 5 s into a --workers 2 sweep (resuming the one before),
    then a resume to the end: each command stops at once, no process is left, and every run has exactly
    one row with its own axis value (benchmarks/sweep_faults.py runs 21 random trials against a reference)."""
    h = _harness()
    sweep = h.write_sweep(tmp_path)
    for kind in ("int", "term", "kill"):
        rec = h.trial(kind, 5.0, sweep, tmp_path / "out", None, restart=kind == "int", resume=kind == "kill")
        assert rec["ok"], rec


def test_sigterm_on_run_finalises_the_log(tmp_path):
    out = tmp_path / "x.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "tankmj.cli", "run", str(BASE), "--out", str(out), "--set",
                          "cargo=solid", "--set", "duration_s=600", "--set", 'brake={kind="none"}'],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t_end = time.monotonic() + 90
    while not list(tmp_path.glob(".x.mcap*")) and time.monotonic() < t_end and p.poll() is None:
        time.sleep(0.1)  # until the log is being written (the simulation runs)
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 143, err  # 128 + SIGTERM, as a sweep (and every command) exits on it
    from tankmj.log import read_metadata

    assert out.is_file() and not list(tmp_path.glob(".x.mcap*"))
    assert read_metadata(out)["run_status"]["status"] == "interrupted"


def test_a_second_sweep_into_the_same_folder_at_once_is_refused(tmp_path):
    # the folder's lock (tankmj.io.FolderLock, as optimize's tables take theirs): refused before anything runs
    from tankmj.io import FolderLock

    sw = _sweep(tmp_path, f'name = "s"\nbase = "{BASE}"\n[set]\nduration_s = 0.5\n[axes]\nfill = [0.4]\n')
    out = tmp_path / "out"
    out.mkdir()
    with FolderLock(out / st.LOCK, "out", "held by the test"):
        with pytest.raises(TankmjError, match=r"^out: another sweep is writing to "):
            run_sweep(sw, out, engine="serial", progress=False)
    assert not (out / st.RESULTS).exists()
