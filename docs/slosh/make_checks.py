"""Measure the vehicle rows of docs/slosh.md "Checks" (tests/test_slosh_vehicle.py's runs) at the scenarios' own
step (the default, 2 ms) and print them as the doc's table rows (measured, not typed).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python docs/slosh/make_checks.py

The runs are the tests' own: the slow steer and the ISO 14791 lane change (scenarios/standard/lane_change.toml)
with each liquid model, and the parked T3 with its tank held (suspension, auxiliary roll and fifth-wheel
stiffness 100 x, brakes on, tyres without relaxation) released from a lateral free-surface slope of 0.05, its
mode's reaction off and on.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from stepping import step  # noqa: E402  (the tests' stepping of one vehicle)

from tankmj.sim.build import build  # noqa: E402
from tankmj.sim.runner import run_one  # noqa: E402
from tankmj.sim.scenario import load_scenario  # noqa: E402
from tankmj.vehicle import liquid_step as L  # noqa: E402

LANE = ROOT / "scenarios" / "standard" / "lane_change.toml"
SLOW = ('steer={kind="ramp_step", start_s=0.5, ramp_s=5.0, amplitude_deg=1.5}', "duration_s=9")


def metrics(model, *over):
    r = run_one(load_scenario(LANE, [f'liquid_model="{model}"', *over]))
    assert r["status"] == "completed", r["status"]
    return r["metrics"]


def held_tank(reaction: bool):
    """The held tank's lateral ringing (Hz, the spectral peak of the mode's amplitude over 30 s) and the
    mode's own frequency."""
    scn = load_scenario(LANE, ['liquid_model="slosh"', "slosh_damping_ratio=0.0", "speed_kmh=0", "hold_speed=false"])
    veh = build(scn).vehicle
    veh.set_slosh(veh.slosh, 0.0, reaction=reaction)
    for f in ("k1", "aux_roll", "fw_k"):
        getattr(veh.params, f)[:] *= 100.0
    veh.index = veh.index._replace(relax=0)
    veh.reset(0.0)
    veh.brake_pressure[:] = 5e4
    dt = veh.model.opt.timestep
    step(veh, round(2.0 / dt))
    veh.state.slosh[0] = 0.0
    veh.state.slosh[0, 1, L.SL_S] = 0.05
    n = round(30.0 / dt)
    e = np.empty(n)
    for i in range(n):
        step(veh)
        e[i] = veh.state.slosh[0, 1, L.SL_S] - veh.state.slosh[0, 1, L.SL_KS]
    X = np.abs(np.fft.rfft((e - e.mean()) * np.hanning(n), 16 * n))
    f = np.fft.rfftfreq(16 * n, dt)
    band = (f > 0.05) & (f < 3.0)
    return float(f[band][np.argmax(X[band])]), float(veh.slosh.frequency_hz[1]), dt


def main():
    ks, sl = metrics("kineto_static", *SLOW), metrics("slosh", *SLOW)
    a, b = ks["ltr_peak"], sl["ltr_peak"]
    print(f"| slow steer (5 s ramp to 1.5 deg, T3 50 %, 80 km/h): LTR peak slosh / kineto-static | "
          f"{b:.4f} / {a:.4f} = **{b / a - 1:+.2%}** (test: 2 %) |")
    ks, sl = metrics("kineto_static"), metrics("slosh")
    print(f"| ISO 14791 lane change (scenarios/standard/lane_change.toml): LTR peak kineto-static -> slosh | "
          f"{ks['ltr_peak']:.4f} -> {sl['ltr_peak']:.4f}, **{sl['ltr_peak'] / ks['ltr_peak'] - 1:+.1%}** (test: 2 %); "
          f"RWA {ks['rwa']:.3f} -> {sl['rwa']:.3f}; slosh cg peak {max(sl['slosh_cg_peak_m']):.3f} m |")
    for reaction in (False, True):
        f, f0, dt = held_tank(reaction)
        print(f"| parked vehicle, tank held, lateral release, reaction {'on' if reaction else 'off'} ({dt * 1e3:g} ms): "
              f"ringing | {f:.4f} Hz against the mode's {f0:.4f} Hz, **{f / f0 - 1:+.1%}**"
              f"{' (test: 3 %)' if not reaction else ''} |")


if __name__ == "__main__":
    main()
