"""Roll stability control (tankmj/sim/kernel/control/rsc.py): its law on a fake slot (a constant lateral
acceleration seen by a trailer accelerometer) against the closed forms of its filter, its graded demand and
its first-order pressure; its hysteresis; the cruise control cancelled; the scenario key's checks. (The
exit-ramp runs: tests/test_closedloop.py.)"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from tankmj.errors import TankmjError
from tankmj.sim.driving import rsc_default_parameters, rsc_from_value
from tankmj.sim.kernel.control import rsc, speed_hold
from tankmj.sim.kernel.control.signals import N_SIG, SIG_RSC, SIG_RSC_AY
from tankmj.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
G = 9.80665


class FakeViews(NamedTuple):  # the MuJoCo arrays rsc.step reads
    site_xmat: np.ndarray
    sensordata: np.ndarray
    qvel: np.ndarray


class FakeInputs(NamedTuple):
    steer: np.ndarray
    brake_p: np.ndarray
    drive: np.ndarray


def _slot(ay_g, yaw_deg=30.0, nw=4, braked=(0, 0, 1, 1)):
    """One slot moving at 20 m/s along the heading ``yaw_deg``, its trailer accelerometer (site 1, turned by
    the same yaw) reading a proper acceleration of ``ay_g`` to the left and gravity up."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    xmat = np.zeros((2, 9))
    xmat[1] = [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]
    sens = np.zeros(6)
    sens[3:6] = [0.0, ay_g * G, G]  # site frame: y left, z up (the accelerometer reads +g up at rest)
    qvel = np.zeros(6)
    qvel[:2] = 20.0 * c, 20.0 * s
    prm = rsc_default_parameters()
    R = rsc.new(1, nw)
    R.on[0], R.accel_adr[0], R.accel_site[0], R.period[0] = 1, 3, 1, 5
    R.braked[0] = braked
    R.tau_filter_s[0], R.tau_apply_s[0], R.tau_release_s[0] = prm["tau_filter_s"], prm["tau_apply_s"], prm["tau_release_s"]
    R.ay_on[0], R.ay_off[0], R.ay_full[0] = prm["ay_on_g"] * G, prm["ay_off_g"] * G, prm["ay_full_g"] * G
    R.p_max[0] = prm["p_max_kPa"] * 1e3
    h = speed_hold.new(1, nw)
    h.on[0] = 1
    u = FakeInputs(steer=np.zeros(1), brake_p=np.full((1, nw), 1e3), drive=np.full((1, nw), 500.0))
    return R, h, u, FakeViews(xmat, sens, qvel), prm


def _run(R, h, u, mj, n, dt=2e-3, j0=0):
    step = rsc.step  # compiled (called from Python, not inlined)
    sig = np.zeros((1, N_SIG))
    p = []
    for j in range(j0, j0 + n):
        u.brake_p[0] = 1e3  # the driver's (open loop) pressure, rewritten every step
        step(0, j, dt, u, R, h, sig, mj)
        p.append(u.brake_p[0].copy())
    return np.array(p), sig


def _reference(ay_of_step, prm, n, dt, period):
    """The RSC's law written out step by step (the test's reference): the brake pressure of a braked wheel
    (Pa above push-out; 0 while it does not brake) at each step."""
    f, active, d, p, out = 0.0, False, 0.0, 0.0, []
    a = 1.0 - math.exp(-period * dt / prm["tau_filter_s"])
    for j in range(n):
        if j % period == 0:
            f += (ay_of_step(j) - f) * a
            if not active and abs(f) > prm["ay_on_g"]:
                active = True
            elif active and abs(f) < prm["ay_off_g"]:
                active = False
            x = (abs(f) - prm["ay_off_g"]) / (prm["ay_full_g"] - prm["ay_off_g"])
            d = prm["p_max_kPa"] * 1e3 * min(max(x, 0.0), 1.0) if active else 0.0
        tau = prm["tau_apply_s"] if d > p else prm["tau_release_s"]
        p = d + (p - d) * math.exp(-dt / tau)
        if d == 0.0 and p < rsc.P_VENTED:
            p = 0.0
        out.append(p)
    return np.array(out)


def test_the_rsc_law_against_its_closed_forms():
    """At a steady 0.24 g: the filtered acceleration 0.24 (1 - exp(-t / tau_f)) at the ECU cycles, on past
    ay_on_g, the demand graded p_max (ay - off) / (full - off), the pressure first order toward it (the whole
    trace against the law written out here), only on the braked wheels, the drive off from the switch-on."""
    dt, ay = 2e-3, 0.24
    R, h, u, mj, prm = _slot(ay)
    p, sig = _run(R, h, u, mj, 1500, dt)
    k = 300  # ECU cycles done (at j = 0, 5, ..., 1495)
    f = ay * (1.0 - math.exp(-k * 5 * dt / prm["tau_filter_s"]))  # the filter's closed form
    assert sig[0, SIG_RSC_AY] == pytest.approx(f, rel=1e-12)
    dem = prm["p_max_kPa"] * 1e3 * (f - prm["ay_off_g"]) / (prm["ay_full_g"] - prm["ay_off_g"])
    assert R.demand[0] == pytest.approx(dem, rel=1e-9) and 0.0 < dem < prm["p_max_kPa"] * 1e3
    ref = _reference(lambda j: ay, prm, 1500, dt, 5)
    rsc_p = np.where(ref > 1e3, ref, 1e3)  # a braked wheel gets the larger of the driver's and the RSC's
    np.testing.assert_allclose(p[:, 2], rsc_p, rtol=1e-12)
    np.testing.assert_allclose(p[:, 3], rsc_p, rtol=1e-12)
    assert (p[:, :2] == 1e3).all()  # the unbraked wheels keep the driver's pressure
    assert p[-1, 2] == pytest.approx(dem, rel=1e-6)  # 3 s at a steady demand: reached
    assert sig[0, SIG_RSC] == pytest.approx(p[-1, 2])
    assert h.on[0] == 0 and (u.drive[0] == 0.0).all()  # the cruise control cancelled
    # switched on at the first ECU cycle whose filtered value passed ay_on_g
    j_on = 5 * math.ceil(-math.log(1.0 - prm["ay_on_g"] / ay) * prm["tau_filter_s"] / (5 * dt) - 1)
    assert ref[j_on - 1] == 0.0 and ref[j_on + 4] > 0.0


def test_the_rsc_switches_on_above_ay_on_and_off_below_ay_off():
    R, h, u, mj, prm = _slot(0.19)  # between off (0.17) and on (0.20): never on
    p, _ = _run(R, h, u, mj, 1000)
    assert R.active[0] == 0 and (p == 1e3).all() and h.on[0] == 1
    R, h, u, mj, prm = _slot(0.22)
    _run(R, h, u, mj, 1000)
    assert R.active[0] == 1
    mj.sensordata[4] = 0.18 * G  # down to 0.18 g: still on (hysteresis), the demand lower
    d0 = R.demand[0]
    _run(R, h, u, mj, 1000, j0=1000)
    assert R.active[0] == 1 and 0.0 < R.demand[0] < d0
    mj.sensordata[4] = 0.10 * G  # below off: off, the pressure vented to exactly 0, the driver's back
    p, sig = _run(R, h, u, mj, 1000, j0=2000)
    assert R.active[0] == 0 and R.p[0] == 0.0 and sig[0, SIG_RSC] == 0.0
    assert (p[-1] == 1e3).all()
    assert h.on[0] == 0  # the cruise control stays off once cancelled


def test_the_rsc_reads_the_lateral_acceleration_across_the_velocity():
    """Turning the whole slot (velocity, accelerometer frame) about z leaves the reading unchanged; a
    longitudinal acceleration alone reads none."""
    for yaw in (0.0, 30.0, 135.0, -100.0):
        R, h, u, mj, _ = _slot(0.22, yaw_deg=yaw)
        a = rsc.lateral_acceleration(mj, 3, 1)
        assert a == pytest.approx(0.22 * G, rel=1e-12)
    mj.sensordata[3:6] = [-0.3 * G, 0.0, G]
    assert rsc.lateral_acceleration(mj, 3, 1) == pytest.approx(0.0, abs=1e-12)


def test_the_rsc_key_in_a_scenario():
    scn = ROOT / "scenarios" / "standard" / "exit_ramp.toml"
    assert load_scenario(scn).rsc is None
    s = load_scenario(scn, ["rsc=true"])
    assert s.rsc.params == {k: v for k, v in rsc_default_parameters().items() if k != "units"}
    assert s.rsc.units == ("trailer",) and s.resolved["rsc"]["units"] == ["trailer"]
    s = load_scenario(scn, ['rsc={units=["tractor", "trailer"], p_max_kPa=150}'])
    assert s.rsc.units == ("tractor", "trailer") and s.rsc.params["p_max_kPa"] == 150.0
    for bad, field in (("rsc=1", "rsc"), ("rsc={p_max=1}", "rsc.p_max"), ('rsc={units=["dolly"]}', "rsc.units"),
                       ("rsc={ay_on_g=0.1, ay_off_g=0.2}", "rsc.ay_on_g"), ("rsc={p_max_kPa=-1}", "rsc.p_max_kPa")):
        with pytest.raises(TankmjError) as e:
            load_scenario(scn, [bad])
        assert field in str(e.value), bad
    assert rsc_from_value(False) is None
