"""The run loop's compiled core (tankmj.sim.kernel): its named structures carry their sizes as data (one
compiled loop for every vehicle layout and compartment count), and the controllers write a slot's inputs
before each step as their modules say (the open-loop schedule, the speed hold at its own rate)."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from numba import njit

from tankmj.sim.kernel import control
from tankmj.sim.kernel.control import open_loop, speed_hold
from tankmj.sim.kernel.loop import slot_loop
from tankmj.sim.kernel.state import EndCode
from tankmj.sim.runner import STATUS, run_one
from tankmj.sim.scenario import load_scenario
from tankmj.vehicle import physics as P
from tankmj.vehicle.native import unmanaged

ROOT = Path(__file__).resolve().parents[1]


def _inputs(n=2, w=4):
    return P.new_inputs(n, w)


def test_the_open_loop_plays_its_schedule_column_by_column():
    """Column 0 while settling (j < 0), column j + 1 at the run's step j, the last column past the row's
    end, every wheel end the same pressure; a slot with ``on`` 0 keeps the inputs it has."""
    ol = open_loop.new(2, 4)
    ol.on[0] = 1
    ol.steer[0] = [0.0, 0.1, 0.2, 0.3]
    ol.brake[0] = [0.0, 1e5, 2e5, 3e5]
    u = _inputs()
    u.steer[1], u.brake_p[1] = 7.0, 8.0
    for j, col in ((-5, 0), (-1, 0), (0, 1), (1, 2), (2, 3), (9, 3)):
        open_loop.step(0, j, u, ol)
        open_loop.step(1, j, u, ol)
        assert u.steer[0] == ol.steer[0, col] and np.all(u.brake_p[0] == ol.brake[0, col])
        assert u.steer[1] == 7.0 and np.all(u.brake_p[1] == 8.0)


def _hold(period=5):
    h = speed_hold.new(1, 4)
    h.on[0], h.v_target[0], h.mass[0], h.r0[0], h.period[0] = 1, 20.0, 4e4, 0.5, period
    h.sides[0] = [0.0, 0.0, 1.0, 1.0]
    return h


def test_the_speed_hold_updates_at_its_rate_and_holds_between():
    """At the run's steps 1, 1 + period, ... (after each record) a PI drive torque from the speed then,
    critically damped at tau (e / tau + int(e) / (4 tau^2), times m r0), shared by the driven sides; held
    between updates; nothing while settling."""
    h, u, dt = _hold(), _inputs(1), 0.002
    qvel = np.zeros(6)
    qvel[0] = 19.0  # 1 m/s slow
    for j in (-3, 0):
        speed_hold.step(0, j, dt, u, h, qvel)
        assert np.all(u.drive[0] == 0.0) and h.e_int[0] == 0.0
    speed_hold.step(0, 1, dt, u, h, qvel)
    e_int = 1.0 * 5 * dt
    tq = 4e4 * 0.5 * (1.0 / 2.0 + e_int / 2.0**2 / 4)
    np.testing.assert_allclose(u.drive[0], [0.0, 0.0, tq / 2, tq / 2], rtol=1e-15)
    assert h.e_int[0] == pytest.approx(e_int, rel=1e-15)
    qvel[0] = 25.0
    for j in (2, 3, 4, 5):  # held until step 6
        speed_hold.step(0, j, dt, u, h, qvel)
        np.testing.assert_allclose(u.drive[0], [0.0, 0.0, tq / 2, tq / 2], rtol=1e-15)
    speed_hold.step(0, 6, dt, u, h, qvel)  # 5 m/s too fast: no negative torque, the integral winds back
    assert np.all(u.drive[0] == 0.0) and h.e_int[0] == pytest.approx(e_int - 5.0 * 5 * dt, rel=1e-12)


def test_the_speed_hold_is_off_while_braking():
    h, u, dt = _hold(period=1), _inputs(1), 0.002
    qvel = np.zeros(6)
    u.brake_p[0, 1] = 1.0  # one wheel end's chamber pressure is enough
    speed_hold.step(0, 1, dt, u, h, qvel)
    assert np.all(u.drive[0] == 0.0) and h.e_int[0] == 0.0


def _kernel_parts(nw):
    """What control.step reads of the kernel (its road, index and state) for one slot of ``nw`` one-tyre
    wheels, the road flat."""
    from collections import namedtuple

    from tankmj.vehicle import road as RD

    a, e = np.arange(nw), np.zeros(0, np.int64)
    ix = P.Index(hub_site=a, hub_body=a, wheel_body=a, spin_dof=a, wheel_axle=np.zeros(nw, np.int64), tyre_start=a,
                 tyre_count=np.ones(nw, np.int64), tyre_offset=np.zeros(nw), tyre_mirror=np.zeros(nw, np.int64),
                 bounce_q=e, roll_q=e, bounce_d=e, roll_d=e, steer_q=e, steer_d=e, steer_wheel=e, fw_roll_q=0,
                 fw_roll_d=0, accel=0, liquid_body=0, tank_site=0, relax=0)
    return namedtuple("KernelParts", "road index state")(RD.new(1), ix, P.new_state(1, nw, 0))


def test_the_controllers_run_in_order_on_the_last_steps_brake():
    """control.step: the speed hold reads the brake pressure the last step applied, then the open loop
    writes this step's: a brake that comes on at step j stops the hold from step j + 1."""
    C = control.new(1, 4, 4)
    C.open_loop.on[0] = 1
    C.open_loop.brake[0] = [0.0, 0.0, 5e4, 5e4]  # on from the run's step 1
    h = C.speed_hold
    h.on[0], h.v_target[0], h.mass[0], h.r0[0], h.period[0] = 1, 20.0, 4e4, 0.5, 1
    h.sides[0] = 1.0
    u = _inputs(1)
    z = np.zeros
    views = P.Views(site_xpos=z((4, 3)), site_xmat=z((4, 9)), cvel=z((5, 6)), subtree_com=z((5, 3)), qpos=z(11),
                    qvel=z(10), sensordata=z(3), xfrc=z((5, 6)), qfrc=z(10), body_ipos=z((5, 3)),
                    body_inertia=z((5, 3)), body_iquat=z((5, 4)))
    K = _kernel_parts(4)  # (the road, driver and ABS stay off)
    control.step(0, 0, 0.002, u, C, views, K)
    control.step(0, 1, 0.002, u, C, views, K)  # the hold sees step 0's brake (off): drives; then the brake is on
    assert np.all(u.drive[0] > 0) and np.all(u.brake_p[0] == 5e4)
    control.step(0, 2, 0.002, u, C, views, K)
    assert np.all(u.drive[0] == 0.0)


def test_end_codes_name_every_status():
    assert {STATUS[c] for c in (EndCode.COMPLETED, EndCode.LAST)} == {"completed"}
    assert [STATUS[c] for c in (EndCode.WHEEL_LIFT_OFF, EndCode.ROLLED_OVER, EndCode.STOPPED, EndCode.FAILED)] == [
        "wheel_lift_off", "rolled_over", "stopped", "diverged"]


@pytest.mark.filterwarnings("ignore:.*FE_METHOD")
def test_one_compiled_loop_for_every_vehicle_layout_and_compartment_count():
    """The kernel's structures carry their sizes as data: the thesis vehicle (5 axles, 18 tyres), the
    six-axle tri-axle vehicle (its own tyres) and three compartments of slosh modes all run on the slot
    loop's one compiled signature."""
    over = ["duration_s=0.1", "settle_s=0.05"]
    c3 = [f"tank={ROOT / 'docs/examples/T3_three_compartments.toml'}", "fill=[0.3, 0.7, 0.5]", 'liquid_model="slosh"']
    for extra in ([], ["vehicle=tri_axle_tank_semitrailer", "fill=0.3"], c3):
        r = run_one(load_scenario(ROOT / "scenarios/standard/lane_change.toml", [*over, *extra]))
        assert r["status"] == "completed"
    assert len(slot_loop.overloads) == 1
    assert math.isfinite(r["metrics"]["ltr_peak"])


class _Inner(NamedTuple):
    a: np.ndarray
    k: int


class _Outer(NamedTuple):
    inner: _Inner
    b: np.ndarray
    pair: tuple


@njit
def _through_unmanaged(x):
    y = unmanaged(x)
    y.inner.a[1, 2] = 7.0  # writes reach the caller's arrays
    y.pair[1][0] = -1
    return y.inner.a.sum() + y.b.sum() + y.inner.k + y.pair[0].shape[0] + y.b.strides[0]


def test_unmanaged_arrays_are_the_same_arrays_without_reference_counts():
    """The slot loop sees its arguments' arrays unmanaged (no reference counting per step): nested
    NamedTuples and tuples keep every field, an array keeps its data, shape and strides (a strided view
    too), writes reach the caller's arrays, and the compiled code holds no NRT reference to them."""
    a = np.arange(12.0).reshape(3, 4)
    b = np.arange(10.0)[::2]  # strided: 8-byte elements 16 bytes apart
    x = _Outer(inner=_Inner(a=a, k=3), b=b, pair=(np.zeros(5), np.zeros(2, np.int64)))
    before = sys.getrefcount(a)
    got = _through_unmanaged(x)
    assert a[1, 2] == 7.0 and x.pair[1][0] == -1
    assert got == a.sum() + b.sum() + 3 + 5 + 16
    assert sys.getrefcount(a) == before
    ir = next(iter(_through_unmanaged.inspect_llvm().values()))
    body = ir[ir.index("define"):]
    assert "NRT_incref" not in body.split("define")[1]  # the function itself: no increments left
