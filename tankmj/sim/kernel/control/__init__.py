"""The controllers: what writes each slot's inputs (steer, brake chamber pressure per wheel end, drive
torque per wheel end) inside the compiled loop, before every step's forces, from the slot's state.

One interface: a controller is a module with a NamedTuple of per-slot arrays (its parameters, its own
state and an ``on`` flag per slot) and a compiled ``step(s, j, ...)`` that reads slot ``s``'s state at its
own step ``j`` (MuJoCo's qpos/qvel/sensors, the kernel's wheel loads and slips, the road, the time j dt)
and writes its inputs (:class:`tankmj.vehicle.physics.Inputs`) and its signals (``sig``: the row of
:mod:`.signals` every record takes). :class:`Control` holds one of each; :func:`step` runs them in order,
each on the inputs the ones before it wrote. A controller with state keeps it in its own arrays, so no
Python runs per step; a new controller is a new module, a field here and a line in :func:`step`.

The order: :mod:`.speed` (the target speed along the road, for the speed hold), :mod:`.speed_hold` (a drive
torque holding the target speed, reading the brake pressure the last step applied), :mod:`.open_loop`
(the scenario's steer and brake as functions of time), :mod:`.driver` (path following: its steer replaces
the open-loop one), :mod:`.rsc` (roll stability control: its automatic brake pressure where it exceeds the
driver's), :mod:`.antilock` (ABS: its modulators regulate the pressures the wheels get). A run without a
road, driver, RSC or ABS has those off: its inputs are the open loop's and the speed hold's alone."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import antilock, driver, open_loop, rsc, speed, speed_hold
from .signals import N_SIG, SIG_STEER

__all__ = ["Control", "new", "off", "step", "N_SIG"]


class Control(NamedTuple):
    speed_hold: speed_hold.SpeedHold
    open_loop: open_loop.OpenLoop
    driver: driver.Driver
    speed: speed.Speed
    antilock: antilock.Antilock
    rsc: rsc.Rsc
    sig: np.ndarray  # (n, N_SIG): the controllers' signals (.signals)


def new(n: int, n_wheels: int, ncol: int = 1) -> Control:
    return Control(speed_hold=speed_hold.new(n, n_wheels), open_loop=open_loop.new(n, ncol), driver=driver.new(n),
                   speed=speed.new(n), antilock=antilock.new(n, n_wheels), rsc=rsc.new(n, n_wheels),
                   sig=np.zeros((n, N_SIG)))


def off(C: Control, s=slice(None)) -> None:
    """Every controller of slot(s) ``s`` off (a slot's inputs then stay as its caller sets them)."""
    for c in C:
        if hasattr(c, "on"):
            c.on[s] = 0


@njit(inline="always")
def step(s, j, dt, u, C, mj, K):
    """Every controller of slot ``s`` before its own step ``j`` (< 0: settling), in order; ``mj``: the
    slot's MuJoCo views (:class:`tankmj.vehicle.physics.Views`), ``u`` the kernel's inputs, ``K`` the
    kernel (its road, index and state)."""
    speed.step(s, j, u, C.speed, C.speed_hold, C.sig)
    speed_hold.step(s, j, dt, u, C.speed_hold, mj.qvel)
    open_loop.step(s, j, u, C.open_loop)
    driver.step(s, j, dt, u, C.driver, C.sig, mj, K.road)
    rsc.step(s, j, dt, u, C.rsc, C.speed_hold, C.sig, mj)
    antilock.step(s, j, dt, u, C.antilock, C.sig, mj, K.index, K.state)
    C.sig[s, SIG_STEER] = u.steer[s]
