"""The FMU's liquid at run time: its table, its slosh modes and the kernel's records, from the FMU's resources
(or rebuilt by tankmj for other parameters), and one evaluation per FMI call (:func:`tankmj.fmu.kernel.liquid_step`)."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..errors import TankmjError
from ..liquid.slosh import VehicleSlosh
from ..liquid.solve import G, body_force
from ..liquid.table import TableArrays
from ..vehicle import liquid_step as L
from ..vehicle import physics as P
from .kernel import I_F, N_IN, N_OUT, liquid_step, one_body_views

TABLE = "table.npz"


class FmuLiquid:
    """The liquid of the FMU's tank at ``fill`` and ``density`` (kg/m^3), kineto-static or with slosh modes of
    damping ratio ``zeta``: the packaged table and modes when the parameters are the built ones, else tankmj's
    own (:func:`tankmj.liquid.solver_for`, :func:`tankmj.liquid.cache.get_table`,
    :func:`tankmj.liquid.slosh.vehicle_slosh`)."""

    def __init__(self, res: Path, cfg: dict, fill: float, density: float, zeta: float):
        self.dyn = 1 if cfg["liquid_model"] == "slosh" else 0
        if not 0.0 <= zeta < 1.0:
            raise TankmjError("damping_ratio", f"must be in [0, 1), got {zeta:g}")
        if abs(fill - cfg["fill"]) <= 1e-12 and abs(density - cfg["density_kg_m3"]) <= 1e-9 * density:
            with np.load(res / TABLE, allow_pickle=False) as z:
                self.table = TableArrays(**{k: (float(z[k]) if z[k].ndim == 0 else np.ascontiguousarray(z[k]))
                                            for k in TableArrays._fields})
                self.p_shift = float(z["p_shift"])
            self.mass_kg = float(cfg["mass_kg"])
            modes = VehicleSlosh(**{f.name: (tuple(v) if isinstance(v, list) else v)
                                    for f in fields(VehicleSlosh) if (v := cfg["modes"].get(f.name)) is not None}) \
                if cfg["modes"] else None
        else:
            from .build import tank_from_resources, liquid_of

            tank = tank_from_resources(res, cfg)
            table, modes = liquid_of(tank, fill, density, cfg["liquid_model"])
            self.table, self.p_shift, self.mass_kg = table.arrays(), float(table.p_shift), float(table.mass_kg)
        self.modes = modes
        n = 2
        self.p, self.p0 = P.new_params(1, 1, 1, n), P.new_params(1, 1, 1, n)
        self.st = P.new_state(1, 1, 0, n)
        e = np.zeros(0, np.int64)
        arrays = dict.fromkeys(P.Index._fields[:16], e) | {"tyre_offset": np.zeros(0)}  # (no wheels)
        self.ix = P.Index(**arrays, fw_roll_q=0, fw_roll_d=0, accel=0, liquid_body=0, tank_site=0, relax=0)
        self.views = one_body_views()
        self.zeta = float(zeta)
        self._dt = None
        if self.dyn:
            if modes.n_modes != 2:
                raise TankmjError("liquid_model", f"the FMU carries one pair of slosh modes, got {modes.n_modes}")
            for rec in (self.p, self.p0):
                L.set_slosh_params(rec, 0, modes, self.zeta, None)
            self.p0.sl_T[0] = (1.0, 0.0, 0.0, 1.0)  # the identity: re-read the modes at new inputs
        self.out = np.zeros(N_OUT)
        # the initial state: the liquid at rest in the tank at rest (the modes at the static slopes)
        self._f = np.array([0.0, 0.0, -G])
        # the compiled step, resolved once to its entry point for these arguments (numba's dispatcher re-types
        # them on every call, ~6 us)
        self.inp = np.zeros(N_IN)
        self.inp[I_F + 2] = -G
        self._args = (self.mass_kg, self.st, self.ix, self.views, self.table, self.p_shift, self.inp, self.out)
        full = (self.dyn, self.mass_kg, self.p0, *self._args[1:])
        liquid_step(*full)  # compiles, or loads from numba's cache
        self._step = liquid_step.overloads[tuple(liquid_step.typeof_pyval(a) for a in full)].entry_point
        self.st.slosh[:] = 0.0  # (the identity moved nothing: the modes at rest; cleared all the same)

    def evaluate(self, ax, ay, az, roll, pitch, wx, wy, wz, alx, aly, alz, advance: bool, step: float) -> list:
        """The outputs (:data:`tankmj.fmu.kernel.N_OUT` floats, the FMU's OUTPUTS order) for the inputs (the
        FMU's INPUTS order: the tank's acceleration (m/s^2), roll and pitch (rad), its angular velocity (rad/s)
        and acceleration (rad/s^2) in the tank frame); with ``advance`` after a step of ``step`` s with these
        inputs held."""
        f = body_force(ax / G, ay / G, roll, pitch)
        fx, fy, fz = G * float(f[0]), G * float(f[1]), G * float(f[2]) - az
        if not fz < -L.MIN_BODY_FORCE_Z:  # no downward body force: the liquid keeps its last state
            fx, fy, fz = self._f
        self._f = fx, fy, fz
        adv = bool(advance and self.dyn and step > 0)
        if adv and step != self._dt:
            for k, w in enumerate(self.modes.omega_rad_s):
                self.p.sl_T[0, k] = L.slosh_transition(w, self.zeta, step)
            self._dt = step
        self.inp[:] = (fx, fy, fz, alx, aly, alz, wx, wy, wz)
        a = self._args
        self._step(self.dyn, a[0], self.p if adv else self.p0, *a[1:])
        return self.out.tolist()


def read_config(res: Path) -> dict:
    return json.loads((Path(res) / "tankmj_fmu.json").read_text())
