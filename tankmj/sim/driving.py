"""The ``[driver]`` table of a scenario: a path-following driver on the scenario's road and its target speed.

::

    [driver]
    path_offset_m = 0.0            # the path: this lateral offset from the road's reference line (+ left) ...
    path = [[0.0, 0.0], [50.0, 3.5]]  # ... or a table of [station_m, offset_m] (linear between, ends held)
    speed_kmh = [[0.0, 60.0]]      # optional: a target speed by station ([station_m, km/h]); the speed hold
                                   # then drives to it (default: the scenario's speed_kmh, held when hold_speed)
    coast_from_m = 100.0           # optional: from this station on no drive torque (the throttle released)
    preview_s = 1.0                # any of tankmj/data/driver.toml's parameters (their sources are there)

The law and its parameters: :mod:`tankmj.sim.kernel.control.driver`; the speed controller:
:mod:`tankmj.sim.kernel.control.speed`. :func:`driver_from_dict` validates a table into a
:class:`DriverSpec`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources

from ..errors import TankmjError, UnknownKeyError, check_keys

PARAM_KEYS = ("preview_s", "preview_min_m", "integral_s", "delay_s", "lag_s", "max_steer_deg", "max_rate_deg_s")
DRIVER_KEYS = ("path_offset_m", "path", "speed_kmh", "coast_from_m", *PARAM_KEYS)
#: the allowed range of each parameter
_RANGES = {"preview_s": (0.0, 10.0), "preview_min_m": (0.5, 200.0), "integral_s": (0.05, 1e4), "delay_s": (0.0, 0.6),
           "lag_s": (1e-3, 2.0), "max_steer_deg": (0.5, 60.0), "max_rate_deg_s": (0.5, 500.0)}


def default_parameters() -> dict:
    """The driver's parameters from tankmj/data/driver.toml."""
    d = tomllib.loads(resources.files("tankmj.data").joinpath("driver.toml").read_text())
    return {k: float(d[k]) for k in PARAM_KEYS}


@dataclass(frozen=True)
class DriverSpec:
    """A validated driver: its path (stations, offsets), target speed table (stations, m/s; empty: the
    scenario's speed), the coasting station (inf: never) and its parameters (SI in ``params``: s, m, rad,
    rad/s)."""

    path_s: tuple = (0.0,)
    path_l: tuple = (0.0,)
    speed_s: tuple = ()
    speed_m_s: tuple = ()
    coast_from_m: float = math.inf
    params: dict = field(default_factory=dict)

    @property
    def steer_limit_rad(self) -> float:
        return math.radians(self.params["max_steer_deg"])

    @property
    def rate_limit_rad_s(self) -> float:
        return math.radians(self.params["max_rate_deg_s"])


def _pairs(v, key: str, lo: float, hi: float) -> list:
    if (not isinstance(v, list) or not v or not all(isinstance(e, list) and len(e) == 2 for e in v)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for e in v for x in e)):
        raise TankmjError(key, f"must be a list of [station_m, value] pairs, got {v!r}")
    out = [(float(a), float(b)) for a, b in v]
    for (a0, _), (a1, _) in zip(out, out[1:]):
        if a1 <= a0:
            raise TankmjError(key, f"stations must increase, got {a0:g} then {a1:g}")
    for _, b in out:
        if not lo <= b <= hi:
            raise TankmjError(key, f"values must be in [{lo:g}, {hi:g}], got {b:g}")
    return out


def driver_from_dict(d: dict, where: str = "driver") -> DriverSpec:
    if not isinstance(d, dict):
        raise TankmjError(where, f"must be a table, got {d!r}")
    check_keys(d, DRIVER_KEYS, where)
    if "path" in d and "path_offset_m" in d:
        raise TankmjError(f"{where}.path", "give path or path_offset_m, not both")
    if "path" in d:
        path = _pairs(d["path"], f"{where}.path", -100.0, 100.0)
    else:
        off = d.get("path_offset_m", 0.0)
        if isinstance(off, bool) or not isinstance(off, (int, float)) or not -100.0 <= off <= 100.0:
            raise TankmjError(f"{where}.path_offset_m", f"must be a number in [-100, 100] m, got {off!r}")
        path = [(0.0, float(off))]
    speed = _pairs(d["speed_kmh"], f"{where}.speed_kmh", 0.0, 150.0) if "speed_kmh" in d else []
    coast = d.get("coast_from_m", math.inf)
    if isinstance(coast, bool) or not isinstance(coast, (int, float)) or math.isnan(coast):
        raise TankmjError(f"{where}.coast_from_m", f"must be a station in m, got {coast!r}")
    params = default_parameters()
    for k in PARAM_KEYS:
        if k in d:
            v, (lo, hi) = d[k], _RANGES[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise TankmjError(f"{where}.{k}", f"must be a number in [{lo:g}, {hi:g}], got {v!r}")
            params[k] = float(v)
    return DriverSpec(path_s=tuple(a for a, _ in path), path_l=tuple(b for _, b in path),
                      speed_s=tuple(a for a, _ in speed), speed_m_s=tuple(b / 3.6 for _, b in speed),
                      coast_from_m=float(coast), params=params)


def driver_dict(spec: DriverSpec) -> dict:
    """The resolved ``[driver]`` table (user units), for the scenario's metadata."""
    d = {"path": [[a, b] for a, b in zip(spec.path_s, spec.path_l)], **spec.params}
    if spec.speed_s:
        d["speed_kmh"] = [[a, b * 3.6] for a, b in zip(spec.speed_s, spec.speed_m_s)]
    if math.isfinite(spec.coast_from_m):
        d["coast_from_m"] = spec.coast_from_m
    return d


# --- roll stability control: the scenario's ``rsc`` (true: tankmj/data/rsc.toml; a table overrides it) ---
RSC_KEYS = ("period_s", "tau_filter_s", "ay_on_g", "ay_off_g", "ay_full_g", "p_max_kPa", "tau_apply_s",
            "tau_release_s", "units")
_RSC_RANGES = {"period_s": (1e-3, 0.1), "tau_filter_s": (1e-3, 2.0), "ay_on_g": (0.01, 2.0), "ay_off_g": (0.0, 2.0),
               "ay_full_g": (0.01, 3.0), "p_max_kPa": (0.0, 900.0), "tau_apply_s": (1e-3, 5.0),
               "tau_release_s": (1e-3, 5.0)}
RSC_UNITS = ("tractor", "trailer")


@dataclass(frozen=True)
class RscSpec:
    """A validated roll stability control (:mod:`tankmj.sim.kernel.control.rsc`): its parameters in the data
    file's units (``params``: s, g, kPa) and the units whose axles it brakes."""

    params: dict = field(default_factory=dict)
    units: tuple = ("trailer",)


def rsc_default_parameters() -> dict:
    """The RSC's parameters from tankmj/data/rsc.toml (``units`` a tuple)."""
    d = tomllib.loads(resources.files("tankmj.data").joinpath("rsc.toml").read_text())
    out = {k: float(d[k]) for k in RSC_KEYS if k != "units"}
    out["units"] = tuple(d["units"])
    return out


def rsc_from_value(v, where: str = "rsc") -> RscSpec | None:
    """``rsc = false`` (None), ``true`` (the data file's parameters) or a table of overrides."""
    if v is False:
        return None
    if not (v is True or isinstance(v, dict)):
        raise TankmjError(where, f"must be true, false or a table of {', '.join(RSC_KEYS)}, got {v!r}")
    prm = rsc_default_parameters()
    for k, x in (v.items() if isinstance(v, dict) else ()):
        if k not in RSC_KEYS:
            raise UnknownKeyError(f"{where}.{k}", f"; allowed: {', '.join(RSC_KEYS)}")
        if k == "units":
            if (not isinstance(x, list) or not x or not all(e in RSC_UNITS for e in x)) or len(set(x)) != len(x):
                raise TankmjError(f"{where}.units", f"must be a list of distinct units of {RSC_UNITS}, got {x!r}")
            prm["units"] = tuple(x)
            continue
        lo, hi = _RSC_RANGES[k]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not lo <= x <= hi:
            raise TankmjError(f"{where}.{k}", f"must be a number in [{lo:g}, {hi:g}], got {x!r}")
        prm[k] = float(x)
    if not prm["ay_off_g"] < prm["ay_on_g"] < prm["ay_full_g"]:
        raise TankmjError(f"{where}.ay_on_g", f"must lie between ay_off_g and ay_full_g, got {prm['ay_off_g']:g} < "
                                               f"{prm['ay_on_g']:g} < {prm['ay_full_g']:g} not holding")
    units = prm.pop("units")
    return RscSpec(params=prm, units=units)


def rsc_dict(spec: RscSpec) -> dict:
    """The resolved ``rsc`` table, for the scenario's metadata."""
    return {**spec.params, "units": list(spec.units)}
