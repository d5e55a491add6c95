"""Named tank configurations T1..T5 (thesis Table 3.1) and TOML design files.

Table 3.1 (package data ``table_3_1_configurations.csv``, copied unchanged
from the thesis reference) prints R1..R5, H and L of each configuration but
not Zc3, the height of the end arc's centre. We take Zc3 so that the tank's
volume equals the reference volume: by default the volume of T3, the
conventional 2.04 m x 14.63 m cylinder (pi 1.02^2 14.63 = 47.818 m^3), because
chapter 3 compares the five tanks "while the volumes are identical", at equal
fill, against T3. (The DOT 406 figure of 47.674 m^3 quoted in section 2.2.1
belongs to a modified-oval section of 3.2586 m^2 that no 2.04 m high circle
has; it is the optimiser's constraint, not the volume of T3.)

Where no feasible Zc3 reaches the reference volume (with circular sections
T1 and T4 stay above it for every feasible Zc3, T2 and T3 have a flat end
and no Zc3 at all), the closest feasible design is taken and the mismatch
is recorded in ``Tank.meta['volume_mismatch_percent']``: the thesis's Table
3.1 is not exactly consistent with its equal-volume statement, and we say so
rather than bend the printed radii.

T5 uses Kang's optimal roll-plane section, which the thesis does not print:
tankmj derives it by its roll-plane optimisation (``tankmj optimize roll``)
and ships the result as package data (``t5_roll_section.toml``).
"""

from __future__ import annotations

import copy
import csv
import math
import tomllib
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import TankmjError, check_keys
from .arcs import EightArc
from .section import ConvexSection, circular, modified_oval, rectangular
from .tank3d import Tank

CONFIG_NAMES = ("T1", "T2", "T3", "T4", "T5")


@lru_cache(maxsize=1)
def table_3_1() -> dict[str, dict]:
    """Rows of Table 3.1 keyed by configuration name (values as printed; 'inf' -> math.inf)."""
    text = resources.files("tankmj.data").joinpath("table_3_1_configurations.csv").read_text()
    out = {}
    for row in csv.DictReader(text.splitlines()):
        rec = {k: (float(v) if k.endswith("_m") else v) for k, v in row.items()}
        out[row["config"]] = rec
    return out


def reference_volume_m3() -> float:
    """Volume of T3, the conventional cylinder of Table 3.1 (the equal-volume reference)."""
    r = table_3_1()["T3"]
    return math.pi * (r["H_m"] / 2) ** 2 * r["L_m"]


def _tank_from_radii(name, H, L, R, roll: ConvexSection, v_ref, scaling="similar"):
    """Build a tank from radii; choose Zc3 to hit ``v_ref`` (or come closest)."""
    if not np.isfinite(R[2]):
        sec = EightArc.from_radii(H, L, *R, None, name=name)
        tank = Tank(sec.section, roll, scaling=scaling, name=name)
        zc3 = None
    else:
        def vol(z):
            try:
                s = EightArc.from_radii(H, L, *R, z, name=name)
            except TankmjError:
                return None
            return Tank(s.section, roll, scaling=scaling).volume

        zs = np.linspace(0.0, H, 103)[1:-1]
        vs = np.array([np.nan if (v := vol(z)) is None else v for z in zs])
        ok = np.isfinite(vs)
        if not ok.any():
            raise TankmjError(name, f"no height Zc3 in (0, H) gives a feasible section for radii {R}")
        d = vs - v_ref
        zc3 = None
        for i in range(len(zs) - 1):  # a bracket of the target inside the feasible set
            if ok[i] and ok[i + 1] and d[i] * d[i + 1] <= 0:
                a, b = zs[i], zs[i + 1]
                for _ in range(60):
                    m = 0.5 * (a + b)
                    if (vol(m) - v_ref) * d[i] > 0:
                        a = m
                    else:
                        b = m
                zc3 = 0.5 * (a + b)
                break
        if zc3 is None:  # closest feasible: golden-section search around the best sample
            i = int(np.nanargmin(np.where(ok, np.abs(d), np.nan)))
            a, b = zs[max(i - 1, 0)], zs[min(i + 1, len(zs) - 1)]

            def f(z):
                v = vol(z)
                return np.inf if v is None else abs(v - v_ref)

            g = (math.sqrt(5) - 1) / 2
            c, e = b - g * (b - a), a + g * (b - a)
            fc, fe = f(c), f(e)
            for _ in range(60):
                if fc < fe:
                    b, e, fe = e, c, fc
                    c = b - g * (b - a)
                    fc = f(c)
                else:
                    a, c, fc = c, e, fe
                    e = a + g * (b - a)
                    fe = f(e)
            cands = [(f(z), z) for z in (a, b, c, e, zs[i])]
            zc3 = min(cands)[1]
        sec = EightArc.from_radii(H, L, *R, zc3, name=name)
        tank = Tank(sec.section, roll, scaling=scaling, name=name)
    mismatch = 100.0 * (tank.volume - v_ref) / v_ref
    tank.meta.update(
        {
            "Zc3_m": zc3,
            "reference_volume_m3": v_ref,
            "volume_mismatch_percent": mismatch,
            "radii_m": dict(zip(("R1", "R2", "R3", "R4", "R5"), R)),
            "eight_arc": sec,
        }
    )
    return tank


def config(name: str) -> Tank:
    """The named configuration T1..T5 of Table 3.1: a copy of the one built (and kept) per process, so that
    a caller's change to it (e.g. ``set_partitions``) stays its own."""
    if not isinstance(name, str):
        raise TankmjError("config", f"must be a configuration name ({', '.join(CONFIG_NAMES)}), got {name!r}")
    key = name.strip().upper()
    if key not in table_3_1():
        raise TankmjError("config", f"unknown configuration {name!r}; allowed: {', '.join(CONFIG_NAMES)} or a design .toml file")
    t = copy.copy(_config(key))
    t.meta = dict(t.meta)
    return t


@lru_cache(maxsize=16)
def _config(key: str) -> Tank:
    rows = table_3_1()
    if key not in rows:  # (config checked the name)
        raise KeyError(key)
    r = rows[key]
    H, L = r["H_m"], r["L_m"]
    R = tuple(r[f"R{i}_m"] for i in range(1, 6))
    if "kang" in r["lateral_section"].lower():
        roll, src = t5_roll_section()
    else:
        roll, src = circular(H), "thesis Table 3.1"
    tank = _tank_from_radii(key, H, L, R, roll, reference_volume_m3())
    tank.meta["source"] = src
    return tank


T5_SECTION_FILE = "t5_roll_section.toml"


@lru_cache(maxsize=1)
def t5_roll_section():
    """Kang's optimal roll-plane section for T5, as derived by tankmj's roll-plane optimisation.

    The thesis takes T5's cross-section from Kang [30] without printing it; the
    package data file holds the section found by ``tankmj optimize roll
    --objective sum-yz --fill-range 0.3 0.9 --ay 0.3`` (see docs/optimisation.md).
    """
    data = tomllib.loads(resources.files("tankmj.data").joinpath(T5_SECTION_FILE).read_text())
    sec = roll_section_from_dict(data["roll"], data["roll"]["height_m"])
    return sec, "thesis Table 3.1 (longitudinal) + tankmj roll-plane optimum (package data t5_roll_section.toml)"


# --- design files ------------------------------------------------------------------------

_ROLL_KINDS = ("circular", "modified_oval", "rectangular", "eight_arc")
BLEND_RADII = ("R2_m", "R4_m")  # the blends between bottom, end and top: 0 is a corner


def _num(d, key, where, default=None):
    if key not in d:
        if default is not None:
            return default
        raise TankmjError(f"{where}.{key}", "is required")
    v = d[key]
    if isinstance(v, str) and v.strip().lower() in ("inf", "infinity"):
        return math.inf
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TankmjError(f"{where}.{key}", f"must be a number (or \"inf\"), got {v!r}")
    return float(v)


def roll_section_from_dict(d: dict, height: float, where="roll") -> ConvexSection:
    if not isinstance(d, dict):
        raise TankmjError(where, f'must be a table such as {{kind = "circular"}}, got {d!r:.60}; '
                                 f"allowed kinds: {', '.join(_ROLL_KINDS)}")
    kind = d.get("kind", "circular")
    if kind not in _ROLL_KINDS:
        raise TankmjError(f"{where}.kind", f"unknown roll section {kind!r}; allowed: {', '.join(_ROLL_KINDS)}")
    if kind == "circular":
        check_keys(d, {"kind", "source", "diameter_m"}, where)
        return circular(_num(d, "diameter_m", where, height))
    if kind == "modified_oval":
        check_keys(d, {"kind", "source", "width_m", "height_m", "side_radius_m"}, where)
        return modified_oval(_num(d, "width_m", where), _num(d, "height_m", where, height), _num(d, "side_radius_m", where))
    if kind == "rectangular":
        check_keys(d, {"kind", "source", "width_m", "height_m"}, where)
        return rectangular(_num(d, "width_m", where), _num(d, "height_m", where, height))
    check_keys(d, {"kind", "source", "width_m", "height_m", "R1_m", "R2_m", "R3_m", "R4_m", "R5_m", "Zc3_m"}, where)
    W = _num(d, "width_m", where)
    Hr = _num(d, "height_m", where, height)
    R = [_num(d, f"R{i}_m", where) for i in range(1, 6)]
    zc = _num(d, "Zc3_m", where, Hr / 2)
    return EightArc.from_radii(Hr, W, *R, zc, name="Kang generic arcs").section


def load_design(path: str | Path) -> Tank:
    """A tank from a TOML design file (see ``docs/design_files.md``); a file with a ``[mesh]`` table is a
    mesh tank (:mod:`tankmj.tank.meshtank`, docs/mesh_tanks.md)."""
    from ..io import read_toml

    path = Path(path)
    data = read_toml(path, "design file")
    if "mesh" in data:
        from .meshtank import mesh_source_from_dict, mesh_tank

        check_keys(data, {"name", "source", "mesh"}, "design")
        src = mesh_source_from_dict(data["mesh"], path.resolve().parent)
        return mesh_tank(type(src)(src.file, src.placement, src.name or data.get("name", path.stem),
                                   src.source or data.get("source", "")))
    return design_from_dict(data, name=data.get("name", path.stem))


def design_from_dict(data: dict, name="design") -> Tank:
    check_keys(data, {"name", "source", "longitudinal", "roll", "scaling", "reference_volume_m3", "optimisation",
                       "bulkheads_m", "baffles_m"}, "design")
    if "longitudinal" not in data:
        raise TankmjError("longitudinal", "table is required")
    lo = data["longitudinal"]
    if not isinstance(lo, dict):
        raise TankmjError("longitudinal", "must be a table")
    if "reference_volume_m3" in data:
        v = _num(data, "reference_volume_m3", "design")
        if not (math.isfinite(v) and v > 0):
            raise TankmjError("design.reference_volume_m3", f"must be a finite volume > 0 m^3, got {data['reference_volume_m3']!r}")
    scaling = data.get("scaling", "similar")
    design_keys = {"H_m", "L_m", "R2_m", "R3_m", "R4_m", "Z3_m", "Z4_m", "Zc3_m"}
    radii_keys = {"H_m", "L_m", "R1_m", "R2_m", "R3_m", "R4_m", "R5_m", "Zc3_m"}
    allowed = design_keys | radii_keys | {"source", "min_radius_m"}
    check_keys(lo, allowed, "longitudinal")
    H = _num(lo, "H_m", "longitudinal")
    L = _num(lo, "L_m", "longitudinal")
    for k, v in (("H_m", H), ("L_m", L)):
        if not (math.isfinite(v) and v > 0):
            raise TankmjError(f"longitudinal.{k}", f"must be a positive finite length in m, got {lo[k]!r}")
    vector = "Z3_m" in lo or "Z4_m" in lo  # the design vector: every radius an arc of at least min_radius_m
    for k in sorted(lo):
        if k.startswith("R") and k.endswith("_m"):
            r = _num(lo, k, "longitudinal")
            if k in BLEND_RADII and not vector:  # a blend: 0 is a corner, inf one between straight elements
                if not r >= 0:
                    raise TankmjError(f"longitudinal.{k}", f"must be a radius >= 0 in m (0: a corner; or \"inf\"), got {lo[k]!r}")
            elif not r > 0:  # inf is allowed: a straight segment
                raise TankmjError(f"longitudinal.{k}", f"must be a positive radius in m (or \"inf\")"
                                  + ("" if vector or k in BLEND_RADII else "; 0 (a corner) is for the blends R2_m, R4_m")
                                  + f", got {lo[k]!r}")
    roll = roll_section_from_dict(data.get("roll", {"kind": "circular"}), H)
    if "Z3_m" in lo or "Z4_m" in lo:
        if "R1_m" in lo or "R5_m" in lo:
            raise TankmjError("longitudinal", "give either the design vector (Z3_m, Z4_m) or R1_m/R5_m, not both")
        vals = [_num(lo, k, "longitudinal") for k in ("R2_m", "R3_m", "R4_m", "Z3_m", "Z4_m", "Zc3_m")]
        sec = EightArc.from_design(H, L, *vals, name=name, min_radius=_num(lo, "min_radius_m", "longitudinal", 0.39))
        tank = Tank(sec.section, roll, scaling=scaling, name=name, meta={"eight_arc": sec})
    else:
        R = tuple(_num(lo, f"R{i}_m", "longitudinal") for i in range(1, 6))
        if "Zc3_m" in lo or not np.isfinite(R[2]):
            zc = _num(lo, "Zc3_m", "longitudinal") if "Zc3_m" in lo else None
            sec = EightArc.from_radii(H, L, *R, zc, name=name)
            tank = Tank(sec.section, roll, scaling=scaling, name=name, meta={"eight_arc": sec, "Zc3_m": zc})
        else:
            v_ref = _num(data, "reference_volume_m3", "design", reference_volume_m3())
            tank = _tank_from_radii(name, H, L, R, roll, v_ref, scaling)
    tank.meta["source"] = data.get("source", "design file")
    parts = {}
    for key in ("bulkheads_m", "baffles_m"):
        v = data.get(key, [])
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise TankmjError(key, f"must be a list of stations x in m (tank frame), got {v!r}")
        parts[key] = v
    tank.set_partitions(parts["bulkheads_m"], parts["baffles_m"])
    return tank


def resolve(spec: str) -> Tank:
    """A configuration name (T1..T5), a path to a design file, or a path to a mesh (.stl, .obj, .ply, .off:
    :func:`tankmj.tank.meshtank.load_mesh_tank`)."""
    if not isinstance(spec, (str, Path)):
        raise TankmjError("config", f"must be {', '.join(CONFIG_NAMES)}, a design .toml file or a mesh, got {spec!r}")
    spec = str(spec)
    if spec.strip().upper() in CONFIG_NAMES:
        return config(spec)
    from .meshtank import is_mesh_path, load_mesh_tank

    if is_mesh_path(spec):
        return load_mesh_tank(spec)
    if spec.lower().endswith(".toml") or Path(spec).exists():
        return load_design(spec)
    raise TankmjError("config", f"unknown configuration {spec!r}; allowed: {', '.join(CONFIG_NAMES)}, a design .toml "
                                f"file or a mesh (.stl, .obj, .ply, .off)")
