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


ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from stepping import PARKED_SLOSH, held_tank_ringing  # noqa: E402  (the tests' held-tank run)

from tankmj.sim.runner import run_one  # noqa: E402
from tankmj.sim.scenario import load_scenario  # noqa: E402

LANE = ROOT / "scenarios" / "standard" / "lane_change.toml"
SLOW = ('steer={kind="ramp_step", start_s=0.5, ramp_s=5.0, amplitude_deg=1.5}', "duration_s=9")


def metrics(model, *over):
    r = run_one(load_scenario(LANE, [f'liquid_model="{model}"', *over]))
    assert r["status"] == "completed", r["status"]
    return r["metrics"]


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
        f, f0, dt = held_tank_ringing(load_scenario(LANE, list(PARKED_SLOSH)), reaction)
        print(f"| parked vehicle, tank held, lateral release, reaction {'on' if reaction else 'off'} ({dt * 1e3:g} ms): "
              f"ringing | {f:.4f} Hz against the mode's {f0:.4f} Hz, **{f / f0 - 1:+.1%}**"
              f"{' (test: 3 %)' if not reaction else ''} |")


if __name__ == "__main__":
    main()
