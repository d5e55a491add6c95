"""What a sweep's results depend on: the base scenario, the design files it names, [set], [axes] and
tankmj's code, hashed; compared on resume, and the design files again during a sweep (an edited file
is detected and reported, never mixed into one table silently)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from .spec import Sweep


def canon(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def sha(obj) -> str:
    return hashlib.sha256(canon(obj).encode()).hexdigest()


def code_version() -> dict:
    """``{"version", "source_hash"}``: tankmj's version and a hash of its .py sources and package data
    (computed afresh on each call, ~0.1 s: the code may change between two sweeps of one session)."""
    import tankmj

    root = Path(tankmj.__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if "__pycache__" in p.parts or not p.is_file() or p.suffix not in (".py", ".csv", ".toml", ".tir"):
            continue
        h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    version = getattr(tankmj, "__version__", None)
    if version is None:
        try:
            from importlib.metadata import version as _v

            version = _v("tankmj")
        except Exception:
            version = "unknown"
    return {"version": version, "source_hash": h.hexdigest()[:16]}


def file_digest(value, rel_to: Path):
    from ..tank.meshtank import MESH_SUFFIXES

    if not (isinstance(value, str) and value.lower().endswith((".toml", *MESH_SUFFIXES))):
        return None
    p = Path(value)
    p = p if p.is_absolute() else rel_to / p
    try:
        st = p.stat()
        key = (str(p), st.st_mtime_ns, st.st_size, st.st_ino)
        if key not in _DIGESTS:  # hashed again only when the file's stat changes (checked before each run)
            if len(_DIGESTS) > 4096:
                _DIGESTS.clear()
            _DIGESTS[key] = hashlib.sha256(p.read_bytes()).hexdigest()[:16]
        return _DIGESTS[key]
    except OSError:
        return "missing"


_DIGESTS: dict = {}


def design_files(sweep: Sweep) -> dict:
    """``{"base:T.toml" | "set:..." | "axes:...": digest}`` of the design files the runs read."""
    base = sweep.base_path.parent
    files = {}
    for k in ("vehicle", "tank"):
        d = file_digest(sweep.base_data.get(k), base)
        if d:
            files[f"base:{sweep.base_data[k]}"] = d
    for k, v in sweep.set:
        d = file_digest(v, sweep.path.parent) if k in ("vehicle", "tank") else None
        if d:
            files[f"set:{v}"] = d
    for k, vs in sweep.axes:
        for v in vs if k in ("vehicle", "tank") else ():
            d = file_digest(v, sweep.path.parent)
            if d:
                files[f"axes:{v}"] = d
    return files


def changed_design_files(sweep: Sweep, files: dict) -> list[str]:
    """The design files whose contents differ from ``files`` (as :func:`design_files` gave them)."""
    now = design_files(sweep)
    return [k.split(":", 1)[1] for k in sorted(set(files) | set(now)) if files.get(k) != now.get(k)]


def identity(sweep: Sweep, files: dict | None = None) -> dict:
    """What a sweep's results depend on, as compared on resume (plain JSON)."""
    files = design_files(sweep) if files is None else files
    ident = {
        "scenario_hash": sha({"base": sweep.base_data, "files": files})[:16],
        "set": [[k, v] for k, v in sweep.set],
        "axes": [[k, v] for k, v in sweep.axes],
        "code": code_version(),
    }
    if sweep.critical is not None:  # (only when given: the identities of sweeps without it are as they were)
        ident["critical_speed"] = dict(sweep.critical)
    return ident
