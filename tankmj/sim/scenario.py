"""Scenario files: what to run (vehicle, tank, fill, cargo, speed, inputs, duration, end conditions).

A scenario is a TOML file::

    name = "case4_T3"
    source = "thesis section 5.3.5 (case 4)"
    vehicle = "thesis"            # "thesis", "tri_axle_tank_semitrailer" or a vehicle TOML, relative to this file
    tire_file = ""                # optional: every axle on this .tir (shipped name or path); "" = the vehicle's
    tank = "T3"                   # T1..T5 or a design .toml, relative to this file
    fill = 0.5                    # 0..1 of the tank volume; or one fill per compartment of a tank whose
                                  # design lists bulkheads_m, rear to front: fill = [0.3, 0.8, 0.5] (a single
                                  # number for such a tank: that fill in every compartment)
    density_kg_m3 = 1384.7        # > 0 (default: the vehicle file's [cargo] density, 1384.7 for the thesis's)
    cargo = "liquid"              # "liquid" | "solid" (same mass, static cg and inertia)
    speed_kmh = 80                # initial speed, 0..150
    duration_s = 12               # run time after settling, (0, 600]
    timestep_s = 2e-3             # [1e-4, 1e-2] (default 2e-3: benchmarks/timestep.py, docs/vehicle.md "Time step")
    settle_s = 2.0                # settling on the springs before the inputs start (default 2)
    liquid_model = "kineto_static"  # or "slosh": the kineto-static liquid plus its first lateral and
                                  # longitudinal slosh modes, a pair per compartment of a tank with
                                  # bulkheads (docs/slosh.md, "In the vehicle")
    slosh_damping_ratio = 0.02    # [0, 1) the modes' damping (default: tankmj/data/slosh.toml)
    liquid_drive = "tank_accelerometer"  # the body force the kineto-static liquid follows: minus the
                                  # accelerometer at the tank origin, the table's frozen inertia (default: the
                                  # thesis's) or "rigid_body" (the vehicle's rigid-body acceleration at the tank,
                                  # the liquid body with the equivalent model's inertia; docs/slosh.md "The
                                  # kineto-static drive, in the kernel")
    hold_speed = false            # a drive torque on the tractor's tandem holds the initial speed while
                                  # the brakes are off (default false: the vehicle coasts, as the thesis's)

    [steer]                       # see tankmj.sim.inputs
    kind = "ramp_step"
    start_s = 0.0
    ramp_s = 0.5
    amplitude_deg = 0.5

    [brake]
    kind = "step"
    start_s = 4.0
    pressure_psi = 10

    [end]
    wheel_lift_off = true         # a wheel's vertical force reaching 0 ends the run (default true)
    max_roll_deg = 30             # default 30
    min_speed_kmh = 1             # default 1

``load_scenario(path, overrides)`` reads, applies ``--set KEY=VALUE``
overrides (``fill=0.7``, ``cargo=solid``, ``steer.amplitude_deg=1.0``; the
value is parsed as TOML, else taken as a bare string), validates every key
and converts the user units once into the SI fields of :class:`Scenario`
(the signals return rad and Pa). Time: the run first settles for
``settle_s``, then runs ``duration_s``; input times count from the end of
settling. A bad input raises :class:`~tankmj.errors.TankmjError` naming the
key and the allowed range.

Paths in the file are relative to the scenario file; paths given with
``--set`` are relative to the current directory (where the user typed them).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from ..errors import TankmjError, UnknownKeyError
from ..io import read_toml
from ..liquid.models import LiquidDrive, LiquidModel
from .inputs import Signal, _fmt, parse_brake, parse_steer

TANK_NAMES = ("T1", "T2", "T3", "T4", "T5")
CARGOS = ("liquid", "solid")
THESIS_VEHICLE = "thesis"

TOP_KEYS = (
    "name", "description", "source", "vehicle", "tire_file", "tank", "fill", "density_kg_m3", "cargo",
    "speed_kmh", "duration_s", "timestep_s", "settle_s", "hold_speed", "steer", "brake", "end",
    "liquid_model", "slosh_damping_ratio", "liquid_drive",
    "road", "driver", "abs", "rsc",  # closed-loop driving (tankmj.sim.roads, tankmj.sim.driving), ABS, RSC
)
LIQUID_MODELS = LiquidModel.names()
LIQUID_DRIVES = LiquidDrive.names()
TABLE_KEYS = ("steer", "brake", "end", "road", "driver")
END_KEYS = ("wheel_lift_off", "max_roll_deg", "min_speed_kmh")
PATH_KEYS = ("vehicle", "tank")

DEFAULT_DENSITY_KG_M3 = 1384.7  # thesis section 5.3.5, 1.3847 t/m3
#: the shortest run that records anything to measure: two records at the engine's 100 Hz
MIN_DURATION_S = 0.02

DEFAULTS = {
    "vehicle": THESIS_VEHICLE,
    "tire_file": "",
    "cargo": "liquid",
    "timestep_s": 2e-3,  # every peak of benchmarks/timestep.py within 0.4 % of 0.5 ms (docs/vehicle.md "Time step")
    "settle_s": 2.0,
    "hold_speed": False,
    "liquid_model": "kineto_static",
    "liquid_drive": "tank_accelerometer",  # docs/slosh.md "The kineto-static drive, in the kernel"
}
END_DEFAULTS = {"wheel_lift_off": True, "max_roll_deg": 30.0, "min_speed_kmh": 1.0}


@dataclass(frozen=True)
class EndConditions:
    """What ends a run before ``duration_s``.

    ``wheel_lift_off``: a wheel's vertical force reaching 0 ends the run;
    ``max_roll_deg``: a sprung mass's roll angle beyond it ends the run;
    ``min_speed_kmh``: the forward speed falling below it ends the run (only
    when the run starts above it, see :attr:`Scenario.min_speed_end_m_s`).
    """

    wheel_lift_off: bool = True
    max_roll_deg: float = 30.0
    min_speed_kmh: float = 1.0

    @property
    def max_roll_rad(self) -> float:
        return math.radians(self.max_roll_deg)

    @property
    def min_speed_m_s(self) -> float:
        return self.min_speed_kmh / 3.6


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; SI fields besides the user-unit ones named with their unit.

    ``vehicle`` is ``"thesis"`` or the absolute path of a vehicle TOML;
    ``tank`` is ``"T1".."T5"`` or the absolute path of a design TOML;
    ``steer(t)`` gives the front-wheel angle in rad and ``brake(t)`` the
    treadle pressure in Pa, ``t`` in s since the end of settling.
    """

    name: str
    vehicle: str
    tank: str
    fill: float
    density_kg_m3: float
    cargo: str
    speed_kmh: float
    duration_s: float
    timestep_s: float
    settle_s: float
    steer: Signal
    brake: Signal
    end: EndConditions
    description: str = ""
    source: str = ""
    hold_speed: bool = False
    tire_file: str = ""
    liquid_model: LiquidModel = LiquidModel.KINETO_STATIC
    fills: tuple | None = None  # one fill per compartment (then ``fill`` is the whole tank's volume fraction)
    slosh_damping_ratio: float | None = None  # None: tankmj/data/slosh.toml's
    liquid_drive: LiquidDrive = LiquidDrive.TANK_ACCELEROMETER
    # closed-loop driving: the road (tankmj.sim.roads.Road; None: the flat, endless plane) and the driver
    # (tankmj.sim.driving.DriverSpec; None: the open-loop steer alone)
    road: object = None
    driver: object = None
    abs: bool = False  # the vehicle file's ABS on (tankmj.sim.kernel.control.antilock)
    rsc: object = None  # roll stability control (tankmj.sim.driving.RscSpec; None: none)
    path: Path | None = None
    overrides: tuple[str, ...] = ()
    resolved: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def speed_m_s(self) -> float:
        return self.speed_kmh / 3.6

    @property
    def total_s(self) -> float:
        """Simulated time: settling plus the run."""
        return self.settle_s + self.duration_s

    @property
    def liquid(self) -> bool:
        return self.cargo == "liquid"

    @property
    def slosh(self) -> bool:
        """The dynamic liquid: liquid cargo with ``liquid_model = "slosh"``."""
        return self.liquid and self.liquid_model == LiquidModel.SLOSH

    @property
    def vehicle_path(self) -> Path | None:
        """The vehicle TOML, or None for the packaged thesis vehicle."""
        from ..vehicle.params import SHIPPED_VEHICLES

        return None if self.vehicle in SHIPPED_VEHICLES else Path(self.vehicle)

    @property
    def tank_path(self) -> Path | None:
        """The tank design TOML, or None for a named configuration T1..T5."""
        return None if self.tank in TANK_NAMES else Path(self.tank)

    @property
    def min_speed_end_m_s(self) -> float | None:
        """The speed below which the run ends, or None when the run starts at or below it."""
        v = self.end.min_speed_m_s
        return v if self.speed_m_s > v else None

    def as_dict(self) -> dict:
        """The resolved scenario (defaults filled, overrides applied, absolute paths, user units):
        a plain dict for logging as metadata; ``scenario_from_dict(s.as_dict())`` gives ``s`` back."""
        return copy.deepcopy(self.resolved)

    def load_vehicle(self):
        from ..vehicle.params import load_vehicle

        p = load_vehicle(self.vehicle if self.vehicle_path is None else self.vehicle_path)
        return p.with_tire(self.tire_file) if self.tire_file else p

    def load_tank(self):
        from ..tank.configs import resolve

        return resolve(self.tank)


# --- parsing -------------------------------------------------------------------------------


def _parse_value(text: str):
    """A ``--set`` value: TOML if it parses (numbers, booleans, arrays, inline tables), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def apply_overrides(data: dict, overrides: Iterable[str], cwd: Path | None = None) -> dict:
    """``data`` with each ``KEY=VALUE`` (``KEY`` may be dotted: ``steer.amplitude_deg``) applied in order;
    ``VALUE`` is TOML text (:func:`_parse_value`)."""
    items = []
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise TankmjError("--set", f"expected KEY=VALUE, got {item!r}")
        key, text = item.split("=", 1)
        items.append((key.strip(), _parse_value(text), item))
    return _set_values(data, items, cwd)


def set_values(data: dict, values, cwd: Path | None = None) -> dict:
    """``data`` with each ``(KEY, value)`` of ``values`` (pairs or a mapping) applied in order: the keys of
    ``--set`` (``KEY`` may be dotted), the values as Python objects (numbers, strings, booleans, lists,
    dicts), with the same meaning as :func:`apply_overrides`'s parsed TOML values (a dict replaces that
    table; a path of ``vehicle`` / ``tank`` is relative to ``cwd``)."""
    pairs = values.items() if isinstance(values, dict) else values
    items = []
    for kv in pairs:
        if not (isinstance(kv, tuple) and len(kv) == 2 and isinstance(kv[0], str)):
            raise TankmjError("set", f"expected (KEY, value) pairs with string keys, got {kv!r}")
        items.append((kv[0].strip(), kv[1], f"{kv[0]}={kv[1]!r}"))
    return _set_values(data, items, cwd)


def _set_values(data: dict, items, cwd: Path | None) -> dict:
    data = copy.deepcopy(data)
    cwd = Path.cwd() if cwd is None else Path(cwd)
    for key, value, item in items:
        parts = key.split(".")
        if not key or any(not p for p in parts):
            raise TankmjError("--set", f"expected KEY=VALUE with a key, got {item!r}")
        if parts[0] not in TOP_KEYS:
            raise UnknownKeyError(parts[0], f"; allowed: {', '.join(TOP_KEYS)}")
        value = copy.deepcopy(value)
        if parts[0] in PATH_KEYS and len(parts) == 1 and isinstance(value, (str, Path)) and _is_path(parts[0], str(value)):
            value = str((cwd / value).resolve())
        node = data
        for i, p in enumerate(parts[:-1]):
            sub = node.get(p)
            if sub is None:
                if i == 0 and p not in TABLE_KEYS:
                    raise TankmjError(p, f"is not a table; cannot set {key}")
                sub = node[p] = {}
            if not isinstance(sub, dict):
                raise TankmjError(".".join(parts[: i + 1]), f"is not a table; cannot set {key}")
            node = sub
        node[parts[-1]] = value
    return data


def _is_path(key: str, value: str) -> bool:
    """A file name (to resolve against the current directory), not a name like "thesis" or "T3"."""
    from ..tank.meshtank import MESH_SUFFIXES

    return value.lower().endswith((".toml", *MESH_SUFFIXES))


def _num(d: dict, key: str, lo: float, hi: float, *, lo_open=False, where="") -> float:
    f = f"{where}{key}"
    if key not in d:
        raise TankmjError(f, "is required")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TankmjError(f, f"must be a number, got {v!r}")
    v = float(v)
    if hi == math.inf:
        if not (v > lo if lo_open else v >= lo) or not math.isfinite(v):
            raise TankmjError(f, f"must be {'>' if lo_open else '>='} {_fmt(lo)}, got {_fmt(v)}")
        return v
    if not ((lo < v if lo_open else lo <= v) and v <= hi):
        raise TankmjError(f, f"must be in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}], got {_fmt(v)}")
    return v


def _str(d: dict, key: str, default=None) -> str:
    v = d.get(key, default)
    if v is None:
        raise TankmjError(key, "is required")
    if not isinstance(v, str):
        raise TankmjError(key, f"must be a string, got {v!r}")
    return v


def _resolve_file(key: str, value: str, base: Path, allowed: str, suffix: str | tuple = ".toml") -> str:
    if not value.lower().endswith(suffix):
        raise TankmjError(key, f"must be {allowed}, got {value!r}")
    p = Path(value)
    p = (p if p.is_absolute() else base / p).resolve()
    if not p.is_file():
        raise TankmjError(key, f"file {p} does not exist (must be {allowed})")
    return str(p)


def _vehicle_density(vehicle: str) -> float:
    """The ``[cargo] density_kg_m3`` of a vehicle file (shipped name or path), else the thesis's."""
    from ..vehicle.params import SHIPPED_VEHICLES, load_vehicle

    p = load_vehicle(vehicle if vehicle in SHIPPED_VEHICLES else Path(vehicle))
    return float(p.get("cargo", {}).get("density_kg_m3", DEFAULT_DENSITY_KG_M3))


def scenario_from_dict(data: dict, base_dir: str | Path | None = None, name: str = "scenario",
                       path: Path | None = None, overrides: tuple[str, ...] = ()) -> Scenario:
    """A :class:`Scenario` from a parsed scenario table; relative paths are taken from ``base_dir``."""
    if not isinstance(data, dict):
        raise TankmjError("scenario", "must be a table")
    base = Path.cwd() if base_dir is None else Path(base_dir)
    for k in data:
        if k not in TOP_KEYS:
            raise UnknownKeyError(k, f"; allowed: {', '.join(TOP_KEYS)}")
    d = {**DEFAULTS, **data}

    res: dict = {}
    res["name"] = _str(d, "name", name)
    res["description"] = _str(d, "description", "")
    res["source"] = _str(d, "source", "")

    veh = _str(d, "vehicle")
    from ..vehicle.params import SHIPPED_VEHICLES

    allowed_v = f"one of {', '.join(SHIPPED_VEHICLES)} (shipped) or a vehicle parameter .toml file"
    res["vehicle"] = veh if veh in SHIPPED_VEHICLES else _resolve_file("vehicle", veh, base, allowed_v)

    tire = _str(d, "tire_file")
    from ..vehicle.tire import SHIPPED_TIRES

    res["tire_file"] = tire if tire in ("", *SHIPPED_TIRES) else _resolve_file(
        "tire_file", tire, base, f"a .tir file or one shipped with tankmj ({', '.join(SHIPPED_TIRES)})", suffix=".tir")

    tank = _str(d, "tank")
    from ..tank.meshtank import MESH_SUFFIXES

    allowed_t = f"one of {', '.join(TANK_NAMES)}, a tank design .toml file or a mesh ({' '.join(MESH_SUFFIXES)})"
    res["tank"] = tank.strip().upper() if tank.strip().upper() in TANK_NAMES else _resolve_file(
        "tank", tank, base, allowed_t, suffix=(".toml", *MESH_SUFFIXES))

    fills = None
    if isinstance(d.get("fill"), list):  # one fill per compartment
        fills = tuple(_num({"fill": v}, "fill", 0.0, 1.0) for v in d["fill"])
        from ..liquid.compartments import check_fills
        from ..tank.configs import resolve

        tk = resolve(res["tank"])
        fills = check_fills(tk, fills)
        vols = [tk.compartment(a, b).volume for a, b in tk.compartment_ranges]
        res["fill"] = list(fills)
        whole = float(sum(f * v for f, v in zip(fills, vols)) / tk.volume)
    else:
        res["fill"] = whole = _num(d, "fill", 0.0, 1.0)  # (a bulkheaded design: that fill in every compartment)
    if "density_kg_m3" not in d:  # the vehicle file's [cargo] density (section 5.3.5's for the thesis vehicle)
        d["density_kg_m3"] = _vehicle_density(res["vehicle"])
    res["density_kg_m3"] = _num(d, "density_kg_m3", 0.0, math.inf, lo_open=True)
    cargo = _str(d, "cargo")
    if cargo not in CARGOS:
        raise TankmjError("cargo", f"must be one of {', '.join(CARGOS)}, got {cargo!r}")
    res["cargo"] = cargo
    res["speed_kmh"] = _num(d, "speed_kmh", 0.0, 150.0)
    res["duration_s"] = _num(d, "duration_s", MIN_DURATION_S, 600.0)
    res["timestep_s"] = _num(d, "timestep_s", 1e-4, 1e-2)
    res["settle_s"] = _num(d, "settle_s", 0.0, 60.0)
    if not isinstance(d["hold_speed"], bool):
        raise TankmjError("hold_speed", f"must be true or false, got {d['hold_speed']!r}")
    res["hold_speed"] = d["hold_speed"]

    lm = _str(d, "liquid_model")
    if lm not in LIQUID_MODELS:
        raise TankmjError("liquid_model", f"must be one of {', '.join(LIQUID_MODELS)}, got {lm!r}")
    res["liquid_model"] = lm
    ld = _str(d, "liquid_drive")
    if ld not in LIQUID_DRIVES:
        raise TankmjError("liquid_drive", f"must be one of {', '.join(LIQUID_DRIVES)}, got {ld!r}")
    res["liquid_drive"] = ld
    if "slosh_damping_ratio" in d:
        res["slosh_damping_ratio"] = _num(d, "slosh_damping_ratio", 0.0, 0.999)

    steer, res["steer"] = parse_steer(d.get("steer", {"kind": "none"}), "steer")
    brake, res["brake"] = parse_brake(d.get("brake", {"kind": "none"}), "brake")

    end_in = d.get("end", {})
    if not isinstance(end_in, dict):
        raise TankmjError("end", f"must be a table, got {end_in!r}")
    for k in end_in:
        if k not in END_KEYS:
            raise UnknownKeyError(f"end.{k}", f"; allowed: {', '.join(END_KEYS)}")
    end_d = {**END_DEFAULTS, **end_in}
    if not isinstance(end_d["wheel_lift_off"], bool):
        raise TankmjError("end.wheel_lift_off", f"must be true or false, got {end_d['wheel_lift_off']!r}")
    end = EndConditions(
        wheel_lift_off=end_d["wheel_lift_off"],
        max_roll_deg=_num(end_d, "max_roll_deg", 0.0, 90.0, lo_open=True, where="end."),
        min_speed_kmh=_num(end_d, "min_speed_kmh", 0.0, 150.0, where="end."),
    )
    res["end"] = {"wheel_lift_off": end.wheel_lift_off, "max_roll_deg": end.max_roll_deg,
                  "min_speed_kmh": end.min_speed_kmh}

    # --- closed-loop driving: the road and the driver (a driver needs a road) ---
    road = driver = None
    if "road" in d:
        from .roads import check_start, road_from_dict

        road = road_from_dict(d["road"], base)
        check_start(road, res["speed_kmh"] / 3.6, res["settle_s"])
        res["road"] = road.as_dict()
    if "driver" in d:
        from .driving import driver_dict, driver_from_dict

        if road is None:
            raise TankmjError("driver", "needs a road to follow ([road])")
        driver = driver_from_dict(d["driver"])
        res["driver"] = driver_dict(driver)
    abs_on = d.get("abs", False)
    if not isinstance(abs_on, bool):
        raise TankmjError("abs", f"must be true or false, got {abs_on!r}")
    if abs_on:
        res["abs"] = True
    from .driving import rsc_dict, rsc_from_value

    rsc = rsc_from_value(d.get("rsc", False))
    if rsc is not None:
        res["rsc"] = rsc_dict(rsc)

    return Scenario(
        road=road, driver=driver, abs=abs_on, rsc=rsc,
        name=res["name"], vehicle=res["vehicle"], tank=res["tank"], fill=whole, fills=fills,
        density_kg_m3=res["density_kg_m3"], cargo=res["cargo"], speed_kmh=res["speed_kmh"],
        duration_s=res["duration_s"], timestep_s=res["timestep_s"], settle_s=res["settle_s"],
        steer=steer, brake=brake, end=end, description=res["description"], source=res["source"],
        path=path, overrides=tuple(overrides), resolved=res, hold_speed=res["hold_speed"], tire_file=res["tire_file"],
        liquid_model=LiquidModel.parse(res["liquid_model"]), slosh_damping_ratio=res.get("slosh_damping_ratio"),
        liquid_drive=LiquidDrive.parse(res["liquid_drive"]),
    )


def load_scenario(path: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    """Read a scenario TOML, apply ``KEY=VALUE`` overrides, validate and convert to SI. The scenario is
    named for what it runs: the file's name with the overrides (:func:`tankmj.sim.naming.run_name`)."""
    from .naming import run_name

    path = Path(path)
    raw = read_toml(path, "scenario")
    overrides = tuple(overrides)
    data = apply_overrides(raw, overrides)
    if overrides:
        data["name"] = run_name(str(raw.get("name") or path.stem), raw, overrides)
    return scenario_from_dict(data, base_dir=path.resolve().parent, name=path.stem,
                              path=path.resolve(), overrides=overrides)
