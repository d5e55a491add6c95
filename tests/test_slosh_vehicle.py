"""The dynamic liquid in the vehicle (liquid_model = "slosh", issue 13 part 2; docs/slosh.md "In the vehicle").

- the modes' oscillator, the kernel's own compiled step (liquid_step.slosh_step), rings at omega and keeps
  its energy undamped, loses it at exp(-2 zeta omega t) damped, and settles on the kineto-static slope;
- a slow steer (5 s ramp) gives the kineto-static LTR peak within 2 %; the ISO lane change differs;
- a free oscillation in a parked vehicle whose tank is held (suspension and fifth wheel stiffened 100x,
  the modes' reaction off) rings at the computed lateral frequency within 3 %; the parked vehicle as built
  rings at the two coupled roll-slosh frequencies of an independent linear model (tests/reference_rollslosh.py)
  within 3 %;
- the batch engine gives the single run's dynamic liquid; a bad liquid_model is one clear error.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from tankmj.errors import TankmjError
from stepping import PARKED_SLOSH, held_tank_ringing, step
from tankmj.liquid.models import LiquidModel
from tankmj.sim.build import build
from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario
from tankmj.vehicle import liquid_step as L
from tankmj.vehicle import physics as P

ROOT = Path(__file__).resolve().parents[1]
LANE = ROOT / "scenarios/standard/lane_change.toml"


@njit(cache=False)
def _ring(prm, sl, f, n, out):
    for i in range(n):
        L.slosh_step(0, prm, sl, f[0] / f[2], f[1] / f[2], f[0] / f[2], f[1] / f[2])
        out[i, 0], out[i, 1] = sl[1, L.SL_S], sl[1, L.SL_V]


def _oscillator(omega, zeta, dt, n, s0=0.05, fy=0.0):
    prm = P.new_params(1, 1, 2)
    for k in range(2):
        prm.sl_T[0, k] = L.slosh_transition(omega, zeta, dt)
        prm.sl_w2[0, k] = omega * omega
        prm.sl_c[0, k] = 2 * zeta * omega
    prm.sl_phi[0] = 1.0
    sl = np.zeros((2, L.SL_N))
    sl[1, L.SL_S] = s0
    out = np.zeros((n, 2))
    _ring(prm, sl, np.array([0.0, fy, -9.80665]), n, out)
    return out


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_oscillator_rings_at_omega_and_keeps_its_energy_undamped(dt):
    w = 2 * math.pi * 0.5746
    out = _oscillator(w, 0.0, dt, int(round(40 / dt)))
    s, v = out[:, 0], out[:, 1]
    E = 0.5 * v**2 + 0.5 * w**2 * s**2
    assert np.max(np.abs(E / E[0] - 1)) < 1e-9
    t = (np.arange(len(s)) + 1) * dt
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    tz = t[up] - s[up] / (s[up + 1] - s[up]) * dt
    f = 1 / np.mean(np.diff(tz))
    assert abs(f / 0.5746 - 1) < 1e-3


@pytest.mark.parametrize("zeta", [0.01, 0.05])
def test_oscillator_energy_decays_at_the_damping_rate(zeta):
    w, dt, T = 2 * math.pi * 0.5746, 1e-3, 20.0
    out = _oscillator(w, zeta, dt, int(T / dt))
    s, v = out[:, 0], out[:, 1]
    wd = w * math.sqrt(1 - zeta**2)
    # energy about the mean decay: average over whole periods at the start and the end
    n = int(round(2 * math.pi / wd / dt))
    E = 0.5 * v**2 + 0.5 * w**2 * s**2
    e0, e1 = E[:n].mean(), E[-n:].mean()
    rate = -math.log(e1 / e0) / (T - n * dt)
    assert rate == pytest.approx(2 * zeta * w, rel=0.02)


def test_oscillator_settles_on_the_kineto_static_slope():
    out = _oscillator(2 * math.pi * 0.5, 0.2, 1e-3, 20000, s0=0.0, fy=-0.2 * 9.80665)
    assert out[-1, 0] == pytest.approx(0.2, abs=1e-6)  # slope fy / fz


def test_mode_parameters_of_t3_half_full():
    b = build(load_scenario(LANE, ['liquid_model="slosh"']))
    veh, table = b.vehicle, b.table
    m = veh.slosh
    assert m.frequency_hz[1] == pytest.approx(0.575, abs=0.01)  # lateral (tests/test_slosh.py for the modes)
    assert 0.9 < m.share[0] <= 1.0 and 0.9 < m.share[1] <= 1.0
    assert m.dcg_dslope_m[1] < 0  # the liquid moves against the body force's slope (q = fy/fz)
    assert m.mass_kg == pytest.approx(table.mass_kg)
    assert veh.params.liquid_model[0] == LiquidModel.SLOSH == b.liquid_model
    veh2 = build(load_scenario(LANE)).vehicle
    assert veh2.params.liquid_model[0] == LiquidModel.KINETO_STATIC and veh2.slosh is None


@lru_cache(maxsize=None)
def _ltr(model, *overrides):
    scn = load_scenario(LANE, [f'liquid_model="{model}"', *overrides])
    r = run_one(scn, records=True)
    assert r["status"] == "completed"
    return r


SLOW = ('steer={kind="ramp_step", start_s=0.5, ramp_s=5.0, amplitude_deg=1.5}', "duration_s=9")


def test_slow_steer_gives_the_kineto_static_ltr_peak():
    ks, sl = _ltr("kineto_static", *SLOW), _ltr("slosh", *SLOW)
    a, b = ks["metrics"]["ltr_peak"], sl["metrics"]["ltr_peak"]
    assert a > 0.2
    assert b == pytest.approx(a, rel=0.02)


def test_lane_change_liquid_moves_and_keeps_the_ltr_peak():
    """With the Lagrangian coupling the dynamic liquid moves measurably in the lane change but no longer raises
    its LTR peak over the thesis's kineto-static liquid (the Lagrange model: 0.996; tests/test_slosh_lagrange.py)."""
    ks, sl = _ltr("kineto_static"), _ltr("slosh")
    a, b = ks["metrics"]["ltr_peak"], sl["metrics"]["ltr_peak"]
    assert abs(b / a - 1) < 0.02
    assert max(sl["metrics"]["slosh_cg_peak_m"]) > 0.01
    assert max(ks["metrics"]["slosh_cg_peak_m"]) == 0.0


def test_free_oscillation_of_a_held_tank_rings_at_the_lateral_frequency():
    peak, mode_hz, _ = held_tank_ringing(load_scenario(LANE, list(PARKED_SLOSH)), reaction=False)
    assert peak == pytest.approx(mode_hz, rel=0.03)


def test_batch_gives_the_single_runs_dynamic_liquid():
    from tankmj.sim.runner import run_many

    scns = [load_scenario(LANE, ['liquid_model="slosh"', "duration_s=4"]),
            load_scenario(LANE, ["duration_s=4"])]
    single = [run_one(s) for s in scns]
    batch = run_many(scns)
    for a, b in zip(single, batch):
        assert b["metrics"]["ltr_peak"] == pytest.approx(a["metrics"]["ltr_peak"], rel=0.01)
        assert b["metrics"]["slosh_cg_peak_m"] == pytest.approx(a["metrics"]["slosh_cg_peak_m"], rel=0.02, abs=1e-6)
    assert batch[0]["metrics"]["slosh_cg_peak_m"][1] > 0.005


@pytest.mark.parametrize("over, field", [('liquid_model="dynamic"', "liquid_model"),
                                         ("slosh_damping_ratio=1.5", "slosh_damping_ratio")])
def test_bad_liquid_model_is_one_clear_error(over, field):
    with pytest.raises(TankmjError) as e:
        load_scenario(LANE, [over])
    assert e.value.field == field
    assert ("kineto_static" in str(e.value)) if field == "liquid_model" else ("[0, 0.999]" in str(e.value) or "0.999" in str(e.value))


def test_baffles_give_the_longitudinal_frequency_of_the_bay():
    base = load_scenario(LANE)
    baffled = load_scenario(LANE, [f"tank={ROOT / 'docs/examples/T3_two_baffles.toml'}", 'liquid_model="slosh"'])
    v0 = build(load_scenario(LANE, ['liquid_model="slosh"'])).vehicle
    b1 = build(baffled)
    v1, t1, tank = b1.vehicle, b1.table, b1.tank
    assert tank.baffles == (-2.44, 2.44) and base.fills is None and baffled.fills is None
    # the longest bay, 4.88 m of a 1.02 m deep half-full cylinder: the rectangle's first mode at its mean depth
    from tankmj.liquid.slosh import tank_modes

    level = tank_modes(tank, 0.5, 2).level_m
    x = np.linspace(-2.44, 2.44, 2001)
    zl, zh, _, _ = tank.profile(x)
    h = np.trapezoid(np.clip(np.minimum(level, zh) - zl, 0, None), x) / 4.88
    k = math.pi / 4.88
    f_bay = math.sqrt(9.80665 * k * math.tanh(k * h)) / (2 * math.pi)
    assert v1.slosh.frequency_hz[0] == pytest.approx(f_bay, rel=1e-3)
    assert v1.slosh.frequency_hz[0] > 2.5 * v0.slosh.frequency_hz[0]  # 0.30 Hz against 0.107 Hz unbaffled
    assert v1.slosh.frequency_hz[1] == pytest.approx(v0.slosh.frequency_hz[1], rel=1e-6)
    # baffles (with openings) leave the static liquid the whole tank's
    assert t1.lookup(-0.3, 0.0, -1.0)[0] == pytest.approx(build(base).table.lookup(-0.3, 0.0, -1.0)[0], rel=1e-3)


def _roll_angle(xmat):
    R = xmat.reshape(3, 3)
    return math.atan2(R[2, 1], R[2, 2])


def _peaks(x, dt, k=2, lo=0.2, hi=1.5):
    """The k largest spectral peaks (Hz) of x in (lo, hi), Hann window, zero-padded 16x."""
    n = len(x)
    X = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n), 16 * n))
    f = np.fft.rfftfreq(16 * n, dt)
    i = np.flatnonzero((X[1:-1] > X[:-2]) & (X[1:-1] > X[2:]) & (f[1:-1] > lo) & (f[1:-1] < hi)) + 1
    return np.sort(f[i[np.argsort(-X[i])][:k]])


def _reference_inputs(veh, table, tank, fill):
    """The linear model's inputs: masses and inertias of the built MuJoCo model (an axle with its wheels and
    steer bodies, about their common cg), the vehicle file's geometry, the liquid's first lateral mode
    (tank_modes) and its table at rest."""
    import mujoco

    from tankmj.liquid.slosh import tank_modes

    m, d = veh.model, veh.data
    mujoco.mj_forward(m, d)

    def inertia(ids):
        mt = sum(m.body_mass[i] for i in ids)
        c = sum(m.body_mass[i] * d.xipos[i] for i in ids) / mt
        Ixx = Izz = 0.0
        for i in ids:
            R = d.ximat[i].reshape(3, 3)
            Iw = R @ np.diag(m.body_inertia[i]) @ R.T
            r = d.xipos[i] - c
            Ixx += Iw[0, 0] + m.body_mass[i] * (r[1] ** 2 + r[2] ** 2)
            Izz += Iw[2, 2] + m.body_mass[i] * (r[0] ** 2 + r[1] ** 2)
        return float(mt), float(Ixx), float(Izz)

    def subtree(name):
        b0 = m.body(name).id
        ids, grow = [b0], True
        while grow:
            new = [i for i in range(m.nbody)
                   if i not in ids and m.body_parentid[i] in ids and m.body(i).name != "trailer"]
            grow = bool(new)
            ids += new
        return ids

    bodies = {n: inertia([m.body(n).id]) for n in ("tractor", "trailer")}
    for k in range(len(veh.p.axles)):
        bodies[f"axle{k + 1}"] = inertia(subtree(f"axle{k + 1}"))
    mode = next(x for x in tank_modes(tank, fill, n_modes=4).lateral.modes if x.symmetry == "antisymmetric")
    rest = table.lookup(0.0, 0.0, -1.0)
    M = table.mass_kg
    liquid = dict(M=M, cg_z=float(table.static_cg_m[2]), m1=mode.mass_fraction * M, omega1=mode.omega_rad_s,
                  h1=mode.height_m, Izz=float(rest[5]))
    m1, h1, zc = liquid["m1"], liquid["h1"], liquid["cg_z"]
    h0 = (M * zc - m1 * h1) / (M - m1)
    # the roll inertia the MuJoCo liquid body carries (the table's, about the cg) less what the two masses of
    # the equivalent model already have about it: the rigid part's own inertia if the liquid is as built
    I0_built = float(rest[3]) - (M - m1) * (h0 - zc) ** 2 - m1 * (h1 - zc) ** 2
    return bodies, liquid, I0_built


def test_parked_vehicle_rings_at_the_coupled_roll_slosh_frequencies():
    """The parked T3 half full, as built (reaction on, undamped liquid), released from a tilted free surface,
    against tests/reference_rollslosh.py (an independent linear roll-plane model, Lagrange, eig(K, M)): the
    two coupled roll-slosh modes in the trailer's roll and in the modal amplitude, within 3 % of the model's
    equivalent pendulum proper (the potential-flow rigid part, the pendulum excited at its hinge: the kernel's
    formulation, docs/slosh_kernel_spec.md); the former kernel's formulation (the table's roll inertia, the
    oscillator driven at the tank origin) gives an upper mode 5-15 % lower (docs/slosh.md)."""
    from reference_rollslosh import RollSlosh

    from tankmj.liquid.slosh_equivalent import tank_equivalent
    from tankmj.vehicle.tire import default_tire

    # 0.5 ms: a parked tyre has no slip relaxation (below), and the standstill slip stiffness (the 0.5 m/s
    # floor of the slip's denominator) then chatters at larger steps: the settled modal slope rings at 0.1-0.2
    # at the 2 ms default, 0.04 at 1 ms (enough to move the lower mode by ~4 % with round-off), 1e-8 at 0.5 ms
    scn = load_scenario(LANE, ['liquid_model="slosh"', "slosh_damping_ratio=0.0", "speed_kmh=0", "hold_speed=false",
                               "timestep_s=5e-4"])
    b = build(scn)
    veh, table, tank = b.vehicle, b.table, b.tank
    veh.index = veh.index._replace(relax=0)  # a parked tyre (as in the held-tank test)
    veh.reset(0.0)
    bodies, liquid, I0_built = _reference_inputs(veh, table, tank, scn.fill)
    veh.brake_pressure[:] = 5e4
    dt = veh.model.opt.timestep
    step(veh, round(3.0 / dt))  # 3 s settling
    veh.state.slosh[0] = 0.0
    veh.state.slosh[0, 1, L.SL_S] = 0.05
    tr = veh.model.body("trailer").id
    n = round(60.0 / dt)  # 60 s of ringing
    rec = np.empty((n, 2))
    for i in range(n):
        step(veh)
        rec[i] = (_roll_angle(veh.data.xmat[tr]), veh.state.slosh[0, 1, L.SL_S] - veh.state.slosh[0, 1, L.SL_KS])
    f_roll, f_mode = _peaks(rec[:, 0], dt), _peaks(rec[:, 1], dt)
    np.testing.assert_allclose(f_roll, f_mode, rtol=0.005)  # one pair of modes in both signals
    kz = default_tire().vertical_stiffness
    eq = tank_equivalent(tank, scn.fill, kept=1, density=scn.density_kg_m3, directions=("lateral",))
    ideal = RollSlosh(veh.p, kz, bodies, liquid, I0=eq.kg(eq.lateral, eq.lateral.rigid_inertia)).frequencies_hz()[0][:2]
    np.testing.assert_allclose(f_roll, ideal, rtol=0.03)
    former = RollSlosh(veh.p, kz, bodies, liquid, I0=I0_built, excitation_height=0.0).frequencies_hz()[0][:2]
    assert 0.05 < f_roll[1] / former[1] - 1 < 0.15  # the roll excitation the former kernel's oscillator lacked
    # the model's own limit: a vehicle 1e4 times stiffer holds the tank, and the pendulum swings at omega_1
    import copy
    from dataclasses import replace

    stiff = copy.copy(veh.p)
    stiff.axles = [replace(a, K1_N_per_m=a.K1_N_per_m * 1e4) for a in veh.p.axles]
    fw = veh.p["fifth_wheel"]
    stiff["fifth_wheel"] = dict(fw, roll_stiffness_Nm_per_rad=fw["roll_stiffness_Nm_per_rad"] * 1e4)
    f_held = RollSlosh(stiff, kz * 1e4, bodies, liquid, I0=0.0).frequencies_hz()[0][0]
    assert f_held == pytest.approx(liquid["omega1"] / (2 * math.pi), rel=1e-3)


def test_parked_vehicle_with_solid_cargo_rolls_at_the_linear_models_frequency():
    """The vehicle's roll mechanics alone: T3's equivalent solid (the liquid's mass, cg and table inertia),
    parked, set rolling (tractor roll rate 0.02 rad/s), against the same linear model with the liquid rigid
    (tests/reference_rollslosh.py, with_pendulum=False): the roll mode within 3 % (measured +0.2 %)."""
    from reference_rollslosh import RollSlosh

    from tankmj.vehicle.tire import default_tire

    scn = load_scenario(LANE, ['cargo="solid"', "speed_kmh=0", "hold_speed=false"])
    b = build(scn)
    veh, table, tank = b.vehicle, b.table, b.tank
    veh.index = veh.index._replace(relax=0)
    veh.reset(0.0)
    bodies, liquid, I0_built = _reference_inputs(veh, table, tank, scn.fill)
    veh.brake_pressure[:] = 5e4
    step(veh, 3000)
    veh.data.qvel[3] = 0.02  # the tractor's free joint: angular velocity about its x axis (the trailer follows)
    tr = veh.model.body("trailer").id
    n = 30000
    roll = np.empty(n)
    for i in range(n):
        step(veh)
        roll[i] = _roll_angle(veh.data.xmat[tr])
    (f,) = _peaks(roll, veh.model.opt.timestep, k=1, lo=0.1, hi=3.0)
    model = RollSlosh(veh.p, default_tire().vertical_stiffness, bodies, liquid, I0=I0_built,
                      with_pendulum=False).frequencies_hz()[0][0]
    assert f == pytest.approx(model, rel=0.03)


def test_a_slosh_mode_out_of_range_ends_the_run_as_diverged():
    """The baffled T3's full 20 psi stop with the dynamic liquid (the strict xfail below: its bays' mode couples
    unstably with the vehicle), run past its lift-off, is not reported as a result: it ends ``diverged`` when a
    mode moves as fast as a 45 deg swing each way (|s'| > omega), with no metrics, where it completed with a
    3 m spike of the liquid's cg. (The scenario as it is still ends as a wheel lift-off at 1.42 s, in the
    spike, before the mode runs away: the strict xfail below.)"""
    from tankmj.vehicle.liquid_step import SLOSH_MAX_AMPLITUDE

    scn = load_scenario(ROOT / "scenarios/standard/straight_braking_compartments.toml",
                        [f"tank={ROOT / 'docs/examples/T3_two_baffles.toml'}", "fill=0.5", 'liquid_model="slosh"',
                         "duration_s=3", "end.wheel_lift_off=false"])
    r = run_one(scn, records=True)
    assert r["status"] == "diverged" and r["metrics"] == {}, (r["status"], r["message"])
    assert "slosh mode left the range" in r["message"] and "settling" not in r["message"]
    assert SLOSH_MAX_AMPLITUDE == 1.0 and r["simulated_s"] < 3.0  # stopped where it left the range
    # the same stop with the kineto-static liquid is a result
    scn_ks = load_scenario(ROOT / "scenarios/standard/straight_braking_compartments.toml",
                           [f"tank={ROOT / 'docs/examples/T3_two_baffles.toml'}", "fill=0.5", "duration_s=3",
                            "end.wheel_lift_off=false"])
    assert run_one(scn_ks)["status"] == "completed"


@pytest.mark.xfail(strict=True, reason="issue 20: with baffles the bays' mode (0.30 Hz, equivalent mass 0.9 of the liquid) "
                   "couples unstably with the vehicle in the kernel's slosh reaction (tankmj/vehicle/physics.py): the modal "
                   "slope deviation grows past 3 within 0.2 s of the brake step, at 2 ms and at 0.5 ms alike; the liquid "
                   "layer's share is now the bays' (it was the whole tank's, ~9x the mass). Run past its lift-off it now ends "
                   "as diverged (test_a_slosh_mode_out_of_range_ends_the_run_as_diverged).")
def test_straight_braking_with_baffles_and_slosh_stays_bounded():
    """The linear slosh model's modal slope deviation |s - s_ks| stays well inside the table's domain (1) in a
    20 psi straight stop of the baffled T3 half full, and the trailer's deceleration near the unbaffled one's."""
    scn = load_scenario(ROOT / "scenarios/standard/straight_braking_compartments.toml",
                        [f"tank={ROOT / 'docs/examples/T3_two_baffles.toml'}", "fill=0.5", 'liquid_model="slosh"',
                         "duration_s=3", "end.wheel_lift_off=false"])
    r = run_one(scn, records=True)
    assert r["status"] == "completed", r["message"]  # (today: diverged, a mode out of range: the test above)
    rec = r["records"]
    assert np.nanmax(np.abs(rec["slosh_x"])) < 0.5
    assert np.nanmin(rec["ax_trailer_g"]) > -0.6


@pytest.mark.parametrize("model", ["kineto_static", "slosh"])
def test_the_recorded_body_force_is_the_one_the_table_was_read_at(model):
    """``State.liq_force`` (recorded and drawn as the log's free surface) is the body force the kernel read
    the liquid table at: the table's own lookup at it gives the kernel's cg (and the table's inertia where the
    vehicle carries it), while the vehicle steers (with the dynamic liquid: the modes' effective slopes, not the accelerometer's)."""
    b = build(load_scenario(LANE, [f'liquid_model="{model}"']))
    veh = b.vehicle
    step(veh, 500)  # settled enough: the body force points down
    veh.steer_cmd = math.radians(2.0)
    for _ in range(5):
        step(veh, 60)
        f = veh.state.liq_force[0]
        assert f[2] < -9.0
        n = 9 if veh.params.liq_body[0] == 0 else 3  # the liquid body's inertia is the equivalent model's
        np.testing.assert_allclose(b.table.lookup(*f)[:n], veh.state.liq[0, :n], rtol=1e-12, atol=1e-9)
    a = veh.data.sensordata[veh.accel_adr:veh.accel_adr + 3]
    if model == "slosh":  # the modes lag: the table is not read at minus the accelerometer
        assert abs(f[1] / f[2] - a[1] / a[2]) > 1e-4
