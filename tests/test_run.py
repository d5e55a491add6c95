"""Scenario runs (groundwork for issue 4): static equilibrium, a steer, the MCAP log, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tankmj.cli import main
from tankmj.errors import TankmjError
from tankmj.log import read_metadata, read_run, read_timeseries
from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario

SCEN = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def static_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "static.mcap"
    res = run_one(load_scenario(SCEN / "static.toml", ["duration_s=1.0"]), out=out)
    return res, out


def test_static_equilibrium(static_run):
    res, _ = static_run
    assert res["status"] == "completed"
    m = res["metrics"]
    assert m["ltr_peak"] < 0.01  # issue 4: LTR below 0.01 on static.toml
    assert all(abs(v - 1) < 0.01 for v in m["dlf_peak"].values())  # every DLF = 1 within 0.01
    assert all(abs(v - 1) < 0.01 for v in m["dlf_min"].values())


def test_log_round_trip(static_run):
    res, out = static_run
    runs = read_run(out)
    assert {"/vehicle", "/wheels", "/liquid", "/tyres", "/tf", "/scene"} <= set(runs)
    frames = {tf["child_frame_id"] for tf in runs["/tf"][0][1]["transforms"]}
    assert {"tractor", "trailer", "tank", "liquid_cg"} <= frames
    t, f = read_timeseries(out, "/wheels")
    assert len(t) == len(runs["/vehicle"]) and len(t) >= 45  # 50 Hz: every 2nd 100 Hz record
    assert np.all(np.diff(t) <= 0.02 + 1e-9)
    # the log's wheel loads are a 50 Hz subsample of the run's records: never above the run's DLF figure
    dlf_max = max(np.max(f[k]) for k in f if k.startswith("dlf_"))
    peak = max(res["metrics"]["dlf_peak"].values())
    assert dlf_max <= peak + 1e-9 and dlf_max == pytest.approx(peak, abs=2e-3)
    meta = read_metadata(out)
    assert meta["run_status"]["status"] == "ok" and "scenario" in meta["tankmj"]
    # the layout and the run's own metrics are in the log (what the reports read back)
    import json

    lay = json.loads(meta["tankmj"]["layout"])
    assert lay == res["layout"] and len(lay["axle_names"]) == len(lay["axle_unit"])
    assert {f"dlf_{a}_{s}" for a in lay["axle_names"] for s in ("left", "right")} == {k for k in f if k.startswith("dlf_")}
    assert json.loads(meta["run_status"]["metrics"]) == json.loads(json.dumps(res["metrics"]))


def test_left_steer_loads_the_right_side():
    scn = load_scenario(SCEN / "thesis" / "case4_T3.toml", ["duration_s=3.0", "brake={kind='none'}"])
    res = run_one(scn)
    m = res["metrics"]
    assert res["status"] == "completed"
    # a left turn (positive steer) loads the outer, right, wheels of the trailer
    assert m["dlf_peak"]["axle4_right"] > 1.05 and m["dlf_min"]["axle4_left"] < 0.95
    # steady-state lateral acceleration ~ U^2 delta / L for a 0.5 deg front-wheel angle on 5.88 m: ~0.07 g
    assert 0.03 < m["ay_tractor_peak_g"] < 0.15


def test_bad_override_is_an_error():
    with pytest.raises(TankmjError) as e:
        load_scenario(SCEN / "static.toml", ["fill=1.5"])
    assert e.value.field == "fill"


def test_cli_run_json(capsys):
    import json

    assert main(["run", str(SCEN / "static.toml"), "--set", "duration_s=0.3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "completed" and "ltr_peak" in d["metrics"] and "speed_end_kmh" in d["metrics"]


def test_scene_free_surface_is_the_liquid_level(static_run):
    """The 3D scene's free surface at rest: a flat polygon at the static level whose area is the tank's
    horizontal section there (an independent cut of the mesh)."""
    from tankmj.liquid.solve import LiquidSolver
    from tankmj.tank.configs import config

    res, out = static_run
    scenes = read_run(out, ["/scene"])["/scene"]
    surf = [e for _, msg in scenes for e in msg["entities"] if e["id"] == "free_surface"]
    assert surf and all(s["frame_id"] == "tank" for s in surf)
    tri = surf[-1]["triangles"][0]
    P = np.array([[p["x"], p["y"], p["z"]] for p in tri["points"]])
    level = LiquidSolver(config("T3")).solve(0.5).level_m
    # a plane (the trailer stands pitched ~0.1 deg at rest, so it tilts slightly in the tank frame)
    A = np.c_[P[:, :2], np.ones(len(P))]
    coef, *_ = np.linalg.lstsq(A, P[:, 2], rcond=None)
    assert np.abs(A @ coef - P[:, 2]).max() < 1e-6 and np.degrees(np.arctan(np.hypot(*coef[:2]))) < 0.3
    assert coef[2] == pytest.approx(level, abs=0.01)
    idx = np.array(tri["indices"]).reshape(-1, 3)
    a = P[idx[:, 1], :2] - P[idx[:, 0], :2]
    b = P[idx[:, 2], :2] - P[idx[:, 0], :2]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()
    ref = config("T3").mesh().section(plane_origin=[0, 0, level], plane_normal=[0, 0, 1]).to_2D()[0].area
    assert area == pytest.approx(ref, rel=0.02)
    assert meta_status(out) == "completed"


def meta_status(out):
    return read_metadata(out)["run_status"]["simulation"]


def test_thesis_scenario_summary_shows_the_printed_values(capsys):
    """A thesis scenario's run summary puts the thesis's printed numbers beside ours and points to
    docs/validation.md; --json carries them in a `thesis` object; a non-thesis scenario has none."""
    import json

    from tankmj.report.thesis_ref import reference

    ref = reference()
    args = ["run", str(SCEN / "thesis" / "case4_T3.toml"), "--set", "duration_s=1.0"]
    assert main(args + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    th = d["thesis"]
    assert th["case"] == 4 and th["tank"] == "T3" and th["see"] == "docs/validation.md"
    assert th["printed"]["ltr_peak"] == ref["ltr_peak"]["T3"]
    assert th["printed"]["DLF21"] == ref["dlf_peak"]["T3"][0]
    # the thesis's LTR is the trailer's (thesis_ref.THESIS_LTR); the whole vehicle's beside it
    assert th["ours"]["ltr_peak"] == d["metrics"]["ltr_trailer_peak"] and th["ours"]["DLF21"] == d["metrics"]["dlf_peak"]["axle4_right"]
    assert th["ours"]["ltr_vehicle_peak"] == d["metrics"]["ltr_peak"]
    assert th["steer_amplitude_deg"] == 0.5 and "docs/validation.md" in th["note"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert (f"trailer LTR {ref['ltr_peak']['T3']:.3f}" in out
            and f"ours at the stated 0.5 deg input: trailer LTR {d['metrics']['ltr_trailer_peak']:.3f}" in out
            and f"(whole-vehicle LTR {d['metrics']['ltr_peak']:.3f})" in out)
    assert "docs/validation.md" in out
    assert main(["run", str(SCEN / "thesis" / "case2_T5_brake10.toml"), "--set", "duration_s=0.3", "--json"]) == 0
    th2 = json.loads(capsys.readouterr().out)["thesis"]
    assert th2["printed"] is None and "docs/validation.md" in th2["note"]
    assert main(["run", str(SCEN / "static.toml"), "--set", "duration_s=0.3", "--json"]) == 0
    assert "thesis" not in json.loads(capsys.readouterr().out)


def test_mujocos_reset_after_a_divergence_is_a_diverged_run(capsys):
    """At a 10 ms step (inside the accepted range) the stiff tyres blow up while settling: MuJoCo warns of
    unstable accelerations at DOF 0, resets the state and carries on with finite numbers. Only its warning
    counters tell; the run (single and in a batch, read through the compiled step) is ``diverged``, says
    why, and has no metrics, not a ``stopped`` run with numbers (what it was when the counters were read at
    the wrong offset: the reset's DOF 0 left that word unchanged)."""
    from tankmj.sim.runner import run_many

    scns = [load_scenario(SCEN / "thesis" / "case4_T3.toml", ["timestep_s=1e-2", "duration_s=1", f"fill={f}"])
            for f in (0.5, 0.7)]
    for r in [run_one(scns[0])] + run_many(scns):
        assert r["status"] == "diverged", r["message"]
        assert "unstable accelerations" in r["message"] and not r["metrics"]
    capsys.readouterr()
    # the CLI: a result, said as one (the status, why, no metrics), and exit 1 (not 0: a script must not go
    # on as if it had numbers; not 2: the input was valid), the reason on stderr
    assert main(["run", str(SCEN / "thesis" / "case4_T3.toml"), "--set", "timestep_s=1e-2", "--json"]) == 1
    import json

    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["status"] == "diverged" and out["metrics"] == {} and "unstable" in out["message"]
    assert cap.err.startswith("tankmj run: the simulation diverged") and len(cap.err.strip().splitlines()) == 1


def test_braking_with_liquid_moves_little_with_the_time_step():
    """Thesis case 2 (T5 half full of liquid, 30 psi stop in a slight turn, ends at a wheel lift-off) at 1 and 2 ms:
    the lift-off at the same record and the trailer LTR there within 0.3 %. With the kineto-static liquid's cg
    updated in the forces (two steps late: liquid_step.liquid_after_step) the two differed by 1.2 %."""
    res = {dt: run_one(load_scenario(SCEN / "thesis" / "case2_T5_brake30.toml", [f"timestep_s={dt}"])) for dt in (1e-3, 2e-3)}
    a, b = res[1e-3], res[2e-3]
    assert a["status"] == b["status"] == "wheel_lift_off"
    assert round(a["simulated_s"], 2) == round(b["simulated_s"], 2)
    x, y = a["metrics"]["ltr_trailer_peak"], b["metrics"]["ltr_trailer_peak"]
    assert abs(y - x) / x < 3e-3, (x, y)
