"""Closed-loop driving in the vehicle: a flat road gives the plane's results (to rounding), a grade accelerates
the coasting vehicle by g sin(grade) over its effective mass, and the driver on a 100 m circle at 40 km/h
holds its path within 0.1 m with the steady steer of the linear yaw-plane model (tests/reference_yawplane.py)
within 5 %."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CASE4 = ROOT / "scenarios" / "thesis" / "case4_T3.toml"
G = 9.80665
STRAIGHT = 'road={segments=[{kind="straight", length_m=2000.0}]}'


def test_a_flat_road_gives_the_planes_results():
    """The contact on a road whose surface is the plane z = 0 (friction 1) goes through the road look-up and
    the general contact frame (physics._road_contact): every record equals the run without a road to
    rounding (the plane's own lines and the general ones round differently: 1e-11 relative seen in fz)."""
    base = ["duration_s=1.5", "steer.amplitude_deg=2.0"]
    a = run_one(load_scenario(CASE4, base), records=True)
    b = run_one(load_scenario(CASE4, base + [STRAIGHT]), records=True)
    assert a["status"] == b["status"]
    for k, v in a["records"].items():
        v = np.asarray(v, float)
        np.testing.assert_allclose(b["records"][k], v, rtol=1e-8, atol=1e-8 * max(np.abs(v).max(), 1e-3), err_msg=k)


def test_a_grade_accelerates_the_coasting_vehicle_by_g_sin_theta():
    """Coasting straight onto a 4 % downhill grade (level where the vehicle settles, then a 20 m vertical
    curve): once the whole vehicle is on the grade, its speed gain over the level road's, per second, is
    g sin(theta) m / (m + sum J / r^2) (the wheels' spin inertia J about their axles, r their unloaded
    radius; the model has no rolling resistance or drag: the level run keeps its speed). Within 2 %."""
    grade = -0.04
    base = ["duration_s=6", "cargo=solid", 'steer={kind="none"}', 'brake={kind="none"}']
    road = ('road={segments=[{kind="straight", length_m=2000.0}], profile=[{station_m=75.0, grade=0.0}, '
            f'{{station_m=95.0, grade={grade}}}]}}')
    flat = run_one(load_scenario(CASE4, base), records=True)
    down = run_one(load_scenario(CASE4, base + [road]), records=True)
    assert down["status"] == "completed", down["message"]
    rec = down["records"]
    t = rec["t"]
    dv = (rec["speed_kmh"] - flat["records"]["speed_kmh"]) / 3.6
    w = rec["x_rear_axle_m"] > 110.0  # the rear axles on the grade
    assert w.sum() > 100
    slope = np.polyfit(t[w], dv[w], 1)[0]
    from tankmj.sim.build import build

    veh = build(load_scenario(CASE4, base)).vehicle
    m = float(veh.model.body_subtreemass[1])
    J = sum(float(veh.model.body_inertia[b].max()) / float(veh.r0[k]) ** 2
            for b, k in zip(veh.wheel_body, veh.wheel_axle))
    expect = G * math.sin(math.atan(-grade)) * m / (m + J)
    assert slope == pytest.approx(expect, rel=0.02)


def test_a_road_not_level_where_the_vehicle_settles_is_refused():
    from tankmj.errors import TankmjError

    with pytest.raises(TankmjError) as e:
        load_scenario(CASE4, ['road={segments=[{kind="straight", length_m=500.0}], profile=[{station_m=0.0, '
                              'crossfall=0.02}]}'])
    assert e.value.field == "road.profile" and "level" in str(e.value)


@pytest.fixture(scope="module")
def circle():
    """40 km/h on a 100 m circle (left), entered from a straight through a 30 m clothoid; solid cargo (the
    linear model's rigid load)."""
    road = ('road={segments=[{kind="straight", length_m=20.0}, {kind="clothoid", length_m=30.0, radius_m=100.0, '
            'turn="left"}, {kind="arc", length_m=600.0, radius_m=100.0, turn="left"}]}')
    scn = load_scenario(CASE4, ["speed_kmh=40", "duration_s=26", "cargo=solid", "hold_speed=true",
                               'steer={kind="none"}', 'brake={kind="none"}', road, "driver={}"])
    r = run_one(scn, records=True)
    assert r["status"] == "completed", r["message"]
    return r


def test_the_driver_holds_a_100_m_circle_within_0_1_m(circle):
    rec = circle["records"]
    w = rec["t"] > rec["t"][-1] - 6.0
    assert np.abs(rec["path_error_m"][w]).max() < 0.1
    assert rec["station_m"][w].min() > 50.0  # on the arc
    assert circle["metrics"]["path_deviation_max_m"] >= np.abs(rec["path_error_m"][w]).max()


def test_the_drivers_steady_steer_matches_the_linear_yaw_plane_model(circle):
    """Lateral acceleration per degree of road-wheel angle at steady state within 5 % of the linear model
    (as tests/test_vehicle_v2.py checks the open-loop steady turn), and the steer the driver finds is the
    model's for the circle's lateral acceleration U^2 / R."""
    from reference_yawplane import YawPlane

    from tankmj.liquid.solve import LiquidSolver
    from tankmj.tank.configs import config
    from tankmj.vehicle.params import load_vehicle
    from tankmj.vehicle.tire import default_tire

    rec = circle["records"]
    w = rec["t"] > rec["t"][-1] - 4.0
    U = float(np.mean(rec["speed_kmh"][w])) / 3.6
    solver = LiquidSolver(config("T3"))
    mass, cg = 0.5 * config("T3").volume * solver.density, solver.static_cg(0.5)
    p = load_vehicle()
    model = YawPlane(p, [default_tire()] * len(p.axles), mass, cg[0]).steady_ay_per_deg(U)
    steer = float(np.mean(rec["road_wheel_deg"][w]))
    ay = float(np.mean(rec["ay_tractor_g"][w]))
    assert ay / steer == pytest.approx(model, rel=0.05)
    assert steer == pytest.approx(U * U / 100.0 / G / model, rel=0.05)


# --- ABS -------------------------------------------------------------------------------------------------
ABS = ROOT / "scenarios" / "standard" / "abs_braking.toml"


@pytest.fixture(scope="module")
def abs_runs():
    return {on: run_one(load_scenario(ABS, [f"abs={'true' if on else 'false'}"]), records=True) for on in (True, False)}


def test_abs_keeps_the_wheels_turning_and_stops_shorter_on_a_slippery_road(abs_runs):
    """Full braking from 60 km/h at a friction scale of 0.3: with ABS no wheel stays locked longer than
    0.2 s and the vehicle stops in a shorter distance than with locked wheels (ABS off)."""
    on, off = abs_runs[True]["metrics"], abs_runs[False]["metrics"]
    assert abs_runs[True]["status"] == abs_runs[False]["status"] == "stopped"
    assert on["wheel_lock_max_s"] <= 0.2
    assert off["wheel_lock_max_s"] > 1.0  # the wheels lock without it
    assert on["stopping_distance_m"] < off["stopping_distance_m"]


def test_the_records_say_what_the_wheels_got_with_and_without_abs(abs_runs):
    """The /vehicle columns of the applied brake pressure (above push-out, lowest and highest over the
    wheel ends) are the schedule's demand without ABS; with ABS they drop below it while modulators
    regulate, and ``abs_regulating`` counts them."""
    off, on = abs_runs[False]["records"], abs_runs[True]["records"]
    assert "abs_regulating" not in off
    push = 1e-3 * load_scenario(ABS).load_vehicle()["brakes"]["pushout_pressure_Pa"]
    demand = np.maximum(off["chamber_pressure_kPa"] - push, 0.0)
    np.testing.assert_allclose(off["brake_min_kPa"], demand, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(off["brake_max_kPa"], demand, rtol=1e-12, atol=1e-9)
    reg = on["abs_regulating"] > 0
    assert reg.any()
    below = on["brake_min_kPa"] < np.maximum(on["chamber_pressure_kPa"] - push, 0.0) - 1.0
    assert below[reg].mean() > 0.5 and not below[~reg].any()


def test_abs_on_a_vehicle_without_modulators_is_refused():
    from tankmj.errors import TankmjError

    with pytest.raises(TankmjError) as e:
        run_one(load_scenario(ABS, ["vehicle=tri_axle_tank_semitrailer", "duration_s=0.1"]))
    assert e.value.field == "abs"


RAMP = ROOT / "scenarios" / "standard" / "exit_ramp.toml"
ISO = ROOT / "scenarios" / "standard" / "iso3888_2.toml"


def test_rsc_keeps_the_solid_loads_trailer_down_on_the_exit_ramp_above_its_critical_speed():
    """Solid cargo at 68.5 km/h, 1.9 km/h above its critical speed on the exit ramp (66.6 km/h,
    docs/closed_loop.md): the trailer's wheel lifts without RSC; with it (tankmj/data/rsc.toml) no wheel lifts,
    the RSC braked for seconds, and it cost speed (its own pressure within p_max_kPa)."""
    scn = ROOT / "scenarios" / "standard" / "exit_ramp_rsc_solid.toml"  # solid cargo at 68.5 km/h, rsc = true
    off = run_one(load_scenario(scn, ["rsc=false"]))
    on = run_one(load_scenario(scn))
    assert on["metrics"]["speed_end_kmh"] < 50.0
    assert off["status"] == "wheel_lift_off" and off["metrics"]["lift_off_unit"] == "trailer"
    assert "rsc_active_s" not in off["metrics"]
    m = on["metrics"]
    assert on["status"] == "completed" and m.get("lift_off_wheel") is None
    assert m["rsc_active_s"] > 1.0 and 1.0 < m["rsc_first_s"] < off["metrics"]["lift_off_t_s"]
    assert 0.0 < m["rsc_pressure_peak_kPa"] <= 200.0 + 1e-9
    assert m["speed_loss_kmh"] > 5.0  # the RSC's braking, the drive off once it intervened


def test_a_closed_loop_log_draws_the_road_and_carries_the_controllers(tmp_path):
    """A logged ISO 3888-2 run with RSC: the static scene holds the lane edges, the dashed reference line and
    every cone where the road puts it; the /vehicle rows carry the driver's and the RSC's columns."""
    from tankmj.log import read_run
    from tankmj.sim.derive import DRIVER_FIELDS, RSC_FIELDS

    scn = load_scenario(ISO, ["duration_s=1", "rsc=true"])
    run_one(scn, out=tmp_path / "iso.mcap")
    runs = read_run(tmp_path / "iso.mcap")
    ents = {e["id"]: e for e in runs["/scene/static"][0][1]["entities"]}
    lines = ents["road_lines"]["lines"]
    assert ents["road_lines"]["frame_id"] == ents["road_cones"]["frame_id"] == "world"
    half = 0.5 * scn.road.lane_width_m
    for line, lat in zip(lines[:2], (half, -half)):  # the lane edges: on the road at +-half a lane
        pts = np.array([[p["x"], p["y"]] for p in line["points"]])
        where = scn.road.locate(pts[:, 0], pts[:, 1])
        np.testing.assert_allclose(where[:, 1], lat, atol=1e-6)
        assert where[-1, 0] == pytest.approx(scn.road.length_m, abs=1e-3)
    cones = np.array([[c["pose"]["position"]["x"], c["pose"]["position"]["y"]] for c in ents["road_cones"]["cylinders"]])
    want = scn.road.points([c[0] for c in scn.road.cones], [c[1] for c in scn.road.cones])[:, :2]
    np.testing.assert_allclose(cones, want, atol=1e-9)
    assert set(DRIVER_FIELDS + RSC_FIELDS) <= set(runs["/vehicle"][0][1])
