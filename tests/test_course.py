"""Courses: the ISO 3888-2 course's cones and the driver's path in scenarios/standard/iso3888_2.toml against
the standard's Table 1 (written out here from the standard, for the vehicle file's width), and cones_hit
against a footprint passing a cone at known clearances."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tankmj.sim.course import CONE_BASE_RADIUS_M, Footprint, cones_hit
from tankmj.sim.scenario import load_scenario
from tankmj.vehicle.params import load_vehicle

ROOT = Path(__file__).resolve().parents[1]

#: ISO 3888-2:2011 Table 1: section lengths (m) and lane widths (m) from the vehicle width w; lane 3 is
#: 1 m to the left of lane 1 (the gap between lane 1's left and lane 3's right limits); lane 5's right
#: limit continues lane 1's (its Figure 1)
LENGTHS = (12.0, 13.5, 11.0, 12.5, 12.0)


def _widths(w):
    return 1.1 * w + 0.25, w + 1.0, max(1.3 * w + 0.25, 3.0)


def test_the_iso3888_2_course_follows_the_standards_table():
    scn = load_scenario(ROOT / "scenarios" / "standard" / "iso3888_2.toml")
    w = float(load_vehicle()["tractor"]["width_m"])  # the widest unit (the trailer: 2.44 m)
    assert w >= float(load_vehicle()["semitrailer"]["width_m"])
    w1, w3, w5 = _widths(w)
    s0 = scn.driver.coast_from_m  # the course's entry (the throttle released there)
    ends = s0 + np.cumsum((0.0,) + LENGTHS)
    assert ends[-1] - s0 == pytest.approx(61.0)  # the standard's total length
    lanes = [(ends[0], ends[1], -w1 / 2, w1 / 2), (ends[2], ends[3], w1 / 2 + 1.0, w1 / 2 + 1.0 + w3),
             (ends[4], ends[5], -w1 / 2, -w1 / 2 + w5)]
    want = []
    for a, b, right, left in lanes:
        for s in (a, 0.5 * (a + b), b):
            want += [(s, left + CONE_BASE_RADIUS_M), (s, right - CONE_BASE_RADIUS_M)]
    np.testing.assert_allclose(np.array(scn.road.cones), np.array(want), atol=1e-4)
    # the driver's path: each lane's centre line over the lane, straight between
    for a, b, right, left in lanes:
        st = np.linspace(a, b, 5)
        np.testing.assert_allclose(np.interp(st, scn.driver.path_s, scn.driver.path_l), 0.5 * (left + right), atol=1e-9)


def test_cones_hit_counts_a_footprint_within_a_cones_base():
    """A 10 m x 2.5 m footprint driving along x at y = 0 past cones at clearances of -1 cm and +1 cm from
    their bases (and one behind the start): the first hit, the second not."""
    fp = Footprint(-8.0, 2.0, 1.25)
    n = 200
    pos = np.zeros((n, 1, 3))
    pos[:, 0, 0] = np.linspace(0.0, 40.0, n)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1, 1))
    r = CONE_BASE_RADIUS_M
    cones = np.array([[20.0, 1.25 + r - 0.01], [20.0, -(1.25 + r + 0.01)], [-20.0, 0.0]])
    assert cones_hit(cones, pos, quat, (fp,)).tolist() == [True, False, False]
    # turned by 90 degrees (heading y): the same cones in its frame, rotated
    yaw = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    pos2 = pos[:, :, [1, 0, 2]]
    rot = np.stack([-cones[:, 1], cones[:, 0]], axis=1)
    assert cones_hit(rot, pos2, np.tile(yaw, (n, 1, 1)), (fp,)).tolist() == [True, False, False]


# --- the course against the low-speed swept path of an articulated vehicle (an independent geometric check) ---


def _kinematic_hits(units, lanes_y, paths_y, x, r=CONE_BASE_RADIUS_M):
    """The cones of an ISO 3888-2 course hit by a vehicle whose front axle centre follows each of the paths
    ``paths_y`` ((P, N) lateral positions at the stations ``x``) at walking pace: each following axle on the
    tractrix of the point it is hitched to (no side slip: the low-speed off-tracking, the inside-cutting
    limit), every unit's rectangle against every cone's base at every step. ``units``: per unit (wheelbase
    from its hitch point to its axle, the next unit's hitch ahead of this unit's axle, rectangle rear and
    front from the axle, half width); ``lanes_y``: per lane (start, end, right, left). Returns (P,) counts."""
    cones = []
    for a, b, right, left in lanes_y:
        for s in (a, 0.5 * (a + b), b):
            cones += [(s, left + r), (s, right - r)]
    cones = np.array(cones)  # (C, 2): the cone centres, as the course places them
    P, N = paths_y.shape
    hit = np.zeros((P, len(cones)), bool)
    lead = np.stack([np.full(P, x[0]), paths_y[:, 0]], axis=1)  # the first unit's hitch: its front axle
    axles = []
    for wb, *_ in units:  # straight at the start
        axles.append(lead - np.array([wb, 0.0]))
        lead = axles[-1] + np.array([units[len(axles) - 1][1], 0.0])
    for k in range(N):
        lead = np.stack([np.full(P, x[k]), paths_y[:, k]], axis=1)
        for i, (wb, hitch, rear, front, hw) in enumerate(units):
            d = lead - axles[i]
            u = d / np.linalg.norm(d, axis=1, keepdims=True)
            axles[i] = lead - wb * u  # the axle moves toward its hitch, at the wheelbase's distance
            rel = cones[None, :, :] - axles[i][:, None, :]  # (P, C, 2)
            along = rel[..., 0] * u[:, None, 0] + rel[..., 1] * u[:, None, 1]
            across = -rel[..., 0] * u[:, None, 1] + rel[..., 1] * u[:, None, 0]
            mid, half = 0.5 * (rear + front), 0.5 * (front - rear)
            out = np.hypot(np.maximum(np.abs(along - mid) - half, 0.0), np.maximum(np.abs(across) - hw, 0.0))
            hit |= out < r
            lead = axles[i] + hitch * u
    return hit.sum(axis=1)


def _path_family(lanes, x):
    """Front-axle paths through the course: each gap crossed by a cosine lane change of any start and length
    on a grid (through the whole gap and into the lanes' ends), lane 1 and 5 at their centre lines, lane 3 at
    its centre or 0.5 m either side of it. (P, len(x))."""
    (a1, b1, r1, l1), (a3, b3, r3, l3), (a5, b5, r5, l5) = lanes
    y1, y5 = 0.5 * (r1 + l1), 0.5 * (r5 + l5)
    out = []
    for y3 in (0.5 * (r3 + l3) + d for d in (-0.5, 0.0, 0.5)):
        for s1 in np.arange(a1 + 4.0, a3 + 0.1, 3.0):
            for c1 in (6.0, 9.0, 12.0, 15.0):
                for s2 in np.arange(a3 + 4.0, a5 + 0.1, 3.0):
                    for c2 in (6.0, 9.0, 12.0, 15.0):
                        y = np.full_like(x, y1)
                        for s, c, ya, yb in ((s1, c1, y1, y3), (s2, c2, y3, y5)):
                            t = np.clip((x - s) / c, 0.0, 1.0)
                            y = np.where(x >= s, ya + (yb - ya) * 0.5 * (1.0 - np.cos(np.pi * t)), y)
                        out.append(y)
    return np.array(out)


def _iso_lanes(w):
    w1, w3, w5 = _widths(w)
    ends = np.cumsum((0.0,) + LENGTHS)
    return [(ends[0], ends[1], -w1 / 2, w1 / 2), (ends[2], ends[3], w1 / 2 + 1.0, w1 / 2 + 1.0 + w3),
            (ends[4], ends[5], -w1 / 2, -w1 / 2 + w5)]


def test_no_low_speed_swept_path_of_the_tractor_semitrailer_clears_the_iso3888_2_gates():
    """ISO 3888-2 is written for vehicles to 3.5 t: a car clears it at walking pace on many paths of the
    family, the thesis tractor-semitrailer (its vehicle file's axles, fifth wheel and widths; the footprints
    the course counts) hits cones on every one (docs/closed_loop.md). Kinematic: no tyre slip, so no
    speed's dynamics; the simulated runs hit 5-7 cones at 10-60 km/h."""
    p = load_vehicle()
    xs = {a.name: a.x_m for a in p.axles}
    tr = [a.x_m for a in p.axles if a.unit == "tractor"]
    tl = [a.x_m for a in p.axles if a.unit == "trailer"]
    rear1 = float(np.mean(tr[1:]))  # the tandem's centre: the tractor's kinematic rear axle
    kingpin = -float(p["fifth_wheel"]["tractor_cg_to_fifth_wheel_m"])  # same frame as the axles (the tractor cg)
    rear2 = float(np.mean(tl))
    from tankmj.log.scene import FRONT_OVERHANG, REAR_OVERHANG
    from tankmj.sim.course import TRAILER_FRONT_M

    length2 = float(p["semitrailer"]["length_m"])
    units = [(tr[0] - rear1, kingpin - rear1, min(tr) - REAR_OVERHANG - rear1, tr[0] + FRONT_OVERHANG - rear1,
              0.5 * float(p["tractor"]["width_m"])),
             (kingpin - rear2, 0.0, kingpin + TRAILER_FRONT_M - length2 - rear2, kingpin + TRAILER_FRONT_M - rear2,
              0.5 * float(p["semitrailer"]["width_m"]))]
    assert xs["axle1"] == tr[0]
    x = np.arange(-25.0, 95.0, 0.2)
    w = float(p["tractor"]["width_m"])
    lanes = _iso_lanes(w)
    paths = _path_family(lanes, x)
    truck = _kinematic_hits(units, lanes, paths, x)
    tractor = _kinematic_hits(units[:1], lanes, paths, x)
    # a car of the standard's class through its own course (w 1.8 m: wheelbase 2.7 m, overhangs 0.9 / 0.8 m)
    car = _kinematic_hits([(2.7, 0.0, -0.9, 3.5, 0.9)], _iso_lanes(1.8), _path_family(_iso_lanes(1.8), x), x)
    assert len(paths) > 300
    assert (car == 0).sum() > 10  # the check can pass: the standard's own vehicle class clears it
    assert truck.min() >= 1, "some path of the family clears the course"
    assert tractor.min() >= 1  # the tractor alone already touches one (its 8.6 m footprint in 13.5 m gaps)
    print(f"fewest cones hit over {len(paths)} paths: tractor-semitrailer {truck.min()}, tractor {tractor.min()}, car {car.min()}")


def test_a_closed_loop_runs_manoeuvre_starts_with_its_driver():
    """The driver steers from the start: a lift-off on the exit ramp (no open-loop input) is the manoeuvre's,
    not an overload at rest (the sweeps' status ``overloaded``); without a driver: the first input's time."""
    from tankmj.sim.overload import apply_overload, manoeuvre_start_s

    ramp = load_scenario(ROOT / "scenarios" / "standard" / "exit_ramp.toml")
    assert manoeuvre_start_s(ramp) == 0.0
    res = {"status": "wheel_lift_off", "metrics": {"lift_off_t_s": 3.6, "lift_off_wheel": "axle5_right"}}
    assert apply_overload(ramp, res)["status"] == "wheel_lift_off"
    open_loop = load_scenario(ROOT / "scenarios" / "standard" / "straight_braking.toml")
    assert manoeuvre_start_s(open_loop) == pytest.approx(1.0, abs=0.01)
    assert apply_overload(open_loop, {**res, "metrics": {"lift_off_t_s": 0.5}})["status"] == "overloaded"
