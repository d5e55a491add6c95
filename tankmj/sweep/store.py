"""The sweep's files: ``results.csv`` (one row per finished run, appended and flushed at once),
``sweep.json`` (the manifest: what was swept, each session) and clearing them.

A row counts as done only with a known status (:data:`ROW_STATUSES`): a hand-edited row with an empty or
unknown status is run again. A write that fails (disk full, read-only file system) raises
:class:`StoreError`, one line naming the file; a non-UTF-8 ``results.csv`` is refused the same way.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

from ..errors import TankmjError
from ..io import atomic_write_text, os_error_text
from .identity import canon
from .spec import label

MANIFEST = "sweep.json"
RESULTS = "results.csv"
LOGS = "logs"
REPORT = "report"
LOCK = ".sweep.lock"
MANIFEST_FORMAT = 1
#: run statuses that come with the run's metrics (the run went to its end or to an end condition)
RAN_STATUSES = ("completed", "wheel_lift_off", "rolled_over", "stopped")
#: every status a row can have; a row is done (not rerun on resume) when its status is one of these
ROW_STATUSES = RAN_STATUSES + ("overloaded", "diverged", "timeout", "invalid", "failed", "error")
#: the columns before the metrics, around the axis columns
LEAD_COLUMNS = ("run_id",)
STATUS_COLUMNS = ("status", "message", "wall_s", "simulated_s")


class StoreError(TankmjError):
    """The sweep's files cannot be read or written (the environment, not a run)."""


def metric_columns() -> list[str]:
    """The flattened metric columns of :func:`tankmj.sim.runner.run_one`, in its order. A metric not listed
    here still gets a column: the results file is rewritten with the column added."""
    names = []  # per-wheel columns (dlf_peak.<wheel> ...) come from each run's layout, added as they appear
    return (["ltr_peak", "ltr_trailer_peak"] + [f"dlf_peak.{n}" for n in names] + [f"dlf_min.{n}" for n in names]
            + ["ay_tractor_peak_g", "ay_trailer_peak_g", "rwa", "articulation_peak_deg", "roll_tractor_peak_deg",
               "roll_trailer_peak_deg", "speed_end_kmh", "ax_trailer_min_g"]
            + [f"liquid_shift_peak_m.{i}" for i in range(3)]
            + ["liquid_roll_moment_peak_kNm", "liquid_pitch_moment_peak_kNm",
               # only after a wheel lift-off:
               "lift_off_wheel", "lift_off_unit", "lift_off_cause", "rollover_threshold_g", "lift_off_t_s"])


def flatten(d, prefix: str = "") -> dict:
    """``{"a": {"b": 1}, "c": [1, 2]}`` -> ``{"a.b": 1, "c.0": 1, "c.1": 2}``."""
    out = {}
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        key = f"{prefix}{k}"
        if isinstance(v, (dict, list, tuple)) and v:
            out.update(flatten(list(v) if isinstance(v, tuple) else v, key + "."))
        else:
            out[key] = v
    return out


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return label(v).replace("\r", " ").replace("\n", " ")


class Results:
    """``results.csv``: read what is there (dropping a half-written last line), append rows one by one."""

    def __init__(self, path: Path, header: list[str]):
        self.path = path
        self.rows: dict[str, dict] = {}
        self.header = list(header)
        if path.exists():
            text = _read_text(path)
            if text and not text.endswith("\n"):  # a crash while writing the last row
                text = text[: text.rfind("\n") + 1]
                self._write_all_text(text)
            reader = csv.DictReader(io.StringIO(text))
            if reader.fieldnames:
                self.header = list(reader.fieldnames) + [c for c in header if c not in reader.fieldnames]
                for row in reader:
                    if _is_done(row):
                        self.rows[row["run_id"]] = {k: (v if v is not None else "") for k, v in row.items()}
            if list(reader.fieldnames or []) != self.header:
                self._rewrite()
        else:
            self._rewrite()

    def _write_all_text(self, text: str):
        atomic_write_text(self.path, text, what="out", fsync=True)

    def _line(self, values) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        return buf.getvalue()

    def _rewrite(self, order=None):
        ids = list(self.rows)
        if order is not None:
            rank = {r: i for i, r in enumerate(order)}
            ids.sort(key=lambda r: rank.get(r, len(rank)))
        text = self._line(self.header) + "".join(
            self._line([self.rows[r].get(c, "") for c in self.header]) for r in ids)
        self._write_all_text(text)

    def append(self, row: dict):
        cells = {k: _cell(v) for k, v in row.items()}
        new = [k for k in cells if k not in self.header]
        self.rows[cells["run_id"]] = cells
        if new:  # a metric this file has no column for yet: rewrite with the column added
            self.header += new
            self._rewrite()
            return
        line = self._line([cells.get(c, "") for c in self.header])
        try:
            with open(self.path, "a", newline="", encoding="utf-8") as fh:
                fh.write(line)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as e:
            del self.rows[cells["run_id"]]
            _truncate_partial(self.path)
            raise StoreError("out", f"cannot write {self.path}: {os_error_text(e)}") from None

    def sort(self, order):
        self._rewrite(order)


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise StoreError("out", f"{path} cannot be read: {os_error_text(e)}") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise StoreError("out", f"{path} is not UTF-8 text (byte {e.start}); use a new --out folder or --restart") from None


def _is_done(row: dict) -> bool:
    return bool(row.get("run_id")) and None not in row and row.get("status") in ROW_STATUSES


def _truncate_partial(path: Path):
    """Drop a half-written last line (after a failed append), if the file can be written at all."""
    try:
        with open(path, "rb+") as fh:
            data = fh.read()
            if data and not data.endswith(b"\n"):
                fh.truncate(data.rfind(b"\n") + 1)
    except OSError:
        pass


def read_results(out_dir: str | Path) -> list[dict]:
    """The rows of ``OUT/results.csv`` as dicts of strings (rows with a known status)."""
    p = Path(out_dir) / RESULTS
    if not p.is_file():
        raise TankmjError("out", f"{p} does not exist (not a sweep output folder?)")
    return [r for r in csv.DictReader(io.StringIO(_read_text(p))) if _is_done(r)]


def has_rows(path: Path) -> bool:
    """Whether a results file holds at least one complete row (read only)."""
    if not path.exists():
        return False
    return any(_is_done(r) for r in csv.DictReader(io.StringIO(_read_text(path))))


def clear(out: Path):
    """Remove what a sweep wrote in ``out`` (results, manifest, run logs, report PNGs), nothing else;
    nothing at all unless ``out`` holds a sweep (a manifest or a results file)."""
    if not ((out / MANIFEST).exists() or (out / RESULTS).exists()):
        return
    for name in (RESULTS, RESULTS + ".tmp", MANIFEST, MANIFEST + ".tmp"):
        (out / name).unlink(missing_ok=True)
    for p in [*out.glob(f".{RESULTS}.*"), *out.glob(f".{MANIFEST}.*")]:  # atomic writes cut short
        p.unlink(missing_ok=True)
    for sub, pattern in ((LOGS, "r[0-9]*.mcap"), (LOGS, ".r[0-9]*.tmp"), (REPORT, "*.png"), (REPORT, "*.md")):
        d = out / sub
        if d.is_dir():
            for p in d.glob(pattern):
                p.unlink()
            try:
                d.rmdir()
            except OSError:
                pass


def write_json(path: Path, obj):
    try:
        atomic_write_text(path, json.dumps(obj, indent=2, default=str) + "\n", what="out")
    except TankmjError as e:
        raise StoreError(e.field, str(e)[len(e.field) + 2:]) from None


def check_manifest(out: Path, ident: dict, has_rows: bool) -> dict | None:
    """The manifest in ``out``; raises when it is of another sweep and results would be mixed."""
    p = out / MANIFEST
    if not p.exists():
        if has_rows:
            raise TankmjError("out", f"{out} holds a {RESULTS} but no {MANIFEST}; use a new --out folder or --restart")
        return None
    try:
        old = json.loads(p.read_bytes().decode("utf-8"))
    except (OSError, ValueError) as e:
        raise TankmjError("out", f"{p} cannot be read ({e}); use a new --out folder or --restart") from None
    if not has_rows:
        return None
    changed = []
    if old.get("scenario_hash") != ident["scenario_hash"]:
        changed.append("base scenario (or a design file it names)")
    if old.get("set") != json.loads(canon(ident["set"])):
        changed.append("[set]")
    if old.get("axes") != json.loads(canon(ident["axes"])):
        changed.append("[axes]")
    if old.get("critical_speed") != ident.get("critical_speed"):
        changed.append("[critical_speed]")
    if old.get("code") != ident["code"]:
        oc = old.get("code") or {}
        changed.append(f"tankmj code (was {oc.get('version')} {oc.get('source_hash')}, now "
                       f"{ident['code']['version']} {ident['code']['source_hash']})")
    if changed:
        raise TankmjError("out", f"{out} holds results of a different sweep: changed {', '.join(changed)}; "
                                 "use a new --out folder, or --restart to discard those results")
    return old
