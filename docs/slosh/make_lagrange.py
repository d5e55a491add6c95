"""Measure the figures of docs/slosh.md "The liquid in transients" (issue 22) and write them to
docs/slosh/lagrange_results.json: the independent references (tests/reference_lagrange_roll.py,
tests/reference_pitchplane.py) in every liquid variant, against tankmj's own runs.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python docs/slosh/make_lagrange.py [parked lane braking]   # all: ~30 min

Sections named on the command line are measured again and merged into the file's others.

The helpers are the tests' (tests/test_slosh_lagrange.py), so the figures are what the tests check.
"""

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "tests"))

import test_slosh_lagrange as T  # noqa: E402
from reference_lagrange_roll import Liquid, RollYaw  # noqa: E402

from tankmj.liquid.slosh_equivalent import tank_equivalent  # noqa: E402
from tankmj.tank.configs import config  # noqa: E402

OUT = HERE / "lagrange_results.json"
want = set(sys.argv[1:]) or {"parked", "lane", "braking"}
out = json.loads(OUT.read_text()) if OUT.exists() else {}
for key in ("parked_hz", "lane_change_ltr_peak", "braking_axle5_min", "steady_axle5"):
    out.setdefault(key, {})
p, bodies = T.built_bodies()
ty, _ = T.tyres(p)
Lq, Lk = T.roll_liquid(), T.roll_liquid(kernel=True)
eq = tank_equivalent(config("T3"), 0.5, kept=1, density=1384.7, directions=("lateral",))
I_body = eq.kg(eq.lateral, eq.lateral.body_inertia)

# --- the parked ringing ----------------------------------------------------------------------------------
variants = {
    "lagrange": ("lagrange", Lq, {}),
    "kernel": ("kernel", Lk, {}),
    "drive at h1, table I0": ("lagrange", Lk, {}),
    "drive at O, potential-flow I0": ("kernel", Liquid(**{**Lk.__dict__, "I0": Lq.I0}), {}),
    "solid": ("solid", Lq, {}),
}
# (the file's "tankmj former kernel (538d535; ...)" entries were measured on a checkout of 538d535, the merge before
# the Lagrangian kernel, with its own parked test at 0.5 ms and this file's fit at 0.125 ms; the merge keeps them)
if "parked" in want:
    for name, (var, L, kw) in variants.items():
        out["parked_hz"][name] = RollYaw(p, bodies, ty, L, var, **kw).parked_frequencies_hz()[0][:2].tolist()
    out["parked_hz"]["tankmj (MuJoCo, slosh, 0.125 ms, fitted)"] = T.parked_ringing().tolist()
    out["parked_hz"]["lagrange, tyres' standstill slip (damped)"] = [m.frequency_hz for m in T.parked_model("lagrange").parked_damped(T.V_MIN)[:2]]
    out["parked_hz"]["kernel, tyres' standstill slip (damped)"] = [m.frequency_hz for m in T.parked_model("kernel").parked_damped(T.V_MIN)[:2]]
    print(json.dumps(out["parked_hz"], indent=1), flush=True)

# --- the lane change -------------------------------------------------------------------------------------
lane_variants = {
    "ks": ("ks", Lq, {}), "kernel": ("kernel", Lk, {}), "lagrange": ("lagrange", Lq, {}),
    "slosh, drive at h1, table I0": ("lagrange", Lk, {}),
    "slosh, drive at O, potential-flow I0": ("kernel", Liquid(**{**Lk.__dict__, "I0": Lq.I0}), {}),
    "ks, rigid-body drive, frozen inertia": ("ks", Lq, dict(drive="rigid")),
    "ks, rigid-body drive, body inertia": ("ks", Lq, dict(drive="rigid", I_liquid=I_body)),
}
if "lane" in want:
    for name, (var, L, kw) in lane_variants.items():
        out["lane_change_ltr_peak"][name] = T.lane_change_ltr(var, L, **kw)
    out["lane_change_ltr_peak"]["tankmj"] = T.lane_change_tankmj()
    print(json.dumps(out["lane_change_ltr_peak"], indent=1), flush=True)

# --- straight braking ------------------------------------------------------------------------------------
pitch_variants = {
    "ks accelerometer (thesis)": dict(variant="ks", drive="accelerometer", inertia="table"),
    "ks rigid-body": dict(variant="ks", drive="rigid", inertia="body"),
    "ks road point": dict(variant="ks", drive="road", inertia="body"),
    "slosh (kernel)": dict(variant="slosh", z_drive=0.0, inertia="table"),
    "slosh (Lagrangian)": dict(variant="slosh", z_drive=None, inertia="body"),
}
for fill in (0.3, 0.5, 0.7) if "braking" in want else ():
    L = T.pitch_liquid(fill)
    for psi in (10, 20, 30):
        key = f"{fill}/{psi}"
        row = {}
        for name, kw in pitch_variants.items():
            kw = dict(kw)
            if kw.get("z_drive", 0.0) is None:
                kw["z_drive"] = L.h1
            r = T.pitch_run(fill, psi, **kw)
            lr = r["load_ratio"][:, 4]
            row[name] = {"min": float(np.min(lr)), "lift_t_s": r["lift_t"]}
        for liquid in ("kineto_static", "slosh"):
            m = T.tankmj_braking(fill, psi, liquid)
            row[f"tankmj {liquid}"] = {"min": m["axle_load_ratio_min"]["axle5"], "lift_t_s": m.get("lift_off_t_s")}
        model, pp = T.pitch_model(fill, modes=False, variant="ks", drive="rigid", inertia="table")
        ratio, a, _ = model.steady(max(psi * T.PSI - pp["brakes"]["pushout_pressure_Pa"], 0.0))
        out["steady_axle5"][key] = {"ratio": float(ratio[4]), "decel_g": float(a)}
        out["braking_axle5_min"][key] = row
        print(key, json.dumps(row), flush=True)

OUT.write_text(json.dumps(out, indent=1) + "\n")
