"""The dynamic liquid in a tank with bulkheads (liquid_model = "slosh" with compartments; docs/slosh.md
"Compartments").

- a three-compartment T3 (fills 0.3, 0.7, 0.5) runs a lane change with a pair of modes per compartment
  (6 mode records in the kernel); the liquid's mass never changes and the compartments' masses sum to it;
- each compartment's modes, free in the kernel's own step, ring at their own frequency and keep their
  energy undamped, independently of the others;
- one compartment: the kernel's N-record step is main's two-mode step (a transcription of it here) to
  1e-12, and a tank declared as one compartment (fill = [0.5]) runs as the plain tank;
- the batch engine (padding 2- and 6-record vehicles into one batch, slots reloaded; and a sweep through
  `tankmj sweep`'s batch engine) gives the serial runs' metrics to the last digit, as docs/sweeps.md
  states for the batch engine;
- each compartment's lateral frequency is `tankmj slosh` of its section at its fill (T3 is prismatic:
  its roll section is every compartment's), its longitudinal one the rectangle of its length (closed form);
- an end compartment with a shaped head (T5) takes the rectangle of its length and mean depth, a baffled
  compartment the frequency of its longest bay.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from tankmj.liquid.slosh import tank_modes
from stepping import step
from tankmj.sim.build import build
from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario
from tankmj.tank.configs import config as load_config
from tankmj.vehicle import liquid_step as L
from tankmj.vehicle.physics import n_modes

ROOT = Path(__file__).resolve().parents[1]
LANE = ROOT / "scenarios/standard/lane_change.toml"
DESIGN = ROOT / "docs/examples/T3_three_compartments.toml"
FILLS = (0.3, 0.7, 0.5)
C3 = (f'tank="{DESIGN.as_posix()}"', f"fill={list(FILLS)}")
SLOSH = 'liquid_model="slosh"'
G = 9.80665


@lru_cache(maxsize=None)
def _run(*overrides):
    r = run_one(load_scenario(LANE, list(overrides)), records=True)
    assert r["status"] == "completed"
    return r


def test_three_compartments_lane_change_keeps_the_liquid_mass():
    scn = load_scenario(LANE, [*C3, SLOSH, "duration_s=4"])
    b = build(scn)
    veh, table, tank = b.vehicle, b.table, b.tank
    m = veh.slosh
    assert m.n_modes == 6 and n_modes(veh.params) == 6 and n_modes(veh.state) == 6
    assert m.labels == ("c1", "c2", "c3") and m.fills == FILLS
    M = table.mass_kg
    assert sum(m.masses[0::2]) == pytest.approx(M, rel=1e-12)
    vols = [tank.compartment(a, b).volume for a, b in tank.compartment_ranges]
    assert M == pytest.approx(scn.density_kg_m3 * sum(f * v for f, v in zip(FILLS, vols)), rel=1e-12)
    b = veh.liquid_body
    m0, sub0 = float(veh.model.body_mass[b]), float(veh.model.body_subtreemass[0])
    veh.reset(scn.speed_m_s)
    for _ in range(3000):
        veh.steer_cmd = 0.03 * math.sin(2 * math.pi * 0.4 * veh.data.time)
        step(veh)
    assert float(veh.model.body_mass[b]) == m0 == pytest.approx(M, rel=1e-12)
    assert float(veh.model.body_subtreemass[0]) == sub0
    e = veh.state.slosh[0, :, L.SL_S] - veh.state.slosh[0, :, L.SL_KS]
    assert np.all(np.abs(e[1::2]) > 1e-4)  # every compartment's lateral mode is ringing
    # the whole run: the kineto-static liquid against the dynamic one, per compartment fields
    sl, ks = _run(*C3, SLOSH, "duration_s=4"), _run(*C3, "duration_s=4")
    rec = sl["records"]
    tot = sum(rec[f"slosh_cg_y_c{j}_m"] for j in (1, 2, 3))
    assert np.allclose(rec["slosh_cg_y_m"], tot, rtol=0, atol=1e-15)
    assert max(np.max(np.abs(rec[f"slosh_cg_y_c{j}_m"])) for j in (1, 2, 3)) > 1e-3
    assert sl["metrics"]["ltr_peak"] != pytest.approx(ks["metrics"]["ltr_peak"], rel=1e-3)
    assert max(ks["metrics"]["slosh_cg_peak_m"]) == 0.0
    assert [c["name"] for c in sl["slosh"]["compartments"]] == ["c1", "c2", "c3"]


@njit(cache=False)
def _free(prm, sl, f, n, out):
    for i in range(n):
        L.slosh_step(0, prm, sl, f[0] / f[2], f[1] / f[2], f[0] / f[2], f[1] / f[2])
        for k in range(sl.shape[0]):
            out[i, k, 0], out[i, k, 1] = sl[k, L.SL_S] - sl[k, L.SL_KS], sl[k, L.SL_V]


def test_each_compartments_modes_ring_free_at_their_frequency_and_keep_their_energy():
    veh = build(load_scenario(LANE, [*C3, SLOSH, "slosh_damping_ratio=0.0"])).vehicle
    prm, w = veh.params, np.sqrt(veh.params.sl_w2[0])
    assert len(set(np.round(w, 6))) == 6  # six different frequencies
    dt = float(prm.dt[0])  # sl_T is the vehicle's step's transition
    n = round(30.0 / dt)
    for i in range(6):
        sl = np.zeros((6, L.SL_N))
        sl[i, L.SL_S] = 0.05
        out = np.zeros((n, 6, 2))
        _free(prm, sl, np.array([0.0, 0.0, -G]), n, out)
        e, v = out[:, i, 0], out[:, i, 1]
        E = 0.5 * v**2 + 0.5 * w[i] ** 2 * e**2
        assert np.max(np.abs(E / E[0] - 1)) < 1e-9
        assert np.all(np.delete(out, i, axis=1) == 0.0)  # the others stay at rest
        t = (np.arange(n) + 1) * dt
        up = np.flatnonzero((e[:-1] < 0) & (e[1:] >= 0))
        tz = t[up] - e[up] / (e[up + 1] - e[up]) * dt
        assert 1 / np.mean(np.diff(tz)) == pytest.approx(w[i] / (2 * math.pi), rel=1e-3)


def _main_two_mode_step(p, sl, fx, fy, fz):
    """main's (54fb5f1) slosh_advance and reaction force, transcribed: two modes, scalar sl_mass (``p``:
    the vehicle's one-slot Params)."""
    ks0, ks1 = fx / fz, fy / fz
    for k in range(2):
        ks = ks0 if k == 0 else ks1
        T = p.sl_T[0, k]
        e, v = sl[k, 0] - ks, sl[k, 1]
        e1 = T[0] * e + T[1] * v
        v1 = T[2] * e + T[3] * v
        sl[k, 0], sl[k, 1], sl[k, 2] = ks + e1, v1, ks
        sl[k, 3] = -p.sl_c[0, k] * v1 - p.sl_w2[0, k] * e1
        sl[k, 4] = p.sl_phi[0, k] * p.sl_J[0, k] * e1
    ph = p.sl_phi[0]
    F = [-p.sl_mass[0, 0] * p.sl_phi[0, k] * p.sl_J[0, k] * sl[k, 3] for k in range(2)]
    return ks0 + ph[0] * (sl[0, 0] - ks0), ks1 + ph[1] * (sl[1, 0] - ks1), F


@njit(cache=False)
def _one_step(prm, sl, f, out):
    p, q = f[0] / f[2], f[1] / f[2]
    a, b = L.slosh_step(0, prm, sl, p, q, p, q)
    out[0], out[1] = a, b


def test_one_compartment_is_mains_two_mode_slosh():
    veh = build(load_scenario(LANE, [SLOSH])).vehicle
    prm = veh.params
    assert n_modes(prm) == 2 and tuple(prm.sl_w[0]) == veh.slosh.share and tuple(prm.sl_frac[0]) == (1.0, 1.0)
    rng = np.random.default_rng(13)
    sl_new = np.zeros((2, L.SL_N))
    sl_old = np.zeros((2, 5))
    out = np.zeros(2)
    for _ in range(2000):
        f = np.array([rng.normal(0, 3), rng.normal(0, 3), -G + rng.normal(0, 1)])
        _one_step(prm, sl_new, f, out)
        sp, sq, F = _main_two_mode_step(prm, sl_old, *f)
        assert abs(out[0] - sp) <= 1e-12 * max(1.0, abs(sp)) and abs(out[1] - sq) <= 1e-12 * max(1.0, abs(sq))
        assert np.allclose(sl_new[:, :5], sl_old, rtol=1e-12, atol=1e-15)
        Fn = [-prm.sl_mass[0, k] * prm.sl_phi[0, k] * prm.sl_J[0, k] * sl_new[k, L.SL_A] for k in range(2)]
        assert np.allclose(Fn, F, rtol=1e-12, atol=0)


def test_a_tank_declared_as_one_compartment_runs_as_the_plain_tank():
    plain, one = _run(SLOSH, "duration_s=4"), _run(SLOSH, "duration_s=4", "fill=[0.5]")
    a, b = plain["slosh"], one["slosh"]
    assert "compartments" not in a and [c["name"] for c in b["compartments"]] == ["c1"]
    # the kernel's frequencies carry sqrt(J_sec / |J|) (LiquidBody.kernel_modes), J the two paths' own (below,
    # 2e-3 apart): 1e-3
    assert b["frequency_hz"] == pytest.approx(a["frequency_hz"], rel=1e-3)
    assert b["share"] == pytest.approx(a["share"], rel=1e-9)
    assert b["height_m"] == pytest.approx(a["height_m"], rel=1e-9)
    # J: the compartment's own solver against the table's interpolant (~1e-4 apart)
    assert b["dcg_dslope_m"] == pytest.approx(a["dcg_dslope_m"], rel=2e-3)
    assert one["metrics"]["ltr_peak"] == pytest.approx(plain["metrics"]["ltr_peak"], rel=2e-3)
    x, y = one["metrics"]["slosh_cg_peak_m"], plain["metrics"]["slosh_cg_peak_m"]
    assert x[1] == pytest.approx(y[1], rel=5e-3)
    # the longitudinal mode (0.107 Hz, 2 % damping) still rings from the first step of the settling, where
    # the accelerometer reads ~1e-16 (the vehicle is released in free fall) and its sign decides whether the
    # liquid reads the table at that noise's slopes: +8e-16 for the plain tank, -6e-17 for this one
    # (liquid_step.liquid_after_step); 2.2 % apart at 4 s
    assert x[0] == pytest.approx(y[0], rel=0.05)


def test_batch_with_mixed_mode_counts_agrees_with_serial():
    from tankmj.sim.runner import run_many
    from test_batch import _numbers

    # docs/sweeps.md: the batch engine equals serial runs to the last digit (a slot takes the single run's
    # native steps); a padded mode record adds exact zeros, so that holds with mixed mode counts too
    over = ((*C3, SLOSH), (SLOSH,), C3, (*C3[:1], "fill=0.5", SLOSH))
    scns = [load_scenario(LANE, [*o, "duration_s=3"]) for o in over]
    single = [_run(*o, "duration_s=3") for o in over]
    for batch in (run_many(scns), run_many(scns, slots=2)):  # all at once (padded to 6), and slots reloaded
        for a, b in zip(single, batch):
            assert b["status"] == a["status"] == "completed"
            assert _numbers(b["metrics"]) == _numbers(a["metrics"])
        assert batch[0]["metrics"]["slosh_cg_peak_m"][1] > 0.01


def test_compartment_frequencies_are_those_of_their_sections():
    b = build(load_scenario(LANE, [*C3, SLOSH]))
    veh, tank = b.vehicle, b.tank
    d = veh.slosh.to_dict()["compartments"]
    t3 = load_config("T3")
    for c, fl, (x0, x1) in zip(d, FILLS, tank.compartment_ranges):
        assert c["fill"] == fl
        # `tankmj slosh T3 --fill fl`: T3 is prismatic, its roll section is every compartment's
        res = tank_modes(t3, fl, n_modes=4)
        lat = next(m for m in res.lateral.modes if m.mass_per_m > 0)
        # (the kernel's frequencies are consistent with the 3D liquid's statics, LiquidBody.kernel_modes: the
        # compartment's own solver's J against the roll section's W^3 / (12 A), 1e-4 apart for a prism)
        assert c["lateral_hz"] == pytest.approx(lat.frequency_hz, rel=1e-4)
        # the compartment's piece of the centre plane is a rectangle of its length, depth = the level; the
        # 3D liquid's statics give it the section's mean depth A / W: within 3 % of that rectangle's mode
        # (exact in the long-wave limit, the piece's k h ~ 0.6-0.9 here)
        k = math.pi / (x1 - x0)
        h_mean = res.lateral.area_m2 / res.lateral.free_surface_width_m
        f = math.sqrt(G * k * math.tanh(k * h_mean)) / (2 * math.pi)
        assert c["longitudinal_hz"] == pytest.approx(f, rel=0.03)
        f_level = math.sqrt(G * k * math.tanh(k * res.level_m)) / (2 * math.pi)
        assert c["longitudinal_hz"] < f_level  # the strip at the centre plane has the deepest depth


def test_the_log_has_each_compartments_modes(tmp_path):
    from tankmj.log.reader import read_timeseries

    out = tmp_path / "c3.mcap"
    r = run_one(load_scenario(LANE, [*C3, SLOSH, "duration_s=1", "settle_s=0.5"]), out=out)
    assert r["status"] == "completed"
    t, L = read_timeseries(out, "/liquid")
    names = [f"slosh_{c}_c{j}" for j in (1, 2, 3) for c in "xy"] + [f"slosh_cg_{c}_c{j}_m" for j in (1, 2, 3) for c in "xy"]
    assert all(n in L for n in names)
    assert np.allclose(L["slosh_cg_y_m"], sum(L[f"slosh_cg_y_c{j}_m"] for j in (1, 2, 3)), rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(L["slosh_y_c2"])) > 0


class _ExactTable:
    """The few things compartment_slosh asks of a table, from exact solves (no table build)."""

    def __init__(self, cs):
        self.cs, self.fill = cs, cs.fill
        self.mass_kg = cs.solve_direction(np.array([0.0, 0.0, -1.0]), cs.fill, with_static=False).mass_kg

    def lookup(self, fx, fy, fz):
        return self.cs.solve_direction(np.array([fx, fy, fz]), self.fill, with_static=False).cg_m


@pytest.mark.parametrize("name, bulkheads, baffles", [("T5", (-2.5, 2.5), ()), ("T3", (-2.44, 2.44), (-5.0,))])
def test_shaped_heads_and_baffles_in_compartments(name, bulkheads, baffles):
    from tankmj.liquid.compartments import CompartmentSolver
    from tankmj.liquid.slosh import _mean_depth, compartment_slosh, longitudinal_piece
    from tankmj.liquid.solve import LiquidSolver

    tank = load_config(name).set_partitions(bulkheads=bulkheads, baffles=baffles)
    fills = (0.4, 0.6, 0.5)
    m = compartment_slosh(tank, fills, _ExactTable(CompartmentSolver(tank, fills, 1000.0)), 1000.0)
    for j, ((x0, x1), fl) in enumerate(zip(tank.compartment_ranges, fills)):
        ct = tank.compartment(x0, x1)
        c = float(LiquidSolver(ct, 1000.0).level(np.array([0.0, 0.0, 1.0]), fl, guess=False)[0])
        sym = longitudinal_piece(tank.long, x0, x1)[0] is not None
        if ct.baffles:  # the longest bay of the compartment (T3's rear one: 2.56 m of its 4.875 m): a rectangle
            b0, b1 = max(ct.bays(x0, x1), key=lambda b: b[1] - b[0])  # piece of T3's flat-ended centre plane, so
            kb = math.pi / (b1 - b0)  # its FE mode is the rectangle's closed form to the FE's accuracy
            assert m.omega_rad_s[2 * j] == pytest.approx(math.sqrt(G * kb * math.tanh(kb * _mean_depth(ct, b0, b1, c))), rel=1e-6)
            assert m.frequency_hz[2 * j] > 1.5 * m.frequency_hz[2 * j + 2]
        elif not sym:  # an end compartment with a shaped head: the rectangle of its length and mean depth
            assert name == "T5" and j != 1
            k = math.pi / (x1 - x0)
            assert m.omega_rad_s[2 * j] == pytest.approx(math.sqrt(G * k * math.tanh(k * _mean_depth(tank, x0, x1, c))), rel=1e-12)
        else:
            assert j == 1 or name == "T3"
        assert 0.3 < m.frequency_hz[2 * j + 1] < 0.8 and 0 < m.weights[2 * j] < 1 and 0 < m.weights[2 * j + 1] < 1


def test_batch_records_are_padded_and_a_larger_count_is_one_clear_error():
    from tankmj.errors import TankmjError
    from tankmj.liquid.slosh import VehicleSlosh
    from tankmj.sim.slots import Slots
    from tankmj.vehicle.model import Vehicle

    six = VehicleSlosh(fill=0.5, omega_rad_s=(0.7, 3.5, 0.8, 3.9, math.nan, math.nan), share=(0.98,) * 4 + (0.0,) * 2,
                       height_m=(0.1,) * 4 + (math.nan,) * 2, dcg_dslope_m=(-2.0, -0.4) * 2 + (0.0,) * 2, mass_kg=1e4,
                       mode_mass_kg=(6e3,) * 2 + (4e3,) * 2 + (0.0,) * 2, weight=(0.5,) * 4 + (0.0,) * 2,
                       compartments=("c1", "c2", "c3"), fills=(0.5, 0.5, 1.0))
    vs = [Vehicle() for _ in range(3)]
    vs[1].set_slosh(six, 0.02)
    assert n_modes(vs[1].params) == n_modes(vs[1].state) == 6 and n_modes(vs[0].params) == 2
    assert np.all(vs[1].params.sl_T[0, 4:] == 0.0)  # the full compartment: records that do nothing
    for v in vs:
        v.reset(10.0)
    b = Slots(vs[:2]).kernel
    assert n_modes(b.params) == n_modes(b.state) == 6
    assert np.all(b.params.sl_w2[0] == 0.0) and np.array_equal(b.params.sl_w2[1], vs[1].params.sl_w2[0])
    s = Slots([vs[0], vs[2]])
    with pytest.raises(TankmjError) as e:
        s.load(0, vs[1])
    assert e.value.field == "liquid_model" and "\n" not in str(e.value)


def test_a_sweep_with_slosh_in_compartments_batch_equals_serial(tmp_path):
    import csv

    from tankmj.sweep import run_sweep

    sw = tmp_path / "s.toml"
    sw.write_text(f'base = "{LANE.as_posix()}"\nset = {{duration_s = 1.5, settle_s = 0.5, liquid_model = "slosh", '
                  f'tank = "{DESIGN.as_posix()}"}}\n[axes]\nfill = [[0.3, 0.7, 0.5], 0.5]\n')
    rows = {}
    for eng in ("serial", "batch"):
        run_sweep(sw, tmp_path / eng, engine=eng, progress=False)
        with open(tmp_path / eng / "results.csv") as fh:
            rows[eng] = {r["run_id"]: r for r in csv.DictReader(fh)}
    assert rows["serial"].keys() == rows["batch"].keys() and len(rows["batch"]) == 2
    for rid, a in rows["serial"].items():
        b = rows["batch"][rid]
        assert a["status"] == "completed"
        assert {k: v for k, v in b.items() if k != "wall_s"} == {k: v for k, v in a.items() if k != "wall_s"}
