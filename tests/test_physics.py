"""The compiled force laws: the Magic Formula against the numpy reference (tests/reference_tire.py), the
eigen/quaternion helpers against numpy/MuJoCo, the table lookup against the table, the liquid body's
inertial frame as MuJoCo applies it."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numba import njit

from reference_tire import forces
from tankmj.sim.slots import Slots
from tankmj.vehicle import magic_formula as MF
from tankmj.vehicle import liquid_step, physics
from tankmj.vehicle import road as RD
from tankmj.vehicle.model import Vehicle
from tankmj.vehicle.tire import default_tire, read_tir, tire_file


@pytest.mark.parametrize("name", ["truck_315_80R22.5_PAC2002.tir", "truck_335_65R22.5_G275MSA_95psi_MF5.tir"])
def test_tire_forces_match_numpy(name):
    p = default_tire() if "PAC2002" in name else read_tir(tire_file(name))
    c = MF.coef_vector(p)
    rng = np.random.default_rng(3)
    k, a, fz = rng.uniform(-1, 1, 2000), rng.uniform(-0.6, 0.6, 2000), rng.uniform(0, 90000, 2000)
    out = MF.tire_forces_array(c, k, a, fz, 0.0)
    ref = forces(p, k, a, fz)
    scale = np.max(np.abs(ref.fx)) + 1.0
    assert np.max(np.abs(out[:, 0] - ref.fx)) < 1e-9 * scale
    assert np.max(np.abs(out[:, 1] - ref.fy)) < 1e-9 * scale
    assert np.max(np.abs(out[:, 2] - ref.mz)) < 1e-9 * (np.max(np.abs(ref.mz)) + 1.0)


def test_sym_eig3_matches_numpy():
    rng = np.random.default_rng(5)
    for _ in range(200):
        M = rng.normal(size=(3, 3))
        A0 = M @ M.T + np.diag(rng.uniform(0, 3, 3))
        if rng.uniform() < 0.3:  # near-degenerate: two equal moments (a cylinder's), slightly perturbed
            w, Q = np.linalg.eigh(A0)
            A0 = Q @ np.diag([w[0], w[0] * (1 + 1e-9), w[2]]) @ Q.T
        A, V = A0.copy(), np.empty((3, 3))
        liquid_step.sym_eig3(A, V)
        np.testing.assert_allclose(np.sort(np.diag(A)), np.linalg.eigvalsh(A0), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(V @ np.diag(np.diag(A)) @ V.T, A0, atol=1e-10 * np.abs(A0).max())
        assert np.linalg.det(V) == pytest.approx(1.0, abs=1e-12)


def test_mat2quat_matches_mujoco():
    import mujoco

    rng = np.random.default_rng(6)
    for _ in range(200):
        q0 = rng.normal(size=4)
        q0 /= np.linalg.norm(q0)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, q0)
        q = np.empty(4)
        liquid_step.mat2quat(R.reshape(3, 3), q)
        assert min(np.abs(q - q0).max(), np.abs(q + q0).max()) < 1e-12


def _numpy_lookup(t, f):
    """Reference: the table's bicubic lookup written in plain numpy (the package has only the compiled one)."""
    a = t.arrays()
    p, q = f[:, 0] / f[:, 2], f[:, 1] / f[:, 2]
    sgn = np.ones((len(p), 9))
    sgn = np.where((p < 0)[:, None], sgn * a.sign_p, sgn)
    sgn = np.where((q < 0)[:, None], sgn * a.sign_q, sgn)
    p, q = np.minimum(np.abs(p), a.p_max), np.minimum(np.abs(q), a.q_max)
    i = np.clip(np.searchsorted(a.P, p, side="right") - 1, 0, len(a.P) - 2)
    j = np.clip(np.searchsorted(a.Q, q, side="right") - 1, 0, len(a.Q) - 2)
    s, u = (p - a.P[i]) * a.iP[i], (q - a.Q[j]) * a.iQ[j]
    w = (s[:, None] ** np.arange(4))[:, :, None] * (u[:, None] ** np.arange(4))[:, None, :]
    return np.einsum("nk,nkv->nv", w.reshape(len(s), 16), a.C[i, j])[:, :9] * sgn


def test_compiled_table_lookup_matches_numpy_reference():
    from tankmj.liquid.solve import LiquidSolver
    from tankmj.liquid.table import LiquidTable
    from tankmj.tank.configs import config

    t = LiquidTable(LiquidSolver(config("T3")), 0.5)
    rng = np.random.default_rng(7)
    F = np.c_[rng.uniform(-1.2, 1.2, 300), rng.uniform(-1.2, 1.2, 300), -rng.uniform(0.8, 1.2, 300)]
    ref = _numpy_lookup(t, F)
    np.testing.assert_allclose(t.lookup_many(F), ref, rtol=1e-12, atol=1e-9)
    for k in range(0, 300, 37):
        np.testing.assert_allclose(t.lookup(*F[k]), ref[k], rtol=1e-12, atol=1e-9)


def test_liquid_body_inertial_frame_follows_the_table():
    """The liquid body is compiled without MuJoCo's sameframe shortcut, so the principal axes the kernel
    writes for a tilted liquid are the ones MuJoCo integrates with: the world inertia MuJoCo forms (from
    its own ximat) equals the table's tensor turned into the world."""
    import mujoco

    from tankmj.liquid.solve import LiquidSolver
    from tankmj.liquid.table import LiquidTable
    from tankmj.tank.configs import config

    table = LiquidTable(LiquidSolver(config("T3")), 0.5)
    v = Vehicle(liquid=table)
    b = v.liquid_body
    assert v.model.body_sameframe[b] == 0
    v.set_cargo(table.mass_kg, table.static_cg_m, table.lookup(0.0, 0.0, -1.0)[3:9])
    v.reset(22.0)
    v.steer_cmd = np.radians(3.0)
    v.brake_torque[:] = 4000.0
    assert Slots.of(v).advance(3000)
    liq = v.liquid_state.copy()
    assert abs(liq[6]) + abs(liq[7]) + abs(liq[8]) > 1.0  # products of inertia: the liquid is tilted
    mujoco.mj_forward(v.model, v.data)
    d = v.data
    R_inertial = d.ximat[b].reshape(3, 3)  # MuJoCo's own inertial frame of the body, world
    I_world = R_inertial @ np.diag(v.model.body_inertia[b]) @ R_inertial.T
    R_body = d.xmat[b].reshape(3, 3)
    xx, yy, zz, xy, xz, yz = liq[3:9]
    I_tab = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    np.testing.assert_allclose(I_world, R_body @ I_tab @ R_body.T, atol=1e-6 * np.abs(I_tab).max())
    np.testing.assert_allclose(d.xipos[b], d.xpos[b] + R_body @ liq[:3], atol=1e-9)


def _wheels_case(nt, relax, seed):
    """``nt`` single-tyre wheels (one hub site, body and spin dof each) at random poses and velocities, as
    the structures and views :func:`physics._wheels` reads (slot 0)."""
    rng = np.random.default_rng(seed)
    a = np.arange(nt)
    e = np.zeros(0, np.int64)
    ix = physics.Index(hub_site=a, hub_body=a, wheel_body=a, spin_dof=a, wheel_axle=np.zeros(nt, np.int64),
                       tyre_start=a, tyre_count=np.ones(nt, np.int64), tyre_offset=np.zeros(nt),
                       tyre_mirror=rng.integers(0, 2, nt), bounce_q=e, roll_q=e, bounce_d=e, roll_d=e, steer_q=e,
                       steer_d=e, steer_wheel=e, fw_roll_q=0, fw_roll_d=0, accel=0, liquid_body=0, tank_site=0,
                       relax=relax)
    p = physics.new_params(1, 1, nt)
    c = MF.coef_vector(default_tire(), 0.5)
    p.tyre["coef"][0, :, :nt] = c[:, None]
    p.dt[0], p.spin_eps[0] = 0.002, 0.1
    u = physics.new_inputs(1, nt)
    x = physics.new_state(1, nt, 0)
    x.tyre["slip"][0, :, :nt] = rng.uniform(-0.05, 0.05, (2, nt))
    yaw, roll = rng.uniform(-np.pi, np.pi, nt), rng.uniform(-0.05, 0.05, nt)
    xmat = np.zeros((nt, 9))
    for w in range(nt):  # the hub frame: yaw about z, then roll about its x (the spin axis is its y)
        cz, sz, cr, sr = np.cos(yaw[w]), np.sin(yaw[w]), np.cos(roll[w]), np.sin(roll[w])
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        xmat[w] = (Rz @ Rx).ravel()
    xpos = np.zeros((nt, 3))
    xpos[:, :2] = rng.uniform(-5, 5, (nt, 2))
    xpos[:, 2] = 0.5 - rng.uniform(0.0, 0.04, nt)  # most on the ground, deflected up to 4 cm
    cvel = np.zeros((nt, 6))
    cvel[:, :3] = rng.normal(0, 0.1, (nt, 3))
    cvel[:, 3:5] = rng.uniform(-20, 20, (nt, 2))
    com = np.zeros((nt + 1, 3))  # body 1: the root the contact velocities are about
    com[1] = [0.3, -0.2, 1.0]
    mj = physics.Views(site_xpos=xpos, site_xmat=xmat, cvel=cvel, subtree_com=com, qpos=np.zeros(nt),
                       qvel=rng.uniform(30, 45, nt), sensordata=np.zeros(3), xfrc=np.zeros((nt, 6)),
                       qfrc=np.zeros(nt), body_ipos=np.zeros((nt, 3)), body_inertia=np.zeros((nt, 3)),
                       body_iquat=np.zeros((nt, 4)))
    return ix, p, u, x, mj, c


def test_the_tyre_passes_compile_to_one_vectorised_body():
    """The force kernel's per-tyre passes compile to SIMD code (four tyres at once) with the tyre count as
    data, for the vehicle's 18 tyres: the vectorised loops and at most one scalar remainder each, not the
    tyres unrolled into scalar copies (counted by the float floors: two per trigonometric reduction, one per
    exp; every copy of the passes calls the same number: no more scalar than vector ones), and packed AVX2
    arithmetic (FMAs on ymm registers). What it takes: unsigned loop bounds (numba wraps a negative signed
    index around, which LLVM cannot bound) and tyre rows of a fixed record shape (physics.TYRES_MAX: with
    the rows' length as data LLVM needs a runtime check per coefficient row and gives up). A fresh compile
    (numba cannot show cached code)."""
    ix, p, u, x, mj, c = _wheels_case(18, 1, 7)
    opts = {k: v for k, v in physics._wheels.targetoptions.items() if k not in ("cache", "nopython")}
    f = njit(**opts)(physics._wheels.py_func)
    f(0, ix, p, u, x, mj, RD.new(1))
    ir = f.inspect_llvm(f.signatures[0])
    vector = len(re.findall(r"@llvm\.floor\.v\d+f64\(", ir))
    scalar = ir.count("@llvm.floor.f64(")
    assert vector > 0 and scalar <= vector, (vector, scalar)
    packed = len(re.findall(r"vfmadd\w*pd\s+[^\n]*%ymm", f.inspect_asm(f.signatures[0])))
    assert packed > 100, f"{packed} packed FMAs: the tyre passes are not vectorised"


@pytest.mark.parametrize("relax", [1, 0])
@pytest.mark.parametrize("nt", [3, 5])  # fewer than a vector; a vector and the last 4 overlapping it by 3
def test_tyre_passes_give_every_tyre_its_own_law(nt, relax):
    """The kernel's per-tyre passes run whole SIMD vectors, the last one overlapping the one before (pure
    passes recompute the overlap): every tyre is relaxed exactly once from its last slip (PAC2002 lengths)
    and gets the Magic Formula of its own slips and load (mirrored per its side), as the law evaluated for
    it alone. (The vehicle's 18 tyres, an overlap of 2, run in every vehicle test; the kernel's sizes are
    data, so another tyre count is no new compile.)"""
    ix, p, u, x, mj, c = _wheels_case(nt, relax, 100 + nt)
    slip0 = x.tyre["slip"][0, :, :nt].copy()
    physics._wheels(0, ix, p, u, x, mj, RD.new(1))
    tw = x.tyre["tw"][0, :, :nt]
    fz, kk, ak = tw[physics.TW_FZ], tw[physics.TW_KAPPA_K], tw[physics.TW_ALPHA_K]
    assert (fz > 0).sum() >= nt // 2  # the case puts most tyres on the ground
    np.testing.assert_allclose(ak, np.arctan(tw[physics.TW_VY] / tw[physics.TW_DEN]), rtol=1e-14, atol=1e-300)
    if relax:
        sk, sa = np.array([MF.relaxation_lengths(c[:, None], 0, f) for f in fz]).T
        s_dt = np.abs(tw[physics.TW_VX]) * p.dt[0]
        k1 = slip0[0] - (kk - slip0[0]) * np.expm1(-s_dt / np.maximum(sk, 1e-12))
        a1 = slip0[1] - (ak - slip0[1]) * np.expm1(-s_dt / np.maximum(sa, 1e-12))
        np.testing.assert_allclose(tw[physics.TW_KAPPA], k1, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(tw[physics.TW_ALPHA], a1, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(x.tyre["slip"][0, :, :nt], tw[[physics.TW_KAPPA, physics.TW_ALPHA]])
    else:
        np.testing.assert_array_equal(tw[physics.TW_KAPPA], kk)
        np.testing.assert_array_equal(tw[physics.TW_ALPHA], ak)
        np.testing.assert_array_equal(x.tyre["slip"][0, :, :nt], slip0)
    sg = 1.0 - 2.0 * ix.tyre_mirror
    for t in range(nt):
        want = MF.tire_forces_array(c, [tw[physics.TW_KAPPA, t]], [sg[t] * tw[physics.TW_ALPHA, t]], [fz[t]])[0]
        got = np.array([tw[physics.TW_FX, t], sg[t] * tw[physics.TW_FY, t], sg[t] * tw[physics.TW_MZ, t]])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("grade, crossfall", [(0.0, 0.08), (-0.05, 0.03)])
def test_the_tyres_on_a_road_plane_are_the_flat_ones_turned(grade, crossfall):
    """A road whose surface is one plane (a straight of constant grade and crossfall) is the ground plane
    turned: the wheels' poses and velocities turned by a rotation Q that takes z to the road's normal give
    the flat road's loads, slips and tyre forces (diagnostics, spin torques) and the flat road's body forces
    and torques turned by Q (physics._road_contact/_road_wheel_forces against the plane's own lines)."""
    from tankmj.sim.roads import road_from_dict

    nt = 5
    ix, p, u, x, mj, c = _wheels_case(nt, 0, 11)
    physics._wheels(0, ix, p, u, x, mj, RD.new(1))
    flat = (mj.xfrc.copy(), mj.qfrc.copy(), x.diag[0].copy())
    n = np.array([-grade, -crossfall, 1.0]) / np.sqrt(1 + grade ** 2 + crossfall ** 2)
    k = np.cross([0.0, 0.0, 1.0], n)
    s_, c_ = np.linalg.norm(k), n[2]
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]) / s_
    Q = np.eye(3) + s_ * K + (1 - c_) * K @ K  # Rodrigues: Q e_z = n
    assert np.allclose(Q @ [0, 0, 1], n)
    road = road_from_dict({"segments": [{"kind": "straight", "length_m": 100.0}], "start_m": [0.0, 0.0],
                           "profile": [{"station_m": 0.0, "grade": grade, "crossfall": crossfall}]}, ".")
    a = road.arrays()
    R = RD.new(1, len(a.s), len(a.ps), len(a.fs))
    RD.set_slot(R, 0, a)
    R.lmu[0, 0, :nt], R.lmu[0, 1, :nt] = c[MF.C.LMUX], c[MF.C.LMUY]
    mj.site_xpos[:] = mj.site_xpos @ Q.T
    mj.site_xmat[:] = np.einsum("ij,njk->nik", Q, mj.site_xmat.reshape(-1, 3, 3)).reshape(-1, 9)
    mj.cvel[:, :3], mj.cvel[:, 3:] = mj.cvel[:, :3] @ Q.T, mj.cvel[:, 3:] @ Q.T
    mj.subtree_com[:] = mj.subtree_com @ Q.T
    mj.qfrc[:] = 0.0
    physics._wheels(0, ix, p, u, x, mj, R)
    F, T = flat[0][:, :3] @ Q.T, flat[0][:, 3:] @ Q.T
    scale = np.abs(flat[0]).max()
    np.testing.assert_allclose(mj.xfrc[:, :3], F, atol=1e-9 * scale)
    np.testing.assert_allclose(mj.xfrc[:, 3:], T, atol=1e-9 * scale)
    np.testing.assert_allclose(mj.qfrc, flat[1], rtol=1e-9, atol=1e-9 * np.abs(flat[1]).max())
    np.testing.assert_allclose(x.diag[0], flat[2], rtol=1e-9, atol=1e-9 * np.abs(flat[2]).max())
    assert (x.diag[0][physics.D_FZ] > 0).sum() >= 2
