"""numba's cache of compiled kernels when it cannot be written: one warning, and the command goes on.

numba (``cache=True``) saves each kernel into ``NUMBA_CACHE_DIR`` after compiling it. A cache folder it
cannot write at all is found before that and only makes it cache elsewhere or not at all; a save that fails
half-way (a full disk: ENOSPC, a quota, an I/O error) raises the OSError out of the kernel's first call,
which ended the command. :func:`install` makes such a failed save a one-line warning on stderr (once per
process) and lets the compiled kernel run: the only cost is that the next process compiles it again.

It wraps ``numba.core.caching.Cache.save_overload`` (numba's per-function cache; the method every cached
compile goes through) as soon as that module is imported, without importing numba itself (commands that
never compile should not pay for numba's import): :mod:`tankmj` calls :func:`install` at its import.

The same hook puts a ``PackageLocator`` first in numba's list of cache locators: tankmj's kernels are
cached under ``NUMBA_CACHE_DIR/tankmj/<the module's folder inside the package>`` (numba's own locator names
the folder by a hash of the absolute path), so the files do not depend on where the package is installed.
That is what lets an install ship kernels compiled while its wheel was built (:mod:`tankmj.precompile`), and
lets an editable and a regular install of the same sources share them. numba's own checks stay: each
function's entry is valid for its source file's content (a hash), numba's version, the Python version and
the machine's CPU (its target triple, name and features), and is recompiled otherwise.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import os
import sys

TARGET = "numba.core.caching"
_warned = False


def install() -> None:
    """Guard numba's cache saves now if numba's caching module is loaded, else when it is imported."""
    mod = sys.modules.get(TARGET)
    if mod is not None:
        _guard(mod)
    elif not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())


class _Hook(importlib.abc.MetaPathFinder):
    """Finds numba's caching module as the path finder does, and guards it once it has been executed."""

    def find_spec(self, fullname, path, target=None):
        if fullname != TARGET:
            return None
        try:
            sys.meta_path.remove(self)
        except ValueError:
            pass
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            _guard(module)

        spec.loader.exec_module = exec_module
        return spec


#: the package's folder (the locator caches the functions of the files under it)
PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
#: the kernels an install compiled while its wheel was built (:mod:`tankmj.precompile`; absent in a checkout)
PREBUILT_DIR = os.path.join(PACKAGE_DIR, "_kernels")
#: the file :func:`seed` leaves in a cache folder it has filled
SEEDED = ".seeded-from-install"


def seed(cache_dir: str, source: str = PREBUILT_DIR) -> int:
    """Copies compiled kernels from ``source`` (by default the install's, :data:`PREBUILT_DIR`) into numba's
    cache folder ``cache_dir`` once (a marker file says it was done): each file that is not there yet, each
    written to a temporary name and renamed, so that processes seeding at once do not see half files. Nothing
    when ``source`` is not a folder; an OSError (a full disk, a folder not writable) only leaves the kernels
    to be compiled. Returns the number of files copied."""
    if not os.path.isdir(source) or os.path.exists(os.path.join(cache_dir, SEEDED)):
        return 0
    n = 0
    try:
        for root, _, files in os.walk(source):
            dest = os.path.join(cache_dir, os.path.relpath(root, source))
            os.makedirs(dest, exist_ok=True)
            for f in files:
                target = os.path.join(dest, f)
                if f == SEEDED or os.path.exists(target):  # (a source that was itself seeded has one)
                    continue
                tmp = f"{target}.{os.getpid()}.tmp"
                with open(os.path.join(root, f), "rb") as src, open(tmp, "wb") as out:
                    out.write(src.read())
                os.replace(tmp, target)
                n += 1
        with open(os.path.join(cache_dir, SEEDED), "w") as f:
            f.write(f"{n} files from {source}\n")
    except OSError:
        pass
    return n


def _guard(caching) -> None:
    _add_locator(caching)
    cache = getattr(caching, "Cache", None)
    save = getattr(cache, "save_overload", None)
    if save is None or getattr(save, "_tankmj_guarded", False):
        return

    def save_overload(self, sig, data):
        try:
            save(self, sig, data)
        except OSError as e:
            _warn(self, e)

    save_overload._tankmj_guarded = True
    save_overload.__doc__ = save.__doc__
    cache.save_overload = save_overload


def _add_locator(caching) -> None:
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)  # numba >= 0.61: CacheImpl
    base = getattr(caching, "UserProvidedCacheLocator", None)
    classes = getattr(impl, "_locator_classes", None)
    if base is None or not isinstance(classes, list) or any(getattr(c, "_tankmj", False) for c in classes):
        return

    class PackageLocator(base):
        """numba's locator for ``NUMBA_CACHE_DIR`` with the folder named by the source file's place inside
        the tankmj package (``tankmj/sim/kernel``), not by its absolute path; numba's content stamp."""

        _tankmj = True

        def __init__(self, py_func, py_file):
            super().__init__(py_func, py_file)
            rel = os.path.relpath(os.path.dirname(os.path.abspath(py_file)), PACKAGE_DIR)
            self._cache_path = os.path.join(caching.config.CACHE_DIR, "tankmj", *rel.split(os.sep))

        @classmethod
        def from_function(cls, py_func, py_file):
            inside = os.path.abspath(py_file).startswith(PACKAGE_DIR + os.sep)
            return super().from_function(py_func, py_file) if inside else None

    classes.insert(0, PackageLocator)


def _warn(cache, e: OSError) -> None:
    global _warned
    if _warned:
        return
    _warned = True
    import os

    where = os.environ.get("NUMBA_CACHE_DIR") or getattr(cache, "_cache_path", None) or "numba's cache folder"
    print(f"tankmj: warning: compiled kernels cannot be saved in {where} ({e.strerror or e}); they run, but a new "
          "process compiles them again (free some space, or set NUMBA_CACHE_DIR to another folder)",
          file=sys.stderr, flush=True)
