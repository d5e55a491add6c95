"""Static equilibrium of the printed geometry: axle loads, spring preloads and tyre loads at rest.

Thesis section 4.2: the suspension force of eq. 4.21 is the perturbation about the static equilibrium,
the static load being carried as preload. The equilibrium is that of two rigid units on level ground:

- the trailer's sprung weight (empty body plus cargo) rests on the kingpin and on its axle group, by the
  lever rule about the kingpin;
- the tractor's sprung weight plus the kingpin load rests on its two axle groups (lever rule);
- the axles of one group (a tandem) share their group's load equally (the thesis lumps a tandem into a
  composite axle "assuming small load transfer with the axles in a tandem group");
- each axle's sprung load is split equally between its two springs; a tyre carries its share of the
  sprung load plus the axle's own (unsprung) weight.

Positions along x are those of the vehicle file: tractor axles from the tractor cg, trailer axles and
the cargo from the kingpin (+ forward).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import TankmjError
from .params import Params
from ..units import G



class Statics(NamedTuple):
    axle_load_N: np.ndarray  # (a,) on the ground, per axle (sprung share + unsprung weight)
    sprung_load_N: np.ndarray  # (a,) carried by the axle's two springs
    spring_preload_N: np.ndarray  # (a,) per spring
    tyre_load_N: np.ndarray  # (a,) per tyre
    kingpin_load_N: float


def _lever(weight, x_cg, x_a, x_b):
    """Loads at supports a and b (positions x_a, x_b) of a weight at x_cg."""
    fb = weight * (x_cg - x_a) / (x_b - x_a)
    return weight - fb, fb


def static_loads(p: Params, cargo_mass_kg: float = 0.0, cargo_x_from_kingpin_m: float = 0.0) -> Statics:
    axles = p.axles
    n = len(axles)
    sprung = np.zeros(n)
    st = p["semitrailer"]
    w_tr = (st["sprung_mass_empty_kg"] + cargo_mass_kg) * G
    x_tr = (-st["cg_to_fifth_wheel_m"] * st["sprung_mass_empty_kg"] + cargo_x_from_kingpin_m * cargo_mass_kg) / (
        st["sprung_mass_empty_kg"] + cargo_mass_kg)
    trailer = [k for k, a in enumerate(axles) if a.unit == "trailer"]
    x_tg = float(np.mean([axles[k].x_m for k in trailer]))
    kingpin, group = _lever(w_tr, x_tr, 0.0, x_tg)
    sprung[trailer] = group / len(trailer)
    tractor = [k for k, a in enumerate(axles) if a.unit == "tractor"]
    groups = list(dict.fromkeys(axles[k].group for k in tractor))
    members = [[k for k in tractor if axles[k].group == g] for g in groups]
    xg = [float(np.mean([axles[k].x_m for k in m])) for m in members]
    x_kp = -p["fifth_wheel"]["tractor_cg_to_fifth_wheel_m"]
    w1 = p["tractor"]["sprung_mass_kg"] * G
    fa1, fb1 = _lever(w1, 0.0, xg[0], xg[1])
    fa2, fb2 = _lever(kingpin, x_kp, xg[0], xg[1])
    for m, f in zip(members, (fa1 + fa2, fb1 + fb2)):
        sprung[m] = f / len(m)
    if np.any(sprung <= 0):
        k = int(np.argmin(sprung))
        raise TankmjError("axles", f"{axles[k].name} carries no static load ({sprung[k]:.0f} N): the cg lies outside "
                          "its unit's supports")
    unsprung = np.array([a.unsprung_mass_kg for a in axles]) * G
    tyres = np.array([2 * a.tires_per_side for a in axles])
    return Statics(sprung + unsprung, sprung, sprung / 2, (sprung + unsprung) / tyres, float(kingpin))


def spring_deflection(preload_N, k1, k2):
    """Static deflection (m) of a spring K1 e + K2 e^5 carrying ``preload_N`` from its free length (the
    composite readings of docs/vehicle.md); Newton's method on the monotone polynomial."""
    e = preload_N / k1
    for _ in range(60):
        f = k1 * e + k2 * e**5 - preload_N
        e -= f / (k1 + 5 * k2 * e**4)
    return e
