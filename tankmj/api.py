"""Results as tables, from Python: :func:`run` (one vehicle run -> a :class:`Result` whose ``records`` are
a pandas DataFrame) and :func:`read_sweep` (a sweep's ``results.csv`` -> a DataFrame of its rows).

Overrides (the keys of ``tankmj run --set``, docs: README "Results as tables"): a keyword argument sets a
top-level scenario key (``fill=0.7``, ``cargo="solid"``, ``steer={"kind": "none"}``: a table given whole
replaces the scenario's); ``set={"steer.amplitude_deg": 1.0}`` takes any key, dotted ones included (a
dotted key changes one entry of its table and keeps the others). The values are Python objects with the
meaning ``--set``'s TOML values have; a ``vehicle`` / ``tank`` file is relative to the current directory.

pandas is an optional extra (``pip install 'tankmj[pandas]'``): nothing else in tankmj needs it. Without
it a :class:`Result` still has its metrics and its records as numpy arrays (:attr:`Result.arrays`); only
:attr:`Result.records` and :func:`read_sweep` ask for it.

The record columns, at 100 Hz (one per 10 ms of the run's own time after settling), units in the names
(no suffix: a ratio): the index ``t_s`` (s since the end of settling), the ``/vehicle`` fields of the log
(``speed_kmh``, ``steer_deg``, ``ay_trailer_g``, ``roll_trailer_deg``, ``ltr``, ``x_m`` ...,
:data:`tankmj.sim.derive.VEHICLE_FIELDS`), the tyre vertical loads ``fz_<wheel>_N`` in the layout's wheel
order (``fz_axle1_left_N`` ...) and the ``/liquid`` fields prefixed ``liquid_`` (``liquid_cg_y_m``,
``liquid_shift_y_m``, ``liquid_Ixx_kgm2``, ``liquid_roll_moment_kNm``, ``liquid_slosh_y`` ...,
:data:`tankmj.sim.derive.LIQUID_FIELDS`).
"""

from __future__ import annotations

import copy
import csv
import io
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from .errors import RunTimeout, TankmjError

__all__ = ["Result", "run", "read_sweep", "scenario_with"]


def _pandas():
    try:
        import pandas
    except ImportError:
        raise TankmjError("pandas", "is not installed: pip install 'tankmj[pandas]' (tables of tankmj.run and "
                                    "tankmj.read_sweep; Result.arrays has the records without it)") from None
    return pandas


@dataclass(frozen=True, eq=False)
class Result:
    """One vehicle run: ``status`` (``completed``, ``wheel_lift_off``, ``rolled_over``, ``stopped``,
    ``overloaded``, ``diverged`` or ``timeout``: docs/sweeps.md "What you can rely on"), ``message`` (why it
    ended), ``metrics`` (the summary of ``tankmj run --json``: ``ltr_peak``, ``dlf_peak`` per wheel, ...;
    empty when diverged or timed out), ``simulated_s`` / ``wall_s`` (s), ``log_path`` (the MCAP log, or
    None), ``scenario`` (the validated :class:`~tankmj.sim.scenario.Scenario`), ``layout`` (axle names and
    units), ``arrays`` (record column -> numpy array, the module's columns; ``t_s`` among them) and
    ``records`` (the same as a pandas DataFrame indexed by ``t_s``)."""

    scenario: object
    status: str
    message: str
    metrics: dict
    simulated_s: float
    wall_s: float
    log_path: Path | None
    layout: dict = field(repr=False)
    arrays: dict = field(repr=False)

    def __repr__(self) -> str:
        log = f", log {self.log_path}" if self.log_path else ""
        return (f"Result({getattr(self.scenario, 'name', '?')}: {self.status}, {self.simulated_s:.2f} s simulated, "
                f"{len(self.metrics)} metrics, {len(self.arrays)} record columns{log})")

    @cached_property
    def records(self):
        """The 100 Hz records as a DataFrame (index ``t_s``; the module's columns, units in the names)."""
        pd = _pandas()
        cols = {k: v for k, v in self.arrays.items() if k != "t_s"}
        return pd.DataFrame(cols, index=pd.Index(self.arrays.get("t_s", []), name="t_s"))


def scenario_with(scenario, set=None, **overrides):
    """A validated :class:`~tankmj.sim.scenario.Scenario` from ``scenario`` (a scenario TOML's path, a
    Scenario or a scenario table as a dict) with the overrides applied (module docstring)."""
    from .io import read_toml
    from .sim.scenario import Scenario, scenario_from_dict, set_values

    items = list(overrides.items())
    if set is not None:
        if not isinstance(set, dict):
            raise TankmjError("set", f"must be a dict of KEY: value (KEY as in --set, dotted allowed), got {set!r}")
        items += list(set.items())
    keys = [k for k, _ in items]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise TankmjError(twice[0], "given twice (as a keyword and in set=)")
    path = None
    if isinstance(scenario, Scenario):
        data, base, name, path = scenario.as_dict(), (scenario.path.parent if scenario.path else None), scenario.name, scenario.path
    elif isinstance(scenario, dict):
        data, base, name = copy.deepcopy(scenario), None, str(scenario.get("name", "scenario"))
    elif isinstance(scenario, (str, Path)):
        path = Path(scenario).resolve()
        data, base, name = read_toml(path, "scenario"), path.parent, path.stem
    else:
        raise TankmjError("scenario", f"must be a scenario file's path, a Scenario or a dict, got {type(scenario).__name__}")
    written = data
    data = set_values(data, items)
    texts = tuple(f"{k}={json.dumps(v, default=str)}" for k, v in items)
    if items:  # named for what it runs (tankmj.sim.naming.run_name), as load_scenario names a --set run
        from .sim.naming import run_name

        data["name"] = run_name(str(written.get("name") or name), written, texts)
    return scenario_from_dict(data, base_dir=base, name=name, path=path, overrides=texts)


def run(scenario, *, out=None, timeout_s: float | None = None, set=None, **overrides) -> Result:
    """Run a scenario (a path, a Scenario or a dict) with overrides (keywords and ``set=``, see the module);
    ``out``: an MCAP log (``.mcap``) written as it runs; ``timeout_s``: a wall-time limit (a ``timeout``
    result past it). Bad input raises :class:`~tankmj.errors.TankmjError` before anything runs."""
    from .sim.runner import Deadline, run_one

    scn = scenario_with(scenario, set=set, **overrides)
    if out is not None and not str(out).lower().endswith(".mcap"):
        raise TankmjError("out", f"must be an .mcap file, got {str(out)!r}")
    if timeout_s is not None and (isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not timeout_s > 0):
        raise TankmjError("timeout_s", f"must be a number of seconds > 0, got {timeout_s!r}")
    deadline = Deadline(timeout_s) if timeout_s is not None else None
    try:
        res = run_one(scn, out=None if out is None else str(out), records=True, deadline=deadline)
    except RunTimeout as e:
        return Result(scenario=scn, status="timeout", message=str(e), metrics={}, simulated_s=e.simulated_s,
                      wall_s=e.limit_s, log_path=Path(out) if out is not None else None, layout={}, arrays={})
    return Result(scenario=scn, status=res["status"], message=res["message"], metrics=res["metrics"],
                  simulated_s=res["simulated_s"], wall_s=res["wall_s"], log_path=Path(res["log"]) if res["log"] else None,
                  layout=res["layout"], arrays=record_columns(res.get("records") or {}, res["layout"]))


def record_columns(records: dict, layout: dict) -> dict:
    """A run's records (``run_one(records=True)``: ``t``, ``fz`` (n, wheels), the /vehicle and /liquid
    fields) as the named columns of the module docstring."""
    from .sim.derive import VEHICLE_FIELDS
    from .vehicle.layout import WheelLayout

    if not records:
        return {}
    out = {"t_s": records["t"]}
    for k in VEHICLE_FIELDS:
        if k in records:
            out[k] = records[k]
    fz = records.get("fz")
    if fz is not None:
        for w, name in enumerate(WheelLayout.of(layout).wheel_names):
            out[f"fz_{name}_N"] = fz[:, w]
    for k, v in records.items():
        if k not in out and k not in ("t", "fz") and k not in VEHICLE_FIELDS:
            out[f"liquid_{k}"] = v
    return out


def read_sweep(folder):
    """A sweep's rows (``folder/results.csv``, docs/sweeps.md "The output folder") as a DataFrame indexed by
    ``run_id``: one column per axis (numbers as numbers; a table-valued axis as its JSON text), ``status``,
    ``message``, ``wall_s``, ``simulated_s`` and the metrics flattened as in the CSV (``ltr_peak``,
    ``dlf_peak.axle4_left``, ``liquid_shift_peak_m.1`` ...); an empty cell is NaN. Only finished rows (a
    known status; a half-written last line is not one). ``attrs["sweep"]``: the manifest (``sweep.json``),
    ``attrs["axes"]``: the axis columns."""
    from .sweep.store import MANIFEST, RESULTS, read_results

    pd = _pandas()
    folder = Path(folder)
    rows = read_results(folder)
    with open(folder / RESULTS, newline="", encoding="utf-8-sig") as fh:
        header = next(csv.reader(fh), None) or ["run_id"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    buf.seek(0)
    df = pd.read_csv(buf, index_col="run_id", keep_default_na=False, na_values=["", "nan"],
                     dtype={"status": str, "message": str})
    manifest = {}
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    df.attrs["sweep"] = manifest
    df.attrs["axes"] = list(manifest.get("axis_keys", []))
    return df
