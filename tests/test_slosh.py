"""Sloshing modes of a section (tankmj.liquid.slosh) against closed forms and independent references.

References used (docs/slosh.md has the table):
- rectangle of width W, depth h: omega^2 = g k tanh(k h), k = n pi / W, every n (Lamb, Hydrodynamics,
  ch. IX); modal masses m_n/m = 8 tanh(k h) / ((2n-1)^3 pi^3 h / (2a)), a = W/2, k = (2n-1) pi / (2a)
  (Abramson, NASA SP-106, ch. 6; Ibrahim, Liquid Sloshing Dynamics, ch. 6);
- 90-degree V wedge (walls at +-45 deg), depth h: phi = x y is exact, omega^2 = g / h (Kirchhoff;
  Lamb, ch. IX); with it, by hand, m_1/m = 2/3 and the mass height h/2 (docs/slosh.md);
- circular section: an independent Ritz computation with harmonic polynomials (below, no mesh), and
  Lamb's shallow parabolic-canal limit omega^2 R / g -> 1 (Lamb, ch. VIII); the hinge of every mode of
  a circular section is at the centre (all wall pressures act through it); the half-full sphere
  (the circle turned about its axis) against Budiansky (1960), the one published table found.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from functools import lru_cache

import numpy as np
import pytest
from scipy.linalg import eigh, solve

from tankmj.errors import TankmjError
from tankmj.liquid.slosh import axisymmetric_eigenvalues, section_level, section_modes, tank_dict, tank_modes
from tankmj.liquid.solve import G
from tankmj.tank.configs import config, t5_roll_section
from tankmj.tank.section import ConvexSection, circular, modified_oval, rectangular

RHO = 1000.0


def lam(mode):
    return mode.omega_rad_s**2 / G


@lru_cache(maxsize=None)
def modes(kind, level, n=6, divisions=16):
    sec = {"rect": rectangular(2.0, 2.0), "circle": circular(2.0), "wedge": wedge(3.0),
           "oval": modified_oval(2.4, 1.8, 0.5), "t5": t5_roll_section()[0]}[kind]
    return section_modes(sec, level, n_modes=n, density=RHO, divisions=divisions)


def wedge(H):
    return ConvexSection([], [(0, 0, H, H), (H, H, -H, H), (-H, H, 0, 0)], name="90 deg wedge")


# --- rectangle ------------------------------------------------------------------------------


@pytest.mark.parametrize("h", [0.2, 0.6, 1.0, 1.7])
def test_rectangle_every_mode(h):
    W = 2.0
    r = modes("rect", h)
    assert len(r.modes) == 6
    for n, m in enumerate(r.modes, 1):
        k = n * math.pi / W
        exact = G * k * math.tanh(k * h)
        assert m.omega_rad_s**2 == pytest.approx(exact, rel=1e-2)
        assert m.omega_rad_s**2 == pytest.approx(exact, rel=2e-3)  # what the default mesh gives
        assert m.symmetry == ("antisymmetric" if n % 2 else "symmetric")


@pytest.mark.parametrize("h", [0.2, 0.6, 1.0, 1.7])
def test_rectangle_modal_masses_closed_form(h):
    a = 1.0
    r = modes("rect", h)
    anti = [m for m in r.modes if m.symmetry == "antisymmetric"]
    for n, m in enumerate(anti, 1):
        k = (2 * n - 1) * math.pi / (2 * a)
        frac = 8 * math.tanh(k * h) / ((2 * n - 1) ** 3 * math.pi**3 * h / (2 * a))
        assert m.mass_fraction == pytest.approx(frac, rel=1e-2)
        # mass height h_n = h - (2/k) tanh(k h / 2); hinge h_n + g/omega^2 (docs/slosh.md, by hand)
        assert m.height_m == pytest.approx(h - 2 / k * math.tanh(k * h / 2), rel=1e-2, abs=1e-4)
        assert m.hinge_height_m == pytest.approx(h - (math.cosh(k * h) - 2) / (k * math.sinh(k * h)), rel=1e-2)
    for m in r.modes:
        if m.symmetry == "symmetric":
            assert m.mass_per_m == 0.0 and math.isnan(m.height_m)


def test_rectangle_shallow_limit_masses_sum_to_one():
    """As h/W -> 0 nearly all the liquid sloshes (sum over n of 8/((2n-1)^2 pi^2) = 1)."""
    h = 0.02
    r = section_modes(rectangular(2.0, 1.0), h, n_modes=10, density=RHO, size=h / 4)
    s = sum(m.mass_fraction for m in r.modes)
    ks = [(2 * n - 1) * math.pi / 2 for n in range(1, 6)]
    closed = sum(8 * math.tanh(k * h) / ((2 * n - 1) ** 3 * math.pi**3 * h / 2) for n, k in enumerate(ks, 1))
    assert s == pytest.approx(closed, rel=1e-3)
    assert s > 0.95 and r.fixed_mass_per_m / r.liquid_mass_per_m < 0.05


# --- wedge --------------------------------------------------------------------------------------


@pytest.mark.parametrize("h", [0.4, 1.0, 2.5])
def test_wedge_first_mode_exact(h):
    r = modes("wedge", h, 4)
    m = r.modes[0]
    assert m.symmetry == "antisymmetric"
    assert lam(m) * h == pytest.approx(1.0, rel=1e-2)
    assert lam(m) * h == pytest.approx(1.0, rel=1e-9)  # phi = x y lies in the P2 space
    assert m.mass_fraction == pytest.approx(2.0 / 3.0, rel=1e-9)
    assert m.height_m == pytest.approx(h / 2, rel=1e-9)
    assert m.hinge_height_m == pytest.approx(1.5 * h, rel=1e-9)


# --- circle -------------------------------------------------------------------------------------


def ritz_circle(R, d, N=18):
    """Antisymmetric sloshing eigenvalues lambda (1/m) below y = d in a circle (bottom at 0), by Ritz.

    Trial space: harmonic polynomials Re z^n (n odd) and Im z^n (n even), z = x + i (y - d); the
    Im z^n vanish on the free surface and are condensed out. Integrals on the boundary (Green).
    """
    w = math.sqrt(R * R - (d - R) ** 2)
    tb, ta = math.atan2(d - R, w), math.atan2(d - R, -w)
    ta = ta - 2 * math.pi if ta > tb else ta
    t, wt = np.polynomial.legendre.leggauss(400)
    th = ta + (tb - ta) * (t + 1) / 2
    wa = wt * (tb - ta) / 2 * R
    s = max(w, d)

    def basis(x, y):
        z = (x + 1j * (y - d)) / s
        F, D, on = [], [], []
        for n in range(1, N + 1):
            f, fp = z**n, n * z ** (n - 1) / s
            if n % 2:
                F.append(f.real), D.append((fp.real, -fp.imag)), on.append(True)
            else:
                F.append(f.imag), D.append((fp.imag, fp.real)), on.append(False)
        return np.array(F), np.array(D), np.array(on)

    Fa, Da, on = basis(R * np.cos(th), R + R * np.sin(th))
    Fc, Dc, _ = basis(w * t, np.full_like(t, d))
    A = (Fa * wa) @ (Da[:, 0] * np.cos(th) + Da[:, 1] * np.sin(th)).T + (Fc * wt * w) @ Dc[:, 1].T
    A = 0.5 * (A + A.T)
    B = (Fc * wt * w) @ Fc.T
    S = A[np.ix_(on, on)] - A[np.ix_(on, ~on)] @ solve(A[np.ix_(~on, ~on)], A[np.ix_(~on, on)])
    return eigh(0.5 * (S + S.T), B[np.ix_(on, on)], eigvals_only=True)


@pytest.mark.parametrize("d", [0.2, 0.5, 1.0, 1.3])
def test_circle_against_independent_ritz(d):
    ref = ritz_circle(1.0, d)
    assert ritz_circle(1.0, d, 14)[0] == pytest.approx(ref[0], rel=1e-5)  # the reference has converged
    r = modes("circle", d)
    anti = [lam(m) for m in r.modes if m.symmetry == "antisymmetric"]
    assert anti[0] == pytest.approx(ref[0], rel=2e-2)
    assert anti[0] == pytest.approx(ref[0], rel=1e-5)
    assert anti[1] == pytest.approx(ref[1], rel=1e-4)


def test_half_full_sphere_budiansky():
    """The same elements on the circle's meridian half-section, axisymmetric (m = 1): the half-full
    sphere against Budiansky (1960), J. Aerospace Sci. 27(3) 161-173, Table 2, as quoted by NASA's
    NASTRAN-95 demonstration problem 3-3-1 (inp/d03031a.txt): 0.1991, 0.3678, 0.4684 Hz for
    R = 10 ft, g = 10 ft/s^2, i.e. omega^2 R / g = (2 pi f)^2."""
    lam = axisymmetric_eigenvalues(circular(2.0), 1.0, m=1, n=3)
    for ours, f in zip(lam, (0.1991, 0.3678, 0.4684)):
        assert ours == pytest.approx((2 * math.pi * f) ** 2, rel=2e-2)
    assert lam[0] == pytest.approx((2 * math.pi * 0.1991) ** 2, rel=5e-3)


def test_circle_shallow_limit_lamb():
    """Lamb, ch. VIII: a shallow canal of parabolic section has omega^2 = 2 g h0 / a^2, i.e. g / R."""
    r = section_modes(circular(2.0), 0.01, n_modes=2, density=RHO)
    assert lam(r.modes[0]) * 1.0 == pytest.approx(1.0, rel=1e-2)


@pytest.mark.parametrize("d", [0.3, 1.0, 1.6])
def test_circle_hinge_at_centre(d):
    r = modes("circle", d)
    for m in r.modes:
        if m.symmetry == "antisymmetric":
            assert m.hinge_height_m == pytest.approx(1.0, abs=1e-5)


def test_convergence_monotone():
    """Refining the mesh of the half-full circle: the first eigenvalue decreases monotonically to the
    Ritz reference (a conforming Galerkin method gives upper bounds); P2 eigenvalue errors are O(h^4):
    measured ratios per halving 4.1, 8.9, 15.8 (docs/slosh.md)."""
    ref = ritz_circle(1.0, 1.0, 22)[0]
    vals = [lam(section_modes(circular(2.0), 1.0, n_modes=1, divisions=k).modes[0]) for k in (3, 6, 12, 24)]
    err = [v / ref - 1 for v in vals]
    assert all(e > 0 for e in err)
    assert all(e1 < e0 / 4 for e0, e1 in zip(err, err[1:]))
    assert err[2] < err[1] / 12
    assert abs(vals[-1] - vals[-2]) / vals[-1] < 1e-5


# --- equivalent model identities ----------------------------------------------------------------


@pytest.mark.parametrize("kind,fill", [("circle", 0.3), ("circle", 0.8), ("oval", 0.5), ("t5", 0.6), ("rect", 0.4),
                                       ("t1_long", 0.5)])
def test_mass_and_static_moment_identities(kind, fill):
    sec = {"rect": rectangular(2.0, 2.0), "circle": circular(2.0), "oval": modified_oval(2.4, 1.8, 0.5),
           "t5": t5_roll_section()[0], "t1_long": config("T1").long}[kind]
    r = section_modes(sec, fill=fill, n_modes=6, density=RHO)
    mom, _ = sec.clip(0.0, 1.0, r.level_m)
    m = RHO * mom[0, 0]
    assert r.area_m2 == pytest.approx(fill * sec.area, rel=1e-9)
    assert r.mesh_area_m2 == pytest.approx(mom[0, 0], rel=1e-6)  # isoparametric wall
    total = r.fixed_mass_per_m + sum(x.mass_per_m for x in r.modes)
    moment = r.fixed_mass_per_m * r.fixed_height_m + sum(x.mass_per_m * x.height_m for x in r.modes if x.mass_per_m > 0)
    assert total == pytest.approx(m, rel=1e-9)
    assert moment == pytest.approx(RHO * mom[0, 2], rel=1e-9)
    assert 0 < r.fixed_mass_per_m < m


@pytest.mark.parametrize("kind,level", [("circle", 0.7), ("oval", 1.2), ("t5", 1.0)])
def test_symmetric_sections_alternate(kind, level):
    r = modes(kind, level)
    sym = [m.symmetry for m in r.modes]
    assert sym == ["antisymmetric", "symmetric"] * 3
    f = r.frequencies_hz
    assert all(b > a for a, b in zip(f, f[1:]))


def test_similarity_scaling():
    """A section scaled by s: omega^2 ~ 1/s, masses per length ~ s^2, heights ~ s."""
    a = section_modes(circular(2.0), fill=0.4, n_modes=3, density=RHO)
    b = section_modes(circular(5.0), fill=0.4, n_modes=3, density=RHO)
    s = 2.5
    for x, y in zip(a.modes, b.modes):
        assert y.omega_rad_s**2 == pytest.approx(x.omega_rad_s**2 / s, rel=1e-6)
        assert y.mass_per_m == pytest.approx(x.mass_per_m * s * s, rel=1e-6, abs=1e-9)
    assert b.fixed_height_m == pytest.approx(a.fixed_height_m * s, rel=1e-6)


def test_bad_inputs():
    with pytest.raises(TankmjError):
        section_modes(circular(2.0), 2.5)
    with pytest.raises(TankmjError):
        section_modes(circular(2.0), fill=1.0)
    with pytest.raises(TankmjError):
        section_level(circular(2.0), -0.1)
    with pytest.raises(TankmjError):
        tank_modes(config("T3"), 0.0)


# --- tank and CLI --------------------------------------------------------------------------------


def test_t3_half_full():
    """T3 is the 2.04 m cylinder: half full, the level is R and the lateral modes are the circle's."""
    r = tank_modes(config("T3"), 0.5, n_modes=3)
    assert r.level_m == pytest.approx(1.02, abs=1e-7)
    ref = ritz_circle(1.02, 1.02)[0]
    f = math.sqrt(G * ref) / (2 * math.pi)
    assert r.lateral.modes[0].frequency_hz == pytest.approx(f, rel=1e-5)
    assert 0.5 < f < 0.6  # issue 13's expectation
    # T3's centre-plane section is a 14.63 m x 2.04 m rectangle
    k = math.pi / 14.63
    assert r.longitudinal.modes[0].omega_rad_s**2 == pytest.approx(G * k * math.tanh(k * 1.02), rel=1e-4)


def run(*args):
    p = subprocess.run([sys.executable, "-m", "tankmj.cli", *args], capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_cli_json():
    rc, out, err = run("slosh", "T3", "--fill", "0.5", "--json")
    assert rc == 0, err
    d = json.loads(out)
    for key in ("lateral_hz", "longitudinal_hz"):
        assert len(d[key]) >= 3 and d[key] == sorted(d[key])
    assert d["lateral_hz"] == pytest.approx(tank_dict(tank_modes(config("T3"), 0.5, n_modes=4))["lateral_hz"], rel=1e-9)
    for key in ("lateral", "longitudinal"):
        s = d[key]
        fr = s["fixed"]["mass_fraction"] + sum(m["mass_fraction"] for m in s["modes"])
        assert fr == pytest.approx(1.0, rel=1e-9)
        kg = s["fixed"]["mass_kg"] + sum(m["mass_kg"] for m in s["modes"])
        assert kg == pytest.approx(d["liquid_mass_kg"], rel=1e-9)
        assert s["modes"][1]["height_m"] is None  # symmetric mode: no mass, no height
    rc, out, _ = run("slosh", "T5", "--fill", "0.3")
    assert rc == 0 and "lateral" in out and "Hz" in out


def test_cli_design_file():
    from pathlib import Path

    f = Path(__file__).resolve().parents[1] / "docs" / "examples" / "dot406_oval_cylinder.toml"
    rc, out, err = run("slosh", str(f), "--fill", "0.6", "--json", "--modes", "3")
    assert rc == 0, err
    d = json.loads(out)
    assert len(d["lateral_hz"]) == 3 and len(d["longitudinal_hz"]) == 3
    assert d["lateral"]["modes"][0]["symmetry"] == "antisymmetric"


@pytest.mark.parametrize("args", [("T3", "--fill", "0"), ("T3", "--fill", "1.5"), ("T3", "--fill", "nan"),
                                  ("T9", "--fill", "0.5"), ("T3", "--fill", "0.5", "--modes", "1"),
                                  ("T3", "--fill", "0.5", "--density", "-3")])
def test_cli_bad_input_exit_2(args):
    rc, out, err = run("slosh", *args)
    assert rc == 2
    assert err.startswith("tankmj: error:") and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_a_large_sections_modes_are_the_same_in_every_solve():
    # a mesh above the dense path's size goes to ARPACK (shift-invert), whose start vector is random by default:
    # the modes and their shapes then moved in the last digits, and the shapes' signs, from one solve to the next
    from tankmj.liquid.slosh import solve_section

    sec = rectangular(8.0, 2.0)
    a, b = (solve_section(sec, fill=0.5, n_modes=4, size=0.06) for _ in range(2))
    assert a.assembly.K.shape[0] > 2500  # the ARPACK path
    assert np.array_equal(a.phi, b.phi)
    assert repr(a.result.modes) == repr(b.result.modes)
