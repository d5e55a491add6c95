"""tankmj: partly filled liquid tank trucks (tank geometry, kineto-static liquid, MuJoCo vehicle runs)."""

import os as _os

# numba's cache=True writes next to the module (in an installed package: site-packages, where a stale
# cache survives reinstalls and can shadow an editable install; DESIGN.md). Point it at the user's cache
# before numba is first imported, unless the user chose a folder (numba reads it once, at its import): a
# folder named by a hash of the package's sources (tankmj.paths.default_numba_cache_dir). A kernel that
# cannot be saved there (a full disk) is a warning, not the end of the command; tankmj's kernels are cached
# by their place in the package, not by its absolute path (tankmj._numba_cache).
from . import _numba_cache

if not _os.environ.get("NUMBA_CACHE_DIR"):
    from .paths import default_numba_cache_dir as _default_numba_cache_dir

    _os.environ["NUMBA_CACHE_DIR"] = str(_default_numba_cache_dir())
    # the kernels a regular install compiled while it was built (tankmj.precompile), copied in once
    _numba_cache.seed(_os.environ["NUMBA_CACHE_DIR"])

_numba_cache.install()


def _version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version
    except ImportError:  # pragma: no cover
        return "unknown"
    try:
        return version("tankmj")
    except PackageNotFoundError:
        return "unknown"


__version__ = _version()

#: the Python API (tankmj.api), imported when first used: ``import tankmj`` stays light for the command
_API = ("run", "read_sweep", "Result", "scenario_with")


def __getattr__(name):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'tankmj' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_API))
