"""The sweep file: parsing, size checks before expansion, and the plan (one job per run).

A sweep file (``scenarios/sweeps/*.toml``)::

    name = "case4_tanks_fills"          # optional (default: the file name)
    description = "..."                 # optional
    base = "../thesis/case4_T3.toml"    # the base scenario, relative to this file

    [set]                               # optional: fixed overrides, applied to every run
    duration_s = 1.0
    steer.amplitude_deg = 1.0           # nested keys: dotted, or a [set.steer] table

    [axes]                              # the runs are the Cartesian product of the axes
    tank = ["T1", "T2", "T3", "T4", "T5"]
    fill = {start = 0.3, stop = 0.7, num = 3}      # inclusive linspace: 0.3, 0.5, 0.7
    speed_kmh = {start = 60, stop = 100, step = 20} # 60, 80, 100 (stop included when hit)
    brake.pressure_psi = [10, 30]
    steer = [{kind = "ramp_step", ramp_s = 0.5, amplitude_deg = 0.5}, {kind = "lane_change", amplitude_deg = 2}]

Keys are the scenario's keys (:mod:`tankmj.sim.scenario`). A dotted key sets
one entry of the base's ``[steer]`` / ``[brake]`` / ``[end]`` table and keeps
the others; setting ``steer.kind`` / ``brake.kind`` to a *different* kind starts
that table afresh (the base's keys belong to its kind); an axis over a whole
table (``steer = [{...}, {...}]``) replaces the table. ``vehicle`` / ``tank``
design files named in the sweep file are relative to the sweep file. A key
may appear once (in ``[set]`` or in ``[axes]``, not both, and not together
with its own table). Unknown keys and malformed axes raise a one-line
:class:`~tankmj.errors.TankmjError` naming the key; a value a run's scenario
rejects (``fill = [0.5, 1.5]``) makes that run an ``invalid`` row.

Sizes are checked before anything is expanded (a range's length from its
numbers, the number of runs from the axes' lengths), and the duplicate check
of an axis is linear.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import TankmjError, UnknownKeyError
from ..io import read_toml

SWEEP_KEYS = ("name", "description", "base", "set", "axes", "critical_speed")
CRITICAL_KEYS = ("lo_kmh", "hi_kmh", "tol_kmh")
RANGE_KEYS = ("start", "stop", "num", "step")
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id and its axis values (key -> value as written in the sweep file)."""

    run_id: str
    values: dict


@dataclass
class Sweep:
    """A parsed sweep file; ``runs`` is the Cartesian product of ``axes`` in file order."""

    path: Path
    name: str
    description: str
    base_path: Path
    base_data: dict
    set: list  # [(key, value)], value as written
    axes: list  # [(key, [values])], values as written (ranges expanded)
    runs: list = field(default_factory=list)
    critical: dict | None = None  # [critical_speed]: each row a search {lo_kmh, hi_kmh, tol_kmh} (tankmj.sim.critical)

    @property
    def axis_keys(self) -> list[str]:
        return [k for k, _ in self.axes]

    def scenario_data(self, run: Run) -> dict:
        """The scenario table of ``run``: the base with ``[set]`` and the run's axis values applied."""
        data = _apply(self.base_data, self._resolved(self.set) + self._resolved(run.values.items()))
        if "name" not in dict(self.set) and "name" not in run.values:
            data["name"] = f"{self.name}_{run.run_id}"
        if "description" not in dict(self.set) and "description" not in run.values:
            what = ", ".join(f"{k}={label(v)}" for k, v in run.values.items())
            data["description"] = f"sweep {self.name} run {run.run_id}: {what or 'no axes'} (base {self.base_path.name})"
        return data

    def _resolved(self, items) -> list:
        """(key, value) with design-file and mesh paths made absolute (they are relative to the sweep file)."""
        from ..tank.meshtank import MESH_SUFFIXES

        out = []
        for k, v in items:
            if k in ("vehicle", "tank") and isinstance(v, str) and v.lower().endswith((".toml", *MESH_SUFFIXES)):
                p = Path(v)
                v = str(p if p.is_absolute() else (self.path.parent / p).resolve())
            out.append((k, v))
        return out


def label(v) -> str:
    """A value as a CSV cell / label: numbers and strings as they are, tables and lists as compact JSON."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (dict, list)):
        return json.dumps(v, separators=(",", ":"), sort_keys=True, default=str)
    return str(v)


def _flatten_set(d: dict, prefix: str = "") -> list:
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out += _flatten_set(v, key + ".")
        else:
            out.append((key, v))
    return out


def _is_range(v) -> bool:
    return isinstance(v, dict) and "start" in v and set(v) <= set(RANGE_KEYS)


def _flatten_axes(d: dict, prefix: str = "") -> list:
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not _is_range(v) and v:
            if set(v) & {"stop", "num", "step"}:  # a range table with a mistake, not a nested key
                out.append((key, v))
            else:
                out += _flatten_axes(v, key + ".")
        else:
            out.append((key, v))
    return out


def _tidy(x: float):
    """Round away float noise from a range (0.30000000000000004 -> 0.3)."""
    return float(f"{x:.12g}")


def expand_axis(key: str, spec) -> list:
    """The values of one axis: a non-empty list as it is, or a range table expanded.

    ``{start, stop, num}`` is an inclusive linspace (``num`` >= 1); ``{start, stop, step}``
    runs from ``start`` towards ``stop`` by ``step`` and includes ``stop`` when it is hit
    (to 1e-9 of a step). Integer start, stop and step give integers.
    """
    where = f"axes.{key}"
    if isinstance(spec, list):
        if not spec:
            raise TankmjError(where, "must list at least one value")
        values = list(spec)
    elif isinstance(spec, dict):
        bad = [k for k in spec if k not in RANGE_KEYS]
        if bad:
            raise TankmjError(where, f"unknown range key {bad[0]!r}; a range is {{start, stop, num}} or {{start, stop, step}}")
        for k in ("start", "stop"):
            if k not in spec:
                raise TankmjError(where, f"a range needs {k!r}: {{start, stop, num}} or {{start, stop, step}}")
            if isinstance(spec[k], bool) or not isinstance(spec[k], (int, float)) or not math.isfinite(spec[k]):
                raise TankmjError(where, f"range {k} must be a number, got {spec[k]!r}")
        if ("num" in spec) == ("step" in spec):
            raise TankmjError(where, "a range needs exactly one of num, step")
        a, b = spec["start"], spec["stop"]
        if "num" in spec:
            n = spec["num"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise TankmjError(where, f"range num must be an integer >= 1, got {n!r}")
            if n > MAX_RUNS:
                raise TankmjError(where, f"range num {n} gives more than {MAX_RUNS} values")
            if n == 1:
                values = [a]
            else:
                values = [_tidy(a + (b - a) * i / (n - 1)) for i in range(n)]
                if all(isinstance(x, int) for x in (a, b)) and all(float(v).is_integer() for v in values):
                    values = [int(v) for v in values]
        else:
            s = spec["step"]
            if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s == 0:
                raise TankmjError(where, f"range step must be a non-zero number, got {s!r}")
            if (b - a) * s < 0:
                raise TankmjError(where, f"range step {s!r} goes away from stop {b!r} (start {a!r})")
            span = (b - a) / s
            if not math.isfinite(span) or span + 1 > MAX_RUNS:
                raise TankmjError(where, f"range gives {span + 1:.3g} values, more than {MAX_RUNS}")
            n = int(math.floor(span + 1e-9)) + 1
            if n > MAX_RUNS:
                raise TankmjError(where, f"range gives {n} values, more than {MAX_RUNS}")
            ints = all(isinstance(x, int) for x in (a, b, s))
            values = [a + i * s if ints else _tidy(a + i * s) for i in range(n)]
    else:
        raise TankmjError(where, f"must be a list of values or a range table {{start, stop, num}} / {{start, stop, step}}, "
                                 f"got {spec!r} (put a fixed value in [set])")
    if len(values) > MAX_RUNS:
        raise TankmjError(where, f"lists {len(values)} values, more than {MAX_RUNS}")
    seen = set()  # by label: two values with one label would give one CSV cell (linear, not pairwise)
    for v in values:
        lab = label(v)
        if lab in seen:
            raise TankmjError(where, f"value {lab} appears twice")
        seen.add(lab)
    return values


def _check_key(key: str, where: str) -> tuple:
    """The key's parts, after the checks a key can have before knowing the run's values."""
    from ..sim.scenario import END_KEYS, TABLE_KEYS, TOP_KEYS

    parts = tuple(key.split("."))
    loc = f"{where}.{key}"
    if not key or any(not p for p in parts):
        raise TankmjError(loc, "is not a valid key")
    if parts[0] not in TOP_KEYS:
        raise TankmjError(loc, f"unknown scenario key {parts[0]!r}; allowed: {', '.join(TOP_KEYS)} "
                               f"(nested: steer.*, brake.*, end.*)")
    if len(parts) > 1 and parts[0] not in TABLE_KEYS:
        raise TankmjError(loc, f"{parts[0]} is not a table; cannot set {key}")
    if len(parts) > 2:
        raise TankmjError(loc, f"is nested too deeply; {parts[0]} holds plain keys ({parts[0]}.KEY)")
    if parts[0] == "end" and len(parts) == 2 and parts[1] not in END_KEYS:
        raise TankmjError(loc, f"unknown key; allowed: {', '.join('end.' + k for k in END_KEYS)}")
    return parts


def _apply(base: dict, items: list) -> dict:
    """``base`` with ``(key, value)`` applied: ``kind`` keys first (a new kind starts its table afresh)."""
    data = copy.deepcopy(base)
    items = sorted(items, key=lambda kv: not kv[0].endswith(".kind"))  # stable: kinds first
    for key, value in items:
        parts = key.split(".")
        value = copy.deepcopy(value)
        if len(parts) == 1:
            data[key] = value
            continue
        tab, sub = parts
        node = data.get(tab)
        if not isinstance(node, dict):
            node = data[tab] = {}
        if sub == "kind" and tab in ("steer", "brake") and node.get("kind", "none") != value:
            node = data[tab] = {}
        node[sub] = value
    return data


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; its runs are in ``Sweep.runs``."""
    path = Path(path).resolve()
    raw = read_toml(path, "sweep")
    for k in raw:
        if k not in SWEEP_KEYS:
            raise TankmjError(k, f"unknown sweep key; allowed: {', '.join(SWEEP_KEYS)}")
    name = raw.get("name", path.stem)
    desc = raw.get("description", "")
    for k, v in (("name", name), ("description", desc)):
        if not isinstance(v, str):
            raise TankmjError(k, f"must be a string, got {v!r}")
    if not name or any(c in name for c in "/\\"):
        raise TankmjError("name", f"must be a non-empty name without slashes, got {name!r}")
    if "base" not in raw:
        raise TankmjError("base", "is required: the base scenario .toml, relative to the sweep file")
    if not isinstance(raw["base"], str):
        raise TankmjError("base", f"must be a scenario .toml path, got {raw['base']!r}")
    base_path = Path(raw["base"])
    base_path = (base_path if base_path.is_absolute() else path.parent / base_path).resolve()
    base_data = read_toml(base_path, "base")

    set_in = raw.get("set", {})
    if not isinstance(set_in, dict):
        raise TankmjError("set", f"must be a table of scenario keys, got {set_in!r}")
    sets = _flatten_set(set_in)
    axes_in = raw.get("axes", {})
    if not isinstance(axes_in, dict):
        raise TankmjError("axes", f"must be a table of scenario keys, got {axes_in!r}")
    axes, n = [], 1
    for k, v in _flatten_axes(axes_in):
        axes.append((k, expand_axis(k, v)))
        n *= len(axes[-1][1])
        if n > MAX_RUNS:  # before the next axis is expanded and before the product is built
            raise TankmjError("axes", f"give more than {MAX_RUNS} runs (at axis {k})")

    keys = []
    for where, items in (("set", sets), ("axes", axes)):
        for k, v in items:
            parts = _check_key(k, where)
            for other_where, other in keys:
                o = tuple(other.split("."))
                if o == parts or o[: len(parts)] == parts or parts[: len(o)] == o:
                    raise TankmjError(f"{where}.{k}", f"overlaps {other_where}.{other}; give each key once")
            keys.append((where, k))
            if len(parts) == 1 and parts[0] in ("steer", "brake", "end"):
                vals = v if where == "axes" else [v]
                for x in vals:
                    if not isinstance(x, dict):
                        raise TankmjError(f"{where}.{k}", f"a whole {k} table must be a table, got {x!r}")

    critical = _critical(raw.get("critical_speed"), keys)
    n = math.prod(len(v) for _, v in axes)
    width = max(4, len(str(n - 1)))
    runs = [Run(f"r{i:0{width}d}", dict(zip([k for k, _ in axes], combo)))
            for i, combo in enumerate(itertools.product(*[v for _, v in axes]))]
    return Sweep(path=path, name=name, description=desc, base_path=base_path, base_data=base_data,
                 set=sets, axes=axes, runs=runs, critical=critical)


def _critical(table, keys) -> dict | None:
    """``[critical_speed]`` checked: each row is then the critical-speed search over ``speed_kmh``
    (:class:`tankmj.sim.critical.Search`), so the speed is the search's, not a key of the sweep."""
    from ..sim import critical as cs

    if table is None:
        return None
    if not isinstance(table, dict):
        raise TankmjError("critical_speed", f"must be a table with {', '.join(CRITICAL_KEYS)} (each optional), got {table!r}")
    for k in table:
        if k not in CRITICAL_KEYS:
            raise TankmjError(f"critical_speed.{k}", f"unknown key; allowed: {', '.join(CRITICAL_KEYS)}")
    for where, k in keys:
        if k.split(".")[0] == "speed_kmh":
            raise TankmjError(f"{where}.{k}", "is the critical-speed search's own variable: remove it (the "
                                              "[critical_speed] table's lo_kmh/hi_kmh bound it)")
    lo, hi, tol = cs.check_bracket(table.get("lo_kmh", cs.LO_KMH), table.get("hi_kmh", cs.HI_KMH),
                                   table.get("tol_kmh", cs.TOL_KMH),
                                   names=("critical_speed.lo_kmh/hi_kmh", "critical_speed.tol_kmh"))
    return {"lo_kmh": lo, "hi_kmh": hi, "tol_kmh": tol}


def plan(sweep: Sweep) -> list[dict]:
    """One job per run: ``{run_id, values, data, base_dir, name, error, critical}``; ``error`` is the
    message of the run's invalid scenario, or None; ``critical``: the sweep's ``[critical_speed]`` (the job
    is then a search) or None. An unknown key (in any run) raises instead."""
    from ..sim.scenario import scenario_from_dict

    swept = {k: "set" for k, _ in sweep.set} | {k: "axes" for k, _ in sweep.axes}
    jobs = []
    for r in sweep.runs:
        data = sweep.scenario_data(r)
        err = None
        try:
            scenario_from_dict(data, base_dir=sweep.base_path.parent, name=data["name"], path=sweep.base_path)
        except UnknownKeyError as e:  # a key no run can have: the sweep file is wrong, not this run
            where = swept.get(e.field) or swept.get(e.field.split(".")[0])
            loc = f"{where}.{e.field}" if where else f"{e.field} (in base {sweep.base_path.name})"
            text = f"unknown key{e.detail}"
            if e.hint:
                tab = e.field.split(".")[0]
                text += f" (to change kind, set {tab}.kind or give whole {tab} tables)"
            raise TankmjError(loc, text + f" (run {r.run_id})") from None
        except TankmjError as e:
            msg = str(e)
            err = msg
        jobs.append({"run_id": r.run_id, "values": r.values, "data": data, "base_dir": str(sweep.base_path.parent),
                     "name": data["name"], "error": err, "critical": sweep.critical})
    if jobs and all(j["error"] for j in jobs):
        raise TankmjError("sweep", f"every run is invalid, e.g. {jobs[0]['run_id']}: {jobs[0]['error']}")
    return jobs
