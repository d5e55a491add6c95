"""Where tankmj keeps its per-user files (the one place that decides it).

The cache root is ``$TANKMJ_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/tankmj``
(an absolute ``XDG_CACHE_HOME`` only, as the XDG spec asks), else
``~/.cache/tankmj``. Each kind of cached thing has its own folder under it:
``tables`` (liquid tables, :mod:`tankmj.liquid.cache`), ``numba`` (numba's
compiled kernels, set as ``NUMBA_CACHE_DIR`` by :mod:`tankmj`). Nothing here
creates a folder: the writer does, when it first writes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

ENV_CACHE_DIR = "TANKMJ_CACHE_DIR"


def cache_root() -> Path:
    """The root of tankmj's cache, an absolute path (read from the environment on every call)."""
    own = os.environ.get(ENV_CACHE_DIR)
    if own:  # made absolute: worker processes may run in another folder
        return Path(os.path.abspath(Path(own).expanduser()))
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "tankmj"
    return Path.home() / ".cache" / "tankmj"


def cache_dir(kind: str) -> Path:
    """The cache folder for one ``kind`` of file (``"tables"``, ``"numba"``), not created."""
    if not kind or "/" in kind or "\\" in kind or kind in (".", ".."):
        raise ValueError(f"cache kind must be a plain folder name, got {kind!r}")
    return cache_root() / kind


def source_key() -> str:
    """A hash of the package's sources (its ``*.py`` files), 16 hex digits: names the folder of numba's compiled
    kernels for this version of tankmj (:func:`default_numba_cache_dir`)."""
    import hashlib

    h = hashlib.sha256()
    for f in sorted(Path(__file__).parent.rglob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def default_numba_cache_dir() -> Path:
    """The folder :mod:`tankmj` gives numba unless the user set ``NUMBA_CACHE_DIR``: ``cache_dir("numba") /
    source_key()``. numba checks a cached function against its own file only, so a compiled loop that inlines
    functions of another module (the slot loop calls the force kernels) would otherwise outlive an edit or an
    upgrade of that module."""
    return cache_dir("numba") / source_key()


def numba_cache_dir() -> Path:
    """numba's cache folder: ``NUMBA_CACHE_DIR`` (which :mod:`tankmj` sets to ``cache_dir("numba") / <a hash of
    the package's sources>`` unless the user chose one)."""
    own = os.environ.get("NUMBA_CACHE_DIR")
    return Path(own) if own else cache_dir("numba")


class KernelCacheUsage(NamedTuple):
    files: int  # files of this version's compiled kernels
    bytes: int
    others: int  # other versions' folders beside it (stale after an upgrade or an edit, safe to delete)
    others_bytes: int


def numba_cache_usage(folder: Path) -> KernelCacheUsage:
    """Files and bytes of numba's compiled kernels in ``folder`` (this version of tankmj's sources), and of
    the other versions beside it (folders of the same parent named by another source hash: stale after an
    upgrade or an edit, safe to delete)."""
    def walk(d: Path):
        n = b = 0
        for root, _, files in os.walk(d):
            for f in files:
                try:
                    b += os.stat(os.path.join(root, f)).st_size
                    n += 1
                except OSError:
                    pass
        return n, b

    files, size = walk(folder) if folder.is_dir() else (0, 0)
    others = others_bytes = 0
    parent = folder.parent
    if folder.name and parent.is_dir() and parent.name == "numba":  # tankmj's own layout: numba/<source hash>
        for d in parent.iterdir():
            if d.is_dir() and d != folder:
                others += 1
                others_bytes += walk(d)[1]
    return KernelCacheUsage(files, size, others, others_bytes)
