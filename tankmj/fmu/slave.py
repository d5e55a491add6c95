"""The FMU's model: an FMI 2.0 co-simulation slave (pythonfmu) of the liquid in one tank (docs/fmu.md).

The FMU carries, in its resources, the tank (a configuration name, a design file or the placed mesh), its
liquid table at the built fill and density (:mod:`tankmj.liquid.table`'s arrays) and, for the dynamic
liquid, the slosh modes (:class:`tankmj.liquid.slosh.VehicleSlosh`). Changing the parameters ``fill`` or
``density`` before initialisation rebuilds them at ``exitInitializationMode`` with tankmj's own solver,
table cache and mode analysis (seconds). Each step is :func:`tankmj.fmu.kernel.liquid_step`.

Variables (tank frame, ISO 8855: x forward, y left, z up; SI): see :data:`INPUTS`, :data:`OUTPUTS`,
:data:`PARAMETERS`. The outputs follow the inputs at once (direct feedthrough: a ``getReal`` after
``setReal`` sees the new inputs); the slosh modes advance in ``doStep`` with the inputs held over the step.
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String

# (name, unit, description); value references follow this order: parameters, inputs, outputs
PARAMETERS = (
    ("fill", "1", "liquid volume / tank volume, in (0, 1); another value than the built one rebuilds the table "
                  "(and modes) at initialisation"),
    ("density", "kg/m3", "liquid density; another value than the built one rebuilds the table at initialisation"),
    ("damping_ratio", "1", "damping ratio zeta of the slosh modes, in [0, 1) (slosh model only)"),
)
INPUTS = (
    ("a_x", "m/s2", "tank's acceleration along its x axis (forward), without gravity; braking < 0"),
    ("a_y", "m/s2", "tank's acceleration along its y axis (left), without gravity; a left turn > 0"),
    ("a_z", "m/s2", "tank's acceleration along its z axis (up), without gravity"),
    ("roll", "rad", "tank roll angle about its x axis, left side up > 0 (turns gravity into the tank frame)"),
    ("pitch", "rad", "tank pitch angle about its y axis, nose down > 0 (turns gravity into the tank frame)"),
    ("omega_x", "rad/s", "tank's angular velocity about its x axis (tank frame; drives the slosh modes at their "
                         "masses' heights, 0 if not given)"),
    ("omega_y", "rad/s", "tank's angular velocity about its y axis (tank frame)"),
    ("omega_z", "rad/s", "tank's angular velocity about its z axis (tank frame)"),
    ("alpha_x", "rad/s2", "tank's angular acceleration about its x axis (tank frame; drives the slosh modes at "
                          "their masses' heights, 0 if not given)"),
    ("alpha_y", "rad/s2", "tank's angular acceleration about its y axis (tank frame)"),
    ("alpha_z", "rad/s2", "tank's angular acceleration about its z axis (tank frame)"),
)
OUTPUTS = (
    ("F_x", "N", "force of the liquid on the tank, x (tank frame)"),
    ("F_y", "N", "force of the liquid on the tank, y (tank frame)"),
    ("F_z", "N", "force of the liquid on the tank, z (tank frame; its weight at rest: -m g)"),
    ("M_x", "N.m", "moment of the liquid on the tank about the tank origin, x"),
    ("M_y", "N.m", "moment of the liquid on the tank about the tank origin, y"),
    ("M_z", "N.m", "moment of the liquid on the tank about the tank origin, z"),
    ("cg_x", "m", "liquid's centre of gravity, x (tank frame)"),
    ("cg_y", "m", "liquid's centre of gravity, y (tank frame)"),
    ("cg_z", "m", "liquid's centre of gravity, z (tank frame)"),
    ("I_xx", "kg.m2", "liquid's moment of inertia about its cg, xx (tank axes)"),
    ("I_yy", "kg.m2", "liquid's moment of inertia about its cg, yy"),
    ("I_zz", "kg.m2", "liquid's moment of inertia about its cg, zz"),
    ("I_xy", "kg.m2", "liquid's product of inertia about its cg, xy (+ sum m x y convention)"),
    ("I_xz", "kg.m2", "liquid's product of inertia about its cg, xz"),
    ("I_yz", "kg.m2", "liquid's product of inertia about its cg, yz"),
    ("R_x", "N", "slosh modes' reaction on the tank, x: part of F_x (0 for the kineto-static model)"),
    ("R_y", "N", "slosh modes' reaction on the tank, y: part of F_y (0 for the kineto-static model)"),
    ("MR_x", "N.m", "moment of the modes' reaction about the tank origin, x: part of M_x"),
    ("MR_y", "N.m", "moment of the modes' reaction about the tank origin, y: part of M_y"),
    ("MR_z", "N.m", "moment of the modes' reaction about the tank origin, z: part of M_z"),
    ("slosh_x", "1", "longitudinal mode's amplitude: its free-surface slope less the kineto-static one"),
    ("slosh_y", "1", "lateral mode's amplitude: its free-surface slope less the kineto-static one"),
    ("slosh_rate_x", "1/s", "rate of the longitudinal mode's slope"),
    ("slosh_rate_y", "1/s", "rate of the lateral mode's slope"),
    ("slosh_cg_x", "m", "liquid cg offset the longitudinal mode makes (x)"),
    ("slosh_cg_y", "m", "liquid cg offset the lateral mode makes (y)"),
)
CALCULATED = (
    ("mass", "kg", "liquid mass: density fill tank volume"),
)
# base-unit exponents (FMI 2.0 UnitDefinitions: kg, m, s, rad)
_UNITS = {"1": {}, "m": {"m": "1"}, "m/s2": {"m": "1", "s": "-2"}, "rad": {"rad": "1"}, "N": {"kg": "1", "m": "1", "s": "-2"},
          "N.m": {"kg": "1", "m": "2", "s": "-2"}, "kg": {"kg": "1"}, "kg.m2": {"kg": "1", "m": "2"},
          "kg/m3": {"kg": "1", "m": "-3"}, "1/s": {"s": "-1"},
          "rad/s": {"rad": "1", "s": "-1"}, "rad/s2": {"rad": "1", "s": "-2"}}
CONFIG = "tankmj_fmu.json"
_NAMESPACES: list = []


def keep_namespace(ns: dict):
    """Hold one more reference to the FMU module's namespace ``ns`` (one per run of that module's code: see
    ``tankmj.fmu.build``'s note on pythonfmu's library, which releases one per instance)."""
    _NAMESPACES.append(ns)


class TankmjLiquid(Fmi2Slave):
    """The liquid of one tank at one fill, kineto-static or with its slosh modes (tankmj)."""

    author = "tankmj"
    description = "Liquid in a partly filled tank (tankmj): force, moment, cg and inertia from the tank's acceleration"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        res = Path(self.resources) if self.resources else Path(__file__).parent
        self._res = res
        self._cfg = json.loads((res / CONFIG).read_text())
        self.description = (f"Liquid in tank {self._cfg['tank_name']} (tankmj {self._cfg['tankmj_version']}), "
                            f"{self._cfg['liquid_model']} model, built at fill {self._cfg['fill']:g}, density "
                            f"{self._cfg['density_kg_m3']:g} kg/m3")
        self.fill = float(self._cfg["fill"])
        self.density = float(self._cfg["density_kg_m3"])
        self.damping_ratio = float(self._cfg["damping_ratio"])
        self.liquid_model = self._cfg["liquid_model"]
        self.tank = self._cfg["tank_name"]
        self._u = [0.0] * len(INPUTS)  # a_x, a_y, a_z, roll, pitch, omega_*, alpha_*
        self._vals = [0.0] * len(OUTPUTS)
        self._dirty = True
        self._ready = False
        self._ready_for_outputs = False  # before initialisation the outputs are not computed (pythonfmu reads start values)
        for name, unit, desc in PARAMETERS:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        initial=Fmi2Initial.exact, description=f"{desc} [{unit}]"))
        self._in_k, self._out_k = {}, {}  # value reference -> index in self._u, self._vals
        for k, (name, unit, desc) in enumerate(INPUTS):
            self._in_k[len(self.vars)] = k
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=f"{desc} [{unit}]", getter=lambda k=k: self._u[k],
                                        setter=lambda v, k=k: self.set_real([self._vr_in[k]], [v])))
        self._vr_in = {k: vr for vr, k in self._in_k.items()}
        for k, (name, unit, desc) in enumerate(OUTPUTS):
            self._out_k[len(self.vars)] = k
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated, description=f"{desc} [{unit}]",
                                        getter=lambda vr=len(self.vars): self.get_real([vr])[0]))
        for name, unit, desc in CALCULATED:
            self.register_variable(Real(name, causality=Fmi2Causality.calculatedParameter,
                                        variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated,
                                        description=f"{desc} [{unit}]", getter=lambda: self._state().mass_kg))
        self.register_variable(String("tank", causality=Fmi2Causality.local, variability=Fmi2Variability.constant,
                                      initial=Fmi2Initial.exact, description="the tank (name or file) the FMU was built for"))
        self.register_variable(String("liquid_model", causality=Fmi2Causality.local,
                                      variability=Fmi2Variability.constant, initial=Fmi2Initial.exact,
                                      description="kineto_static or slosh"))

    # --- variables ------------------------------------------------------------------------------------
    def set_real(self, vrs, values):
        """The inputs by their index (one dict look-up each), the parameters through pythonfmu's setters."""
        ins = self._in_k
        for vr, v in zip(vrs, values):
            k = ins.get(vr)
            if k is None:
                super().set_real([vr], [v])
            else:
                self._u[k] = float(v)
                self._dirty = True

    def get_real(self, vrs):
        """The outputs from the last evaluation (made again first if an input changed since), the rest through
        pythonfmu's getters."""
        outs = self._out_k
        if self._dirty and self._ready_for_outputs:
            self._evaluate(advance=False)
        vals = self._vals
        return [vals[outs[vr]] if vr in outs else super(TankmjLiquid, self).get_real([vr])[0] for vr in vrs]

    def to_xml(self, model_options=dict()) -> Element:
        """pythonfmu's model description with every Real's unit (and the UnitDefinitions) and the
        ModelStructure's InitialUnknowns (the outputs and the calculated parameter), which FMI 2.0 requires."""
        root = super().to_xml(model_options)
        units = {n: u for n, u, _ in (*PARAMETERS, *INPUTS, *OUTPUTS, *CALCULATED)}
        defs = Element("UnitDefinitions")
        for u in sorted(set(units.values())):
            e = SubElement(defs, "Unit", {"name": u})
            SubElement(e, "BaseUnit", _UNITS[u])
        kids = list(root)
        at = next(i for i, e in enumerate(kids) if e.tag in ("LogCategories", "DefaultExperiment", "ModelVariables"))
        root.insert(at, defs)
        index = {}
        for i, sv in enumerate(root.find("ModelVariables")):
            index[sv.get("name")] = i + 1
            r = sv.find("Real")
            if r is not None and sv.get("name") in units:
                r.set("unit", units[sv.get("name")])
        iu = SubElement(root.find("ModelStructure"), "InitialUnknowns")
        for i in sorted(index[n] for n, *_ in (*OUTPUTS, *CALCULATED)):  # FMI 2.0: in the order of the indices
            SubElement(iu, "Unknown", {"index": str(i)})
        return root

    # --- the liquid ----------------------------------------------------------------------------------------
    def _state(self):
        if not self._ready:
            from .runtime import FmuLiquid

            self._liquid = FmuLiquid(self._res, self._cfg, self.fill, self.density, self.damping_ratio)
            self._ready = True
        return self._liquid

    def _evaluate(self, advance: bool, step: float = 0.0):
        self._vals = self._state().evaluate(*self._u, advance, step)
        self._dirty = False

    def exit_initialization_mode(self):
        self._ready = False  # the parameters are final now: (re)build the liquid for them
        self._state()
        self._ready_for_outputs = True
        self._evaluate(advance=False)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._evaluate(advance=True, step=float(step_size))
        return True
