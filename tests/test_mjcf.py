"""The generated MJCF: committed file up to date, loads and steps, geometry and masses as the parameter file says."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from tankmj.vehicle.mjcf import generate
from tankmj.vehicle.params import load_vehicle

MJCF = Path(__file__).resolve().parents[1] / "mjcf"


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(MJCF / "scene.xml"))


def test_committed_file_is_generated():
    assert (MJCF / "tractor_semitrailer.xml").read_text() == generate(), "run: python -m tankmj.vehicle.mjcf"


def test_loads_and_steps(model):
    d = mujoco.MjData(model)
    for _ in range(round(0.2 / model.opt.timestep)):  # 0.2 s at the file's step
        mujoco.mj_step(model, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    # no tyre contact in MuJoCo: with no computed forces the vehicle falls freely
    assert d.qvel[2] == pytest.approx(-9.81 * 0.2, rel=2e-2)


def test_geometry_and_mass(model):
    p = load_vehicle()
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    site = lambda n: d.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)]  # noqa: E731
    for a in p.axles:
        for side, sgn in (("left", 1), ("right", -1)):
            c = site(f"{a.name}_hub_{side}")
            assert c[2] == pytest.approx(a.loaded_tire_radius_m, abs=1e-9)  # wheel centres at the loaded radius
            assert c[1] == pytest.approx(sgn * a.tire_track_m / 2, abs=1e-9)
        x = site(f"{a.name}_center")[0]
        x_ref = 0.0 if a.unit == "tractor" else -p["fifth_wheel"]["tractor_cg_to_fifth_wheel_m"]
        assert x == pytest.approx(x_ref + a.x_m, abs=1e-9)
    assert site("kingpin")[2] == pytest.approx(p["fifth_wheel"]["height_m"], abs=1e-9)
    # total mass: sprung masses, Table 5.5's unsprung masses, and the liquid placeholder
    liquid = model.body_mass[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "liquid")]
    expect = (p["tractor"]["sprung_mass_kg"] + p["semitrailer"]["sprung_mass_empty_kg"]
              + sum(a.unsprung_mass_kg for a in p.axles) + liquid)
    assert model.body_subtreemass[0] == pytest.approx(expect, rel=1e-9)


def test_liquid_body_keeps_its_inertial_frame(model):
    """DESIGN.md: a body compiled with a zero inertial offset gets body_sameframe = 1, one with an identity
    inertial rotation sameframe = 3, and later writes can be ignored; the liquid body must be neither, and
    writes must take effect."""
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "liquid")
    assert model.body_sameframe[i] == 0
    m2 = mujoco.MjModel.from_xml_path(str(MJCF / "scene.xml"))
    d = mujoco.MjData(m2)
    m2.body_ipos[i] = [2.0, 0.0, 0.6]
    q = np.array([np.cos(0.2), np.sin(0.2), 0.0, 0.0])  # 0.4 rad about x
    m2.body_iquat[i] = q
    mujoco.mj_forward(m2, d)
    assert d.xipos[i][0] - d.xpos[i][0] == pytest.approx(2.0, abs=1e-9)
    R = d.xmat[i].reshape(3, 3).T @ d.ximat[i].reshape(3, 3)  # inertial frame in the body frame
    assert R[1, 1] == pytest.approx(np.cos(0.4), abs=1e-9) and R[2, 1] == pytest.approx(np.sin(0.4), abs=1e-9)


def test_named_joints(model):
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)}
    for a in load_vehicle().axles:
        k = a.name
        assert {f"{k}_bounce", f"{k}_roll", f"{k}_spin_left", f"{k}_spin_right"} <= names
    assert {"axle1_steer_left", "axle1_steer_right", "fifth_wheel_yaw", "fifth_wheel_pitch", "fifth_wheel_roll"} <= names
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "fifth_wheel_roll")
    # the roll spring is computed (lash, separation); only the damping is MuJoCo's (implicit)
    assert model.jnt_stiffness[j] == 0.0
    assert model.dof_damping[model.jnt_dofadr[j]] == pytest.approx(load_vehicle()["fifth_wheel"]["roll_damping_Nms_per_rad"])
