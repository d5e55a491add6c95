"""Stepping a vehicle by hand in tests: the run loop's own compiled step (:class:`tankmj.sim.slots.Slots`,
the vehicle's own arrays as its one slot), with the inputs the test sets (``v.steer_cmd``, ``v.brake_torque``,
``v.brake_pressure``, ``v.drive_torque``) and no controllers."""

from __future__ import annotations

import weakref

from tankmj.sim.slots import Slots

_SLOTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def step(v, n: int = 1) -> None:
    """``n`` steps of vehicle ``v``; AssertionError when it diverged."""
    sl = _SLOTS.get(v)
    K = sl.kernel if sl is not None else None
    if K is None or any(a is not b for a, b in ((K.index, v.index), (K.params, v.params), (K.state, v.state),
                                                 (K.inputs, v.inputs), (K.tables, v.tables))):
        sl = _SLOTS[v] = Slots.of(v)  # (set_slosh resizes the records; a test may replace the index)
    if not sl.advance(n):
        raise AssertionError(f"the vehicle diverged: {sl.failure(0)}")


#: the parked runs' slosh overrides: the dynamic liquid undamped, the vehicle at rest, no drive
PARKED_SLOSH = ('liquid_model="slosh"', "slosh_damping_ratio=0.0", "speed_kmh=0", "hold_speed=false")


def released_parked(scn, settle_s: float, held: bool = False, reaction: bool = True):
    """The vehicle of ``scn`` (a parked slosh scenario, :data:`PARKED_SLOSH`) with tyres that slip from the
    instantaneous velocities (relaxation freezes at v = 0) and the brakes on (50 kPa), its tank ``held``
    (suspension, auxiliary roll and fifth-wheel stiffness x 100) and its lateral mode's ``reaction`` on or off,
    settled for ``settle_s`` and released from a lateral modal slope of 0.05."""
    from tankmj.sim.build import build
    from tankmj.vehicle import liquid_step as L

    veh = build(scn).vehicle
    if held or not reaction:
        veh.set_slosh(veh.slosh, 0.0, reaction=reaction)
    if held:
        for f in ("k1", "aux_roll", "fw_k"):
            getattr(veh.params, f)[:] *= 100.0
    veh.index = veh.index._replace(relax=0)
    veh.reset(0.0)
    veh.brake_pressure[:] = 5e4
    step(veh, round(settle_s / veh.model.opt.timestep))
    veh.state.slosh[0] = 0.0
    veh.state.slosh[0, 1, L.SL_S] = 0.05
    return veh


def held_tank_ringing(scn, reaction: bool, record_s: float = 30.0):
    """The held tank's lateral ringing (:func:`released_parked`, settled 2 s): the spectral peak (Hz) of its
    mode's amplitude over ``record_s``, the mode's own frequency (Hz) and the step (s)."""
    import numpy as np

    from tankmj.vehicle import liquid_step as L

    veh = released_parked(scn, 2.0, held=True, reaction=reaction)
    dt = veh.model.opt.timestep
    n = round(record_s / dt)
    e = np.empty(n)
    for i in range(n):
        step(veh)
        e[i] = veh.state.slosh[0, 1, L.SL_S] - veh.state.slosh[0, 1, L.SL_KS]
    X = np.abs(np.fft.rfft((e - e.mean()) * np.hanning(n), 16 * n))
    f = np.fft.rfftfreq(16 * n, dt)
    band = (f > 0.05) & (f < 3.0)
    return float(f[band][np.argmax(X[band])]), float(veh.slosh.frequency_hz[1]), dt
