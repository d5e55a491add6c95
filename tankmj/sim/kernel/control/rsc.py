"""Roll stability control (RSC): automatic, graded braking on the trailer's lateral acceleration, inside the loop.

What the trailer EBS makers describe (WABCO TEBS "Roll Stability Support", Knorr-Bremse "RSP"; ECE R13's
vehicle stability function): the trailer modulator's own lateral accelerometer, a threshold set below the
laden trailer's rollover threshold, and an automatic application of the trailer's brakes (the tractor's too
where a tractor stability control brakes) that cuts the speed before the roll builds up; the engine's torque
is cut while it brakes, and the makers' tractor systems disengage the cruise control when they intervene:
here the first intervention turns the speed hold (:mod:`.speed_hold`, the held entry speed) off for the
rest of the run, as a driver who lifts off the throttle (the speed hold would otherwise drive back to the
entry speed with the torque of its whole speed error).

The law, every ``period`` steps (the ECU cycle):

- ``ay``: the trailer accelerometer's proper acceleration turned to the world frame, plus gravity, its
  component across the tractor's velocity (as the records' ``ay_trailer_g``), through a first-order filter
  of ``tau_filter_s`` (the ECU's low-pass);
- it switches on when ``|ay| > ay_on`` and off when ``|ay| < ay_off`` (hysteresis);
- while on, its demand is graded with the lateral acceleration: ``p_max (|ay| - ay_off) / (ay_full - ay_off)``,
  clipped to [0, p_max] (a chamber pressure above push-out, Pa); off, 0;
- every step its pressure ``p`` moves toward the demand, first order with ``tau_apply_s`` rising and
  ``tau_release_s`` falling (the modulator's build and exhaust), vented to 0 below :data:`P_VENTED`;
- the braked wheel sides (``braked``: the wheels of the units the RSC brakes) get ``max(driver's, p)``.

It runs before :mod:`.antilock`, so the ABS regulates what it applies. Not modelled: the makers' low-pressure
test pulses that look for a lifting inner wheel (the graded application here needs no wheel-lift detection)
and a tractor yaw control. Parameters: ``tankmj/data/rsc.toml`` (their sources there; all assumed);
:func:`tankmj.sim.slots.Slots.set_rsc` fills a slot's rows from a :class:`tankmj.sim.driving.RscSpec`."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .signals import SIG_RSC, SIG_RSC_AY
from ....units import G

P_VENTED = 100.0  # Pa: below this a releasing pressure is vented (0: the speed hold drives again)


class Rsc(NamedTuple):
    on: np.ndarray  # (n,) int8
    braked: np.ndarray  # (n, w) int8: a wheel side the RSC brakes
    accel_adr: np.ndarray  # (n,) int64: the trailer accelerometer's sensordata address
    accel_site: np.ndarray  # (n,) int64: its site (the frame it reads in)
    period: np.ndarray  # (n,) int64: steps per ECU cycle
    tau_filter_s: np.ndarray  # (n,) s
    ay_on: np.ndarray  # (n,) m/s^2
    ay_off: np.ndarray  # (n,) m/s^2
    ay_full: np.ndarray  # (n,) m/s^2
    p_max: np.ndarray  # (n,) Pa above push-out
    tau_apply_s: np.ndarray  # (n,) s
    tau_release_s: np.ndarray  # (n,) s
    ay: np.ndarray  # (n,) m/s^2: the filtered lateral acceleration (state)
    active: np.ndarray  # (n,) int8 (state)
    demand: np.ndarray  # (n,) Pa (state)
    p: np.ndarray  # (n,) Pa (state)


def new(n: int, n_wheels: int) -> Rsc:
    z, o = np.zeros, np.ones
    return Rsc(on=z(n, np.int8), braked=z((n, n_wheels), np.int8), accel_adr=z(n, np.int64), accel_site=z(n, np.int64),
               period=o(n, np.int64), tau_filter_s=o(n), ay_on=o(n), ay_off=o(n), ay_full=o(n), p_max=z(n),
               tau_apply_s=o(n), tau_release_s=o(n), ay=z(n), active=z(n, np.int8), demand=z(n), p=z(n))


@njit(inline="always")
def lateral_acceleration(mj, adr, site):
    """The accelerometer at sensordata ``adr`` (in site ``site``'s frame) as a planar lateral acceleration
    (m/s^2, + left of the tractor's velocity): its proper acceleration in the world frame plus gravity."""
    R = mj.site_xmat[site]
    a0, a1, a2 = mj.sensordata[adr], mj.sensordata[adr + 1], mj.sensordata[adr + 2]
    ax = R[0] * a0 + R[1] * a1 + R[2] * a2
    ay = R[3] * a0 + R[4] * a1 + R[5] * a2
    vx, vy = mj.qvel[0], mj.qvel[1]
    v = math.hypot(vx, vy)
    if v < 1e-9:
        return 0.0
    return (-vy * ax + vx * ay) / v


@njit(inline="always")
def step(s, j, dt, u, R, h, sig, mj):
    """Slot ``s`` before its own step ``j``: every ``period`` steps the filtered lateral acceleration, the
    on/off state and the demand, every step the pressure, into the braked wheels' ``u.brake_p``; its first
    intervention turns the speed hold ``h`` off for the rest of the run. Nothing while settling or when
    ``on`` is 0."""
    if R.on[s] == 0 or j < 0:
        return
    if j % R.period[s] == 0:
        T = R.period[s] * dt
        a = lateral_acceleration(mj, R.accel_adr[s], R.accel_site[s])
        R.ay[s] += (a - R.ay[s]) * (1.0 - math.exp(-T / R.tau_filter_s[s]))
        ay = abs(R.ay[s])
        if R.active[s] == 0 and ay > R.ay_on[s]:
            R.active[s] = 1
            if h.on[s] != 0:  # the intervention cancels the cruise control: no drive torque from here on
                h.on[s] = 0
                for w in range(u.drive.shape[1]):
                    u.drive[s, w] = 0.0
        elif R.active[s] != 0 and ay < R.ay_off[s]:
            R.active[s] = 0
        d = 0.0
        if R.active[s] != 0:
            d = R.p_max[s] * min(max((ay - R.ay_off[s]) / (R.ay_full[s] - R.ay_off[s]), 0.0), 1.0)
        R.demand[s] = d
        sig[s, SIG_RSC_AY] = R.ay[s] / G
    d, p = R.demand[s], R.p[s]
    tau = R.tau_apply_s[s] if d > p else R.tau_release_s[s]
    p = d + (p - d) * math.exp(-dt / tau)
    if d == 0.0 and p < P_VENTED:
        p = 0.0
    R.p[s] = p
    sig[s, SIG_RSC] = p
    if p <= 0.0:
        return
    for w in range(u.brake_p.shape[1]):
        if R.braked[s, w] != 0 and u.brake_p[s, w] < p:
            u.brake_p[s, w] = p
