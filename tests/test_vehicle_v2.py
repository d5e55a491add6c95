"""Vehicle v2 against independent computations and the vehicle file: the steady yaw response against a
linear yaw-plane model with aligning moments (tests/reference_yawplane.py), the road-wheel angle reaching
the command, another tyre file giving other results, a missing tyre file refused in one line, and the
static equilibrium of the printed geometry (the vehicle starts at its printed ride heights)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tankmj.errors import TankmjError
from stepping import step
from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario
from tankmj.vehicle.model import Vehicle
from tankmj.vehicle.params import load_vehicle
from tankmj.vehicle.physics import D_MZ
from tankmj.vehicle.statics import static_loads
from tankmj.vehicle.tire import default_tire

ROOT = Path(__file__).resolve().parents[1]
CASE4 = ROOT / "scenarios" / "thesis" / "case4_T3.toml"
STEADY = ["steer.amplitude_deg=0.25", 'brake={kind="none"}', "hold_speed=true", "duration_s=12"]
U = 80 / 3.6


def _steady(*extra):
    r = run_one(load_scenario(CASE4, STEADY + list(extra)), records=True)
    rec = r["records"]
    w = rec["t"] > rec["t"][-1] - 2.0
    return r, {k: float(np.mean(rec[k][w])) for k in ("ay_tractor_g", "steer_deg", "road_wheel_deg", "speed_kmh")}


@pytest.fixture(scope="module")
def steady():
    return _steady("cargo=solid")


def test_steady_yaw_response_matches_a_linear_yaw_plane_model(steady):
    """Lateral acceleration per degree of road-wheel angle at 80 km/h within 5 % of the linear model with
    the tyres' aligning moments (measured: -3 %; without the aligning moments the model reads 5 % higher)."""
    from reference_yawplane import YawPlane

    from tankmj.liquid.solve import LiquidSolver
    from tankmj.tank.configs import config

    solver = LiquidSolver(config("T3"))
    mass, cg = 0.5 * config("T3").volume * solver.density, solver.static_cg(0.5)
    p = load_vehicle()
    model = YawPlane(p, [default_tire()] * len(p.axles), mass, cg[0])
    _, m = steady
    ours = m["ay_tractor_g"] / m["road_wheel_deg"]
    assert ours == pytest.approx(model.steady_ay_per_deg(U), rel=0.05)
    no_mz = YawPlane(p, [default_tire()] * len(p.axles), mass, cg[0], aligning=False).steady_ay_per_deg(U)
    assert abs(ours - no_mz) > abs(ours - model.steady_ay_per_deg(U))  # the aligning moments matter, and help


def test_road_wheels_reach_the_commanded_angle(steady):
    """The thesis's steer input is a road-wheel angle (eq. 4.19): the integral action holds it against the
    aligning moment (the PD servo alone left 0.475 deg of 0.5)."""
    _, m = steady
    assert m["road_wheel_deg"] == pytest.approx(m["steer_deg"], rel=1e-3)
    assert m["steer_deg"] == pytest.approx(0.25)


def test_another_tyre_file_gives_other_results():
    res = {}
    for tire in ("", "truck_335_65R22.5_G275MSA_95psi_MF5.tir"):
        r = run_one(load_scenario(CASE4, ["duration_s=3", f"tire_file={tire!r}".replace("'", '"')]))
        res[tire] = r["metrics"]["ltr_peak"]
    assert abs(res[""] - res["truck_335_65R22.5_G275MSA_95psi_MF5.tir"]) > 1e-3 * res[""]


def test_a_missing_tyre_file_is_refused_in_one_line(tmp_path):
    veh = (ROOT / "tankmj/data/vehicles/thesis_tractor_semitrailer.toml").read_text()
    f = tmp_path / "v.toml"
    f.write_text(veh.replace('property_file = "truck_315_80R22.5_PAC2002.tir"', 'property_file = "nope.tir"'))
    with pytest.raises(TankmjError) as e:
        Vehicle(load_vehicle(f))
    assert e.value.field == "tire.property_file" and "nope.tir" in str(e.value)
    out = subprocess.run([sys.executable, "-m", "tankmj.cli", "run", str(CASE4), "--set", f"vehicle={f}", "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and "nope.tir" in out.stderr
    out = subprocess.run([sys.executable, "-m", "tankmj.cli", "run", str(CASE4), "--set", "tire_file=missing.tir"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "tire_file" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_the_vehicle_starts_at_its_printed_ride_heights():
    """The springs carry the static load as preload (eq. 4.21 about equilibrium): after settling, every
    axle's bounce and roll stay within a few mm of the printed geometry, and the tyres carry the lever-rule
    loads of the printed geometry (the lumped-tandem statics; 3 % for the tandems' unequal share)."""
    v = Vehicle()
    v.set_cargo(33107.0, [0.0, 0.0, 0.587], [11000.0, 6e5, 6e5, 0.0, 0.0, 0.0])
    v.reset(U)
    step(v, round(3.0 / v.model.opt.timestep))  # 3 s (the sum still rings by ~1 % then: read at 3 s)
    q = v.data.qpos
    assert np.abs(q[v.index.bounce_q]).max() < 0.005
    st = static_loads(v.p, 33107.0, v.p["semitrailer"]["tank_x_from_kingpin_m"])
    axle = v.fz[0::2] + v.fz[1::2]
    np.testing.assert_allclose(axle, st.axle_load_N, rtol=0.03)
    assert axle.sum() == pytest.approx(st.axle_load_N.sum(), rel=2e-3)


# --- a second, different vehicle file: the layout is data ----------------------------------------------

SECOND = "tri_axle_tank_semitrailer"


@pytest.mark.parametrize("manoeuvre, extra", [("rollover_threshold", ["duration_s=40"]), ("lane_change", []),
                                               ("straight_braking", ["duration_s=4"]), ("braking_in_turn", ["duration_s=6"])])
def test_the_six_axle_vehicle_runs_the_standard_manoeuvres(manoeuvre, extra):
    """Its layout is data: six axles named and loaded in every metric. At 30 % fill: half full, T3 overloads
    its wide-base singles past the tyre file's FZMAX (a run says ``overloaded``, the sweep test below)."""
    scn = load_scenario(ROOT / "scenarios" / "standard" / f"{manoeuvre}.toml", [f"vehicle={SECOND}", "fill=0.3"] + extra)
    r = run_one(scn)
    assert r["status"] in ("completed", "wheel_lift_off", "stopped"), r["message"]
    names = r["layout"]["axle_names"] if "layout" in r else None
    m = r["metrics"]
    assert set(m["dlf_peak"]) == {f"axle{k}_{s}" for k in range(1, 7) for s in ("left", "right")}
    if names is not None:
        assert names == [f"axle{k}" for k in range(1, 7)]
    if manoeuvre == "rollover_threshold":
        assert r["status"] == "wheel_lift_off" and 0.2 < m["rollover_threshold_liftoff_g"] < 0.6


def test_the_six_axle_vehicle_in_a_sweep(tmp_path):
    import csv

    from tankmj.sweep import run_sweep

    sw = tmp_path / "sw.toml"
    sw.write_text(f'name = "six"\nbase = "{ROOT / "scenarios/thesis/case4_T3.toml"}"\n[set]\nvehicle = "{SECOND}"\n'
                  'duration_s = 1.0\nsettle_s = 0.5\ncargo = "solid"\n[axes]\nfill = [0.2, 0.3, 0.5]\n')
    run_sweep(sw, tmp_path / "out", engine="serial", progress=False)
    with open(tmp_path / "out" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    # T3 half full (33 t) overloads the wide-base singles (46 kN against the MF5 file's FZMAX 42.2 kN per tyre;
    # a real tri-axle is rated for ~24 t): the sweep says so, and the lighter fills run
    assert [r["status"] for r in rows] == ["completed", "completed", "overloaded"]
    assert "FZMAX" in rows[2]["message"]
    assert all("dlf_peak.axle6_left" in r for r in rows[:2])


def test_the_six_axle_vehicle_uses_its_own_tyres():
    p = load_vehicle(SECOND)
    v = Vehicle(p)
    assert [t.source.endswith("MF5.tir") for t in v.tires] == [False] * 3 + [True] * 3
    assert len(v.wheel_names) == 12 and v.n_tyres.tolist() == [1, 1, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1]


# --- optional steering compliance and fifth-wheel lash / separation (vehicle file parameters) ---------------

def _vehicle_file(tmp_path, old, new):
    text = (ROOT / "tankmj/data/vehicles/thesis_tractor_semitrailer.toml").read_text()
    assert old in text
    f = tmp_path / "v.toml"
    f.write_text(text.replace(old, new))
    return f


def _steady_turn(p, steer_deg=1.0, n=6000):
    v = Vehicle(p)
    v.set_cargo(33107.0, [0.0, 0.0, 0.587], [11000.0, 6e5, 6e5, 0.0, 0.0, 0.0])
    v.reset(U)
    v.steer_cmd = np.radians(steer_deg)
    step(v, n)
    fw = v.model.joint("fifth_wheel_roll")
    return v, float(v.data.qpos[v.model.jnt_qposadr[fw.id]])


def test_steering_compliance_turns_the_wheels_back_by_the_aligning_moment(tmp_path):
    c = 1e-5  # rad per N m: ~0.1 deg at the ~170 N m aligning moment of a front wheel at 1 deg
    f = _vehicle_file(tmp_path, "compliance_rad_per_Nm = { value = 0.0,", f"compliance_rad_per_Nm = {{ value = {c},")
    v, _ = _steady_turn(load_vehicle(f))
    mz = v.state.diag[0, D_MZ][v.index.steer_wheel]  # the steered wheels' aligning moments (about +z)
    assert np.all(mz < 0)  # in a left turn they turn the wheels back, to the right
    np.testing.assert_allclose(v.steer_angles, np.radians(1.0) + c * mz, atol=2e-5)
    assert np.all(v.steer_angles < np.radians(1.0) - 0.5 * c * np.abs(mz).min())  # measurably back


def test_fifth_wheel_lash_adds_free_play_and_separation_caps_the_moment(tmp_path):
    base, th0 = _steady_turn(load_vehicle())
    lash = 0.5
    v, th_lash = _steady_turn(load_vehicle(_vehicle_file(tmp_path, "roll_lash_deg = { value = 0.0,",
                                                         f"roll_lash_deg = {{ value = {lash},")))
    # the same roll moment through the spring: the relative roll grows by the free play
    assert abs(th_lash) - abs(th0) == pytest.approx(np.radians(lash), rel=0.15)
    # a narrow plate separates: the moment it passes is capped at half-width x kingpin load
    f = _vehicle_file(tmp_path, "# plate_half_width_m = { value = 0.45, source = \"...\" }",
                      'plate_half_width_m = { value = 0.002, source = "test: a plate that separates early" }')
    v, th_sep = _steady_turn(load_vehicle(f))
    limit = 0.002 * v.statics.kingpin_load_N
    assert v.params.fw_limit[0] == pytest.approx(limit)
    k = v.params.fw_k[0]
    assert abs(th0) * k > limit  # without the cap the spring would pass more
    assert abs(th_sep) > 1.5 * abs(th0)  # the trailer rolls further against the tractor


def test_static_tyre_load_past_fzmax_is_overloaded():
    """A cargo that loads a tyre past its file's FZMAX at rest (T3 half full of a 5000 kg/m3 liquid: 88.8 kN
    against 78.75 kN) is `overloaded`, with no rollover threshold, through the CLI's run."""
    out = subprocess.run([sys.executable, "-m", "tankmj.cli", "run", str(ROOT / "scenarios/standard/rollover_threshold.toml"),
                          "--set", "density_kg_m3=5000", "--set", "duration_s=1", "--json"], capture_output=True, text=True)
    import json

    r = json.loads(out.stdout)
    assert out.returncode == 0 and r["status"] == "overloaded" and "FZMAX" in r["message"]
    assert r["metrics"]["static_tire_load_max_N"] > r["metrics"]["tire_fzmax_N"] == 78750.0
    assert not [k for k in r["metrics"] if k.startswith("rollover")]
