"""The liquid as an FMU (tankmj.fmu; docs/fmu.md): built by pythonfmu, validated and simulated by FMPy.

References: tankmj's own liquid table (the kineto-static liquid is its lookup: force m f at the cg), and for
the slosh model an independent integration of the modes' equations (scipy's solve_ivp on the continuous
input) with the reaction written out here (tests/: the reference copy of the law).
"""

from __future__ import annotations

import json
import math
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy import simulate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from tankmj.cli import main  # noqa: E402
from tankmj.liquid import solver_for  # noqa: E402
from tankmj.liquid.cache import get_table  # noqa: E402
from tankmj.liquid.slosh import vehicle_slosh  # noqa: E402
from tankmj.liquid.solve import G, body_force  # noqa: E402
from tankmj.tank.configs import config  # noqa: E402

RHO = 1000.0
FILL = 0.5
H = 1e-3  # communication step (s)
T_END = 6.0
OUT = ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z", "cg_x", "cg_y", "cg_z", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz",
       "R_x", "R_y", "slosh_x", "slosh_y", "mass"]


def braking(t):
    """a_x ramps to -0.4 g in 0.5 s, holds, is released at 4 s (m/s^2); no lateral input."""
    ax = -0.4 * G * np.clip(t / 0.5, 0, 1) * (t < 4.0) - 0.4 * G * np.clip(1 - (t - 4.0) / 0.5, 0, 1) * (t >= 4.0)
    return ax, 0 * t, 0 * t, 0 * t, 0 * t


def lane_change(t):
    """One period of a 0.4 Hz sine of 0.3 g lateral, with a roll of 2 deg per 0.3 g and a little vertical input."""
    w = 2 * math.pi * 0.4
    on = (t < 2.5)
    ay = 0.3 * G * np.sin(w * t) * on
    return 0 * t, ay, 0.2 * np.sin(3.0 * t) * on, np.radians(2.0) * np.sin(w * t) * on, 0 * t


def inputs(history):
    t = np.arange(0.0, T_END + H / 2, H)
    ax, ay, az, roll, pitch = history(t)
    sig = np.zeros(len(t), dtype=[("time", float), ("a_x", float), ("a_y", float), ("a_z", float), ("roll", float),
                                  ("pitch", float)])
    sig["time"], sig["a_x"], sig["a_y"], sig["a_z"], sig["roll"], sig["pitch"] = t, ax, ay, az, roll, pitch
    return sig


def body_forces(sig):
    """f = g - a in the tank frame (m/s^2) for each input row: tankmj's body_force (in g) times g, less a_z."""
    f = np.array([body_force(r["a_x"] / G, r["a_y"] / G, r["roll"], r["pitch"]) for r in sig]) * G
    f[:, 2] -= sig["a_z"]
    return f


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    out = {}
    for model in ("kineto_static", "slosh"):
        path = d / f"t3_{model}.fmu"
        assert main(["fmu", "T3", "--fill", str(FILL), "--liquid-model", model, "--density", str(RHO),
                     "--out", str(path)]) == 0
        out[model] = path
    return out


@pytest.fixture(scope="module")
def table():
    return get_table(solver_for(config("T3"), RHO), FILL)


@pytest.fixture(scope="module")
def modes(table):
    return vehicle_slosh(config("T3"), FILL, table, RHO)


def simulate(path, history, **kw):
    sig = inputs(history)
    res = simulate_fmu(str(path), stop_time=T_END, step_size=H, output_interval=H, input=sig, output=OUT, **kw)
    return sig, res


def test_validates_and_describes_every_variable(built):
    for path in built.values():
        assert validate_fmu(str(path)) == []
        md = fmpy.read_model_description(str(path))
        for v in md.modelVariables:
            assert v.description, v.name
            if v.type == "Real":
                assert v.unit is not None, v.name
        assert md.coSimulation is not None and md.fmiVersion == "2.0"
        with zipfile.ZipFile(path) as z:
            cfg = json.loads(z.read("resources/tankmj_fmu.json"))
        assert cfg["fill"] == FILL and cfg["density_kg_m3"] == RHO


@pytest.mark.parametrize("history", [braking, lane_change])
def test_kineto_static_is_the_table_lookup(built, table, history):
    """Measured: the FMU's cg and inertia are the table's lookup to the last bit; force and moment m f at the cg."""
    sig, res = simulate(built["kineto_static"], history)
    f = body_forces(sig)[:-1]  # FMPy samples after doStep: the row at t_k+1 follows the inputs set at t_k
    r = res[1:]
    m = table.mass_kg
    expect = table.lookup_many(f)
    got = np.stack([r[n] for n in ("cg_x", "cg_y", "cg_z", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz")], 1)
    scale = np.abs(expect).max(0)
    assert np.max(np.abs(got - expect) / scale) < 1e-6
    F = m * f
    M = np.cross(expect[:, :3], F)
    for k, n in enumerate("xyz"):
        assert np.max(np.abs(r[f"F_{n}"] - F[:, k])) < 1e-6 * np.abs(F).max()
        assert np.max(np.abs(r[f"M_{n}"] - M[:, k])) < 1e-6 * np.abs(M).max()
    assert np.all(r["mass"] == pytest.approx(m, rel=1e-12))
    assert np.all(r["slosh_x"] == 0.0) and np.all(r["R_x"] == 0.0)


def slosh_reference(sig, modes, zeta, table):
    """The modes' slopes s_k (k = x, y) from s'' + 2 zeta w s' + w^2 (s - s_ks(t)) = 0 on the continuous (linear)
    input, by solve_ivp; the effective slopes, the table's state there, and the modes' reaction -m phi J s''."""
    t = sig["time"]
    f = body_forces(sig)
    ks = np.stack([f[:, 0] / f[:, 2], f[:, 1] / f[:, 2]], 1)
    w = np.array(modes.omega_rad_s)
    def rhs(tt, y):
        k = np.array([np.interp(tt, t, ks[:, 0]), np.interp(tt, t, ks[:, 1])])
        return np.r_[y[2:], -2 * zeta * w * y[2:] - w * w * (y[:2] - k)]
    sol = solve_ivp(rhs, (0.0, t[-1]), np.zeros(4), t_eval=t, rtol=1e-10, atol=1e-12, max_step=0.01)
    s, v = sol.y[:2].T, sol.y[2:].T
    acc = -2 * zeta * w * v - w * w * (s - ks)
    phi, J = np.array(modes.share), np.array(modes.dcg_dslope_m)
    eff = ks + phi * (s - ks)
    fe = np.stack([eff[:, 0] * f[:, 2], eff[:, 1] * f[:, 2], f[:, 2]], 1)
    state = table.lookup_many(fe)
    R = -table.mass_kg * phi * J * acc
    return s, ks, state, R, f


@pytest.mark.parametrize("history", [braking, lane_change])
def test_slosh_response_matches_an_independent_integration(built, table, modes, history):
    """Measured: the modal slope within 0.03 % (braking) and 0.19 % (lane change) of its swing, the cg within
    0.07 % and 0.11 % of its range, the reaction within 0.12 % and 0.19 % of its peak: the inputs held over
    each 1 ms step (FMPy samples them at the step's start) against the reference's continuous ones."""
    with zipfile.ZipFile(built["slosh"]) as z:
        cfg = json.loads(z.read("resources/tankmj_fmu.json"))
    assert cfg["modes"]["omega_rad_s"] == pytest.approx(list(modes.omega_rad_s), rel=1e-12)
    sig, res = simulate(built["slosh"], history)
    s, ks, state, R, f = slosh_reference(sig, modes, cfg["damping_ratio"], table)
    r = res[1:]
    # the FMU's modal slope at t_k+1: its amplitude plus the kineto-static slope of the inputs it held (t_k's)
    k = 0 if history is braking else 1
    n = "xy"[k]
    s_fmu = r[f"slosh_{n}"] + ks[:-1, k]
    amp = np.abs(s[:, k] - ks[:, k]).max()
    assert amp > 0.05  # a real response: the modes swing by more than 0.05 in slope
    assert np.max(np.abs(s_fmu - s[1:, k])) < 0.01 * amp
    cg = r[f"cg_{n}"]
    span = np.ptp(state[:, k])
    assert np.max(np.abs(cg - state[1:, k])) < 0.01 * span
    assert np.max(np.abs(r[f"R_{n}"] - R[1:, k])) < 0.01 * np.abs(R[:, k]).max()
    F = table.mass_kg * f[1:, k] + R[1:, k]
    assert np.max(np.abs(r[f"F_{n}"] - F)) < 0.01 * np.abs(F).max()



def test_slosh_modes_are_driven_at_their_masses_heights(built, modes):
    """Each mode follows the body force at its mass's height, as in the vehicle kernel: at the tank-frame point
    r = (0, 0, h) of a tank whose origin's body force is f_O, with angular velocity w and acceleration alpha,
    f(r) = f_O - alpha x r - w x (w x r) (rigid-body kinematics, written out here with numpy's cross). Held
    steps of alpha_x, alpha_y and omega_x from rest (no translation): each mode rings about its own slope
    f_x(r) / f_z(r) (resp. f_y / f_z), so its amplitude (slope less that) is the damped oscillator's closed form
    -s_ks exp(-zeta w t) (cos w_d t + zeta w / w_d sin w_d t) at every step (exact: the inputs are constant).
    Driven at the tank origin both amplitudes would stay 0."""
    with zipfile.ZipFile(built["slosh"]) as z:
        cfg = json.loads(z.read("resources/tankmj_fmu.json"))
    zeta = cfg["damping_ratio"]
    t_end = 3.0
    t = np.arange(0.0, t_end + H / 2, H)
    alpha, omega = np.array([0.6, -5.0, 0.0]), np.array([0.5, 0.0, 0.0])  # (T3 50 %: masses at 0.004 m and 0.27 m)
    names = ["alpha_x", "alpha_y", "alpha_z", "omega_x", "omega_y", "omega_z"]
    sig = np.zeros(len(t), dtype=[("time", float), *((n, float) for n in names)])
    sig["time"] = t
    for n, v in zip(names, (*alpha, *omega)):
        sig[n] = v
    res = simulate_fmu(str(built["slosh"]), stop_time=t_end, step_size=H, output_interval=H, input=sig,
                       output=["slosh_x", "slosh_y"])
    f_o = np.array([0.0, 0.0, -G])
    for k, n in enumerate("xy"):
        r = np.array([0.0, 0.0, modes.height_m[k]])
        f = f_o - np.cross(alpha, r) - np.cross(omega, np.cross(omega, r))
        ks = f[k] / f[2]
        w = modes.omega_rad_s[k]
        wd, sig_ = w * math.sqrt(1 - zeta ** 2), zeta * w
        tt = res["time"][1:]
        expected = -ks * np.exp(-sig_ * tt) * (np.cos(wd * tt) + sig_ / wd * np.sin(wd * tt))
        assert abs(ks) > 1e-3  # a drive that the origin's body force (0, 0, -g) does not have
        np.testing.assert_allclose(res[f"slosh_{n}"][1:], expected, rtol=0, atol=1e-6 * abs(ks))

def test_parameters_rebuild_the_liquid(built):
    sig, res = simulate(built["kineto_static"], lambda t: (0 * t, 0 * t, 0 * t, 0 * t, 0 * t),
                        start_values={"fill": 0.7})
    other = get_table(solver_for(config("T3"), RHO), 0.7)
    assert res["mass"][-1] == pytest.approx(other.mass_kg, rel=1e-12)
    np.testing.assert_allclose(res["cg_z"][-1], other.lookup(0.0, 0.0, -1.0)[2], rtol=1e-12)


def test_runs_in_a_host_without_python(built, tmp_path):
    """A C program (tests/data/fmu_host.c) that only speaks FMI runs the FMU: the host loads libpython
    (LD_PRELOAD, docs/fmu.md) and finds tankmj on PYTHONPATH. Its numbers are FMPy's run of the same input."""
    import os
    import shutil
    import subprocess
    import sysconfig
    from pathlib import Path

    cc = shutil.which("cc") or shutil.which("gcc")
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("LDLIBRARY") or "")
    if cc is None or not lib.name.endswith(".so") or not lib.is_file():
        pytest.skip("needs a C compiler and a shared libpython")
    host = tmp_path / "fmu_host"
    subprocess.run([cc, "-O1", "-o", str(host), str(Path(__file__).parent / "data" / "fmu_host.c"), "-ldl"], check=True)
    d = tmp_path / "fmu"
    with zipfile.ZipFile(built["slosh"]) as z:
        z.extractall(d)
    md = fmpy.read_model_description(str(built["slosh"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    import tankmj

    env = {**os.environ, "LD_PRELOAD": str(lib),
           "PYTHONPATH": os.pathsep.join([str(Path(tankmj.__file__).parents[1]), *sys_path_sites()])}
    out = subprocess.run([str(host), str(d / "binaries" / "linux64" / "TankmjLiquid.so"), md.guid,
                          (d / "resources").as_uri(), *(str(vr[n]) for n in ("a_x", "F_x", "cg_x", "slosh_x"))],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    rows = [line.split() for line in out.stdout.splitlines() if line.startswith("t ")]
    assert len(rows) == 6
    # the same input in FMPy (the host's: a_x = -3 m/s^2 until 3 s, steps of 0.01 s)
    t = np.arange(0.0, 6.0 + 1e-9, 0.01)
    sig = np.zeros(len(t), dtype=[("time", float), ("a_x", float)])
    sig["time"], sig["a_x"] = t, np.where(t < 3.0 - 1e-9, -3.0, 0.0)
    res = simulate_fmu(str(built["slosh"]), stop_time=6.0, step_size=0.01, output_interval=0.01, input=sig,
                       output=["F_x", "cg_x", "slosh_x"])
    for row in rows:
        k = int(round(float(row[1]) / 0.01))
        assert float(row[3]) == pytest.approx(res["F_x"][k], abs=0.06)  # printed to 0.1 N
        assert float(row[6]) == pytest.approx(res["cg_x"][k], abs=6e-5)  # printed to 0.1 mm


def sys_path_sites():
    import site

    return [p for p in site.getsitepackages() if p]


def test_a_mesh_tank_travels_in_its_fmu(tmp_path):
    """An FMU of a mesh tank carries the placed mesh; its liquid is the mesh's table, also after a fill change
    (the tank rebuilt from the FMU's own resources)."""
    from tankmj.tank.configs import resolve

    path = tmp_path / "t3c.stl"
    config("T3").mesh(32, 40).export(path)
    fmu = tmp_path / "mesh.fmu"
    assert main(["fmu", str(path), "--fill", "0.4", "--density", str(RHO), "--out", str(fmu)]) == 0
    assert validate_fmu(str(fmu)) == []
    tank = resolve(str(path))
    for fill, start in ((0.4, {}), (0.6, {"fill": 0.6})):
        tb = get_table(solver_for(tank, RHO), fill)
        sig, res = simulate(fmu, braking, start_values=start)
        expect = tb.lookup_many(body_forces(sig)[:-1])
        np.testing.assert_allclose(res["cg_x"][1:], expect[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(res["I_yy"][1:], expect[:, 4], rtol=1e-9)
