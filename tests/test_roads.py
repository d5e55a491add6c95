"""Roads (tankmj.sim.roads, the compiled tankmj.vehicle.road): the reference line against closed forms
(a clothoid against the Fresnel integrals, an arc against its circle), station/offset round trips, the
surface's height and normal against finite differences of the height, friction zones, and the scenario
keys refused in one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import fresnel

from tankmj.errors import TankmjError
from tankmj.vehicle import road as RD
from tankmj.sim.roads import road_from_dict
from tankmj.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _road(**kw):
    return road_from_dict(kw, ROOT)


def _kernel_road(road):
    """One slot of the kernel's Road holding ``road`` (as tankmj.sim.slots.Slots.set_road fills it)."""
    a = road.arrays()
    R = RD.new(1, len(a.s), len(a.ps), len(a.fs))
    RD.set_slot(R, 0, a)
    return R


def test_a_clothoid_follows_the_fresnel_integrals():
    """A clothoid from a straight to radius R over length L: x = A sqrt(pi) C(s / (A sqrt(pi))), y likewise
    with S, A^2 = R L; heading s^2 / (2 R L). The chain of arcs of each interval's mean curvature turns
    ahead of the clothoid by k' d (h - d) / 2 inside an interval: a lateral drift of k' h^2 s / 12 (k' =
    1 / (R L)), the bound asserted (10 % over it)."""
    R_, L = 100.0, 80.0
    road = _road(segments=[{"kind": "clothoid", "length_m": L, "radius_m": R_, "turn": "left"}])
    st = np.linspace(0.0, L, 41)
    got = road.points(st)
    A = math.sqrt(R_ * L)
    S, C = fresnel(st / (A * math.sqrt(math.pi)))
    from tankmj.sim.roads import SAMPLE_M

    bound = 1.1 * SAMPLE_M ** 2 * st / (12 * R_ * L) + 1e-12
    assert bound[-1] < 1e-4
    assert np.all(np.hypot(got[:, 0] - A * math.sqrt(math.pi) * C, got[:, 1] - A * math.sqrt(math.pi) * S) <= bound)
    np.testing.assert_allclose(got[:, 2], st ** 2 / (2 * R_ * L), atol=1e-9)


def test_an_arc_is_on_its_circle_and_a_right_turn_mirrors_a_left():
    R_ = 100.0
    lead = {"kind": "straight", "length_m": 20.0}
    left = _road(start_m=[5.0, -2.0], segments=[lead, {"kind": "arc", "length_m": 300.0, "radius_m": R_, "turn": "left"}])
    right = _road(start_m=[5.0, -2.0], segments=[lead, {"kind": "arc", "length_m": 300.0, "radius_m": R_, "turn": "right"}])
    st = np.linspace(20.0, 320.0, 31)
    p = left.points(st)
    centre = np.array([25.0, -2.0 + R_])
    np.testing.assert_allclose(np.hypot(p[:, 0] - centre[0], p[:, 1] - centre[1]), R_, atol=1e-9)
    np.testing.assert_allclose(p[:, 2], (st - 20.0) / R_, atol=1e-12)
    q = right.points(st)
    np.testing.assert_allclose(q[:, 1] + 2.0, -(p[:, 1] + 2.0), atol=1e-9)
    # beyond the end the arc goes on; before the start the straight
    np.testing.assert_allclose(left.points([-10.0])[0, :2], [-5.0, -2.0], atol=1e-12)


def test_station_and_offset_round_trip():
    road = _road(segments=[{"kind": "straight", "length_m": 30.0},
                           {"kind": "clothoid", "length_m": 50.0, "radius_m": 80.0, "turn": "right"},
                           {"kind": "arc", "length_m": 100.0, "radius_m": 80.0, "turn": "right"},
                           {"kind": "clothoid", "length_m": 50.0}, {"kind": "straight", "length_m": 50.0}])
    st = np.linspace(-5.0, 275.0, 113)
    lat = 4.0 * np.sin(st / 17.0)
    p = road.points(st, lat)
    back = road.locate(p[:, 0], p[:, 1])
    np.testing.assert_allclose(back[:, 0], st, atol=1e-7)
    np.testing.assert_allclose(back[:, 1], lat, atol=1e-7)
    np.testing.assert_allclose(back[:, 2], p[:, 2], atol=1e-9)


def test_the_surface_normal_is_the_gradient_of_its_height():
    """ground()'s normal against central differences of ground()'s own height in the world plane, on an arc
    with a grade and a crossfall varying along it (the chain rule through the offset curve's stretch)."""
    road = _road(segments=[{"kind": "straight", "length_m": 10.0}, {"kind": "arc", "length_m": 200.0, "radius_m": 60.0,
                                                                     "turn": "left"}],
                 profile=[{"station_m": 0.0, "grade": 0.02, "crossfall": 0.0},
                          {"station_m": 100.0, "grade": -0.03, "crossfall": 0.06}])
    R = _kernel_road(road)
    h = 1e-4
    for st, lat in ((5.0, 1.0), (40.0, -3.0), (90.0, 2.5), (150.0, 4.0)):
        x, y, _ = road.points([st], [lat])[0]
        z0, nx, ny, nz, mu = RD.ground(R, 0, 0, x, y)
        zx = (RD.ground(R, 0, 0, x + h, y)[0] - RD.ground(R, 0, 0, x - h, y)[0]) / (2 * h)
        zy = (RD.ground(R, 0, 0, x, y + h)[0] - RD.ground(R, 0, 0, x, y - h)[0]) / (2 * h)
        n = np.array([-zx, -zy, 1.0]) / math.sqrt(1 + zx * zx + zy * zy)
        np.testing.assert_allclose([nx, ny, nz], n, atol=1e-7)
        assert mu == 1.0
    # the height: the grade's integral along the line (linear grade: trapezoid exact) plus crossfall x offset
    x, y, _ = road.points([60.0], [2.0])[0]
    g60, c60 = 0.02 + (-0.05) * 0.6, 0.06 * 0.6
    assert RD.ground(R, 0, 0, x, y)[0] == pytest.approx(0.5 * (0.02 + g60) * 60.0 + c60 * 2.0, abs=1e-9)


def test_friction_zones_and_the_flat_road():
    road = _road(segments=[{"kind": "straight", "length_m": 100.0}],
                 friction=[{"station_m": 0.0, "scale": 1.0}, {"station_m": 50.0, "left": 0.3, "right": 0.8}])
    R = _kernel_road(road)
    assert RD.ground(R, 0, 0, 20.0, 1.0)[4] == 1.0
    assert RD.ground(R, 0, 0, 60.0, 1.0)[4] == 0.3 and RD.ground(R, 0, 0, 60.0, -1.0)[4] == 0.8
    R.on[0] = 0  # the flat road: the plane z = 0 of friction 1, whatever the arrays hold
    assert RD.ground(R, 0, 0, 60.0, 1.0) == (0.0, 0.0, 0.0, 1.0, 1.0)


@pytest.mark.parametrize("key, value, field", [
    ("road", '{segments=[{kind="spiral", length_m=5}]}', "road.segments[0].kind"),
    ("road", '{segments=[{kind="arc", length_m=5, radius_m=50}]}', "road.segments[0].turn"),
    ("road", '{segments=[{kind="straight", length_m=-5}]}', "road.segments[0].length_m"),
    ("road", '{segments=[]}', "road.segments"),
    ("road", '{segments=[{kind="straight", length_m=5}], friction=[{station_m=0, scale=0}]}', "road.friction[0].scale"),
    ("road", '{segments=[{kind="straight", length_m=5}], bank=1}', "road.bank"),
    ("driver", '{preview_s=1.0}', "driver"),
])
def test_bad_road_and_driver_keys_are_refused_naming_the_field(key, value, field):
    with pytest.raises(TankmjError) as e:
        load_scenario(ROOT / "scenarios" / "thesis" / "case4_T3.toml", [f"{key}={value}"])
    assert e.value.field == field, str(e.value)
