"""A scenario built for a run: its vehicle (with the cargo, the dynamic liquid's modes when it has them),
its liquid table, its tank and the open-loop inputs of every step, made once (:func:`build`) and read by
the runner, the metrics and the log (:class:`Built`).

The liquid tables and the slosh modes are kept per process (a sweep's runs reuse them) and the tables in
the user's table cache (:mod:`tankmj.liquid.cache`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np
from scipy.signal import lfilter

from ..liquid import solver_for
from ..liquid.cache import get_table
from ..liquid.compartments import compartment_fills as _spread
from ..liquid.models import LiquidDrive, LiquidModel
from ..liquid.slosh import compartment_slosh, vehicle_slosh
from ..liquid.slosh_equivalent import LiquidBody, liquid_body
from ..liquid.table import LiquidTable
from ..vehicle.model import Vehicle
from .scenario import Scenario

_TABLES: dict = {}  # liquid tables of this process, by (tank, its file's mtime, density, fill, fills)
_MODES: dict = {}  # the dynamic liquid's mode parameters of this process, by the same key
_BODIES: dict = {}  # the liquid bodies (the equivalent model at rest) of this process, by the same key
_KEPT_MAX = 32  # the most of each kept per process (the oldest goes first)


def _memo(store: dict, key, make):
    """``store[key]``, made by ``make()`` the first time (at most :data:`_KEPT_MAX` kept)."""
    v = store.get(key)
    if v is None:
        v = make()
        if len(store) >= _KEPT_MAX:
            store.pop(next(iter(store)))
        store[key] = v
    return v


@dataclass(frozen=True)
class Schedule:
    """A run's open-loop inputs, one value per input step (``duration_s / timestep_s``): ``steer`` the
    road-wheel angle command (rad), ``chamber`` the brake chamber pressure (Pa: the treadle pressure after
    the transport lag through the first-order rise, exact for a sampled input, thesis 4.2.5), ``brake`` the
    chamber pressure above the push-out pressure (Pa: what the brake torque follows)."""

    steer: np.ndarray
    chamber: np.ndarray
    brake: np.ndarray

    @property
    def n(self) -> int:
        return len(self.steer)


@dataclass(frozen=True)
class Built:
    """A scenario ready to run: ``vehicle`` built and reset at the scenario's speed, ``table`` its liquid
    table (the cargo's mass, static cg and inertia also for solid cargo), ``tank``, ``schedule`` the
    open-loop inputs, ``static9`` the table at rest (cg, inertia), ``liquid_model`` what the vehicle
    carries (:class:`~tankmj.liquid.models.LiquidModel`; ``KINETO_STATIC`` for solid cargo too, whose
    ``liquid`` is False), ``body`` the liquid body it carries (a
    :class:`~tankmj.liquid.slosh_equivalent.LiquidBody`; None: the table's frozen inertia, or solid cargo)."""

    scn: Scenario
    vehicle: Vehicle
    table: LiquidTable
    tank: object
    schedule: Schedule
    static9: np.ndarray
    liquid_model: LiquidModel
    body: LiquidBody | None = None

    @property
    def liquid(self) -> bool:
        return self.scn.liquid

    @property
    def modes(self):
        """The dynamic liquid's modes (a :class:`tankmj.liquid.slosh.VehicleSlosh`), or None."""
        return self.vehicle.slosh


def compartment_fills(scn: Scenario, tank) -> tuple | None:
    """One fill per compartment of the scenario's tank (its list, or its single fill in every compartment
    of a design with bulkheads), or None for a tank of one compartment
    (:func:`tankmj.liquid.compartments.compartment_fills`)."""
    return _spread(tank, list(scn.fills) if scn.fills is not None else scn.fill)


def mode_records(scn: Scenario, tank=None) -> int:
    """The kernel's slosh mode records a scenario's vehicle has: a pair (x, y) per compartment with the
    dynamic liquid, else the one pair every vehicle carries (unused)."""
    if not scn.slosh:
        return 2
    tank = tank or scn.load_tank()
    return 2 * (len(tank.bulkheads) + 1)


def slosh_damping_ratio(scn: Scenario) -> float:
    """The scenario's ``slosh_damping_ratio``, else the default of ``tankmj/data/slosh.toml``."""
    if scn.slosh_damping_ratio is not None:
        return float(scn.slosh_damping_ratio)
    return float(tomllib.loads(resources.files("tankmj.data").joinpath("slosh.toml").read_text())["damping_ratio"])


def _key(scn: Scenario):
    return (str(scn.tank), _mtime(scn.tank_path), float(scn.density_kg_m3), float(scn.fill), scn.fills)


def liquid_table(scn: Scenario, tank=None, progress=None) -> LiquidTable:
    """The liquid table for a scenario's tank, density and fill (kept per process; from the user's
    table cache, :mod:`tankmj.liquid.cache`, or built and stored there)."""
    def make():
        t = tank or scn.load_tank()
        fills = compartment_fills(scn, t)
        what = f"{scn.fill:.0%} fill" if fills is None else f"compartment fills {list(fills)}"
        say = (lambda: progress(f"building the liquid table for {t.name} at {what}")) if progress else None
        # the tank's solver (sections, mesh; or the compartments' combined one, tankmj.liquid.compartments)
        return get_table(solver_for(t, scn.density_kg_m3, fills), scn.fill, on_build=say)

    return _memo(_TABLES, _key(scn), make)


def slosh_modes(scn: Scenario, table: LiquidTable, tank=None):
    """The first longitudinal and lateral slosh modes for a scenario's tank, density and fill, a pair per
    compartment of a tank with bulkheads (:func:`tankmj.liquid.slosh.vehicle_slosh`, ~1.5 s, or
    :func:`~tankmj.liquid.slosh.compartment_slosh`: kept per process, like the tables)."""
    def make():
        t = tank or scn.load_tank()
        fills = compartment_fills(scn, t)
        return (vehicle_slosh(t, scn.fill, table, scn.density_kg_m3) if fills is None
                else compartment_slosh(t, fills, table, scn.density_kg_m3))

    return _memo(_MODES, _key(scn), make)


def uses_body(scn: Scenario) -> bool:
    """Whether a scenario's vehicle carries the equivalent model's liquid body: liquid cargo, but not the
    thesis's kineto-static model (``liquid_drive = "tank_accelerometer"``, the table's frozen inertia)."""
    return scn.liquid and (scn.slosh or scn.liquid_drive == LiquidDrive.RIGID_BODY)


def body_of(scn: Scenario, table: LiquidTable, tank=None) -> LiquidBody:
    """The liquid body of a scenario's tank, density and fill(s) (:func:`tankmj.liquid.slosh_equivalent.liquid_body`,
    ~0.3 s; kept per process, like the tables)."""
    def make():
        t = tank or scn.load_tank()
        return liquid_body(t, table, compartment_fills(scn, t), scn.density_kg_m3)

    return _memo(_BODIES, _key(scn), make)


def schedule(scn: Scenario, p) -> Schedule:
    """The open-loop inputs over the whole run (``p``: the vehicle parameters, for the brake system)."""
    br = p["brakes"]
    dt = scn.timestep_s
    n = int(round(scn.duration_s / dt))
    t = np.arange(n) * dt
    treadle = np.asarray(scn.brake(t - br["lag_s"]), float)
    e = math.exp(-dt / br["rise_time_s"])
    chamber = lfilter([1.0 - e], [1.0, -e], treadle)
    return Schedule(steer=np.asarray(scn.steer(t), float), chamber=chamber,
                    brake=np.maximum(chamber - br["pushout_pressure_Pa"], 0.0))


def build(scn: Scenario, progress=None, params=None) -> Built:
    """The run of a scenario, built (see :class:`Built`). ``params``: the scenario's ``load_vehicle()``
    when the caller has it (a batch's runs share one, read-only)."""
    params = scn.load_vehicle() if params is None else params
    tank = scn.load_tank()
    table = liquid_table(scn, tank, progress)
    static9 = table.lookup(0.0, 0.0, -1.0)
    veh = Vehicle(params, liquid=table if scn.liquid else None, timestep_s=scn.timestep_s)
    veh.set_cargo(table.mass_kg, table.static_cg_m, static9[3:9])
    body = body_of(scn, table, tank) if uses_body(scn) else None
    if scn.liquid:
        veh.set_liquid_body(body, scn.liquid_drive, body is not None)
    if scn.slosh:  # the modes' frequencies consistent with the 3D liquid's statics (LiquidBody.kernel_modes)
        veh.set_slosh(body.kernel_modes(slosh_modes(scn, table, tank)), slosh_damping_ratio(scn))
    veh.reset(scn.speed_m_s)
    return Built(scn=scn, vehicle=veh, table=table, tank=tank, schedule=schedule(scn, veh.p), static9=static9,
                 liquid_model=veh.liquid_model, body=body)


def _mtime(path):
    try:
        return path.stat().st_mtime_ns if path is not None else None
    except OSError:
        return None
