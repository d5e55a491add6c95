"""The compile notice: one line on stderr when numba has been compiling a group of tankmj's kernels for
more than :data:`DELAY_S` seconds, naming the group and saying that it happens once (the compiled code is
cached, :mod:`tankmj`: after an install or an upgrade the first uses compile, later ones load it).

numba broadcasts a ``numba:compile`` event around every compilation it does (not around a load from its
cache, so a warm run says nothing). :class:`Notice` listens to them: the outermost compilation names the
group (by the tankmj subpackage of the function compiled, :data:`GROUPS`), the group's compile time adds up
over its compilations, and once it passes :data:`DELAY_S` (or a compilation runs past it: a timer thread)
the group's line is written, once per group and process.

:func:`install_on_numba_import` arms it for the ``tankmj`` program without importing numba itself: it
installs the notice when (and if) numba is first imported, so commands that never compile do not pay
numba's import. The worker processes of such a program have it too (:mod:`tankmj.procs` hands it to their
fork server, :mod:`tankmj._numba_ready`), and a line is written once for the whole pool (:class:`ForkClaims`).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
import threading
import time

#: seconds of compiling a group may take before its line is written
DELAY_S = 2.0

#: the kernel groups by the tankmj subpackage of the function compiled: (what the line calls them, a rough
#: figure of their cold compile in s on 2 cores, from benchmarks/compile_cost.py's main job at load 1.5:
#: docs/vehicle.md "Compile cost"; the vehicle's with the slot loop, in a worker at the first run)
GROUPS = {
    "vehicle": ("the vehicle kernels", 90),
    "sim": ("the vehicle kernels", 90),
    "tank": ("the tank and liquid kernels", 15),
    "liquid": ("the tank and liquid kernels", 15),
    "log": ("the log encoders", 7),
}


def group_of(dispatcher) -> str | None:
    """The :data:`GROUPS` key of a numba dispatcher's function (None: not one of tankmj's)."""
    mod = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
    parts = mod.split(".")
    if len(parts) < 2 or parts[0] != "tankmj":
        return None
    return parts[1] if parts[1] in GROUPS else None


class Notice:
    """Listens to numba's compile events and writes each group's line (see the module's docstring)."""

    def __init__(self, stream=None, delay_s: float = DELAY_S, claim=None):
        self.stream = stream
        self.delay_s = delay_s
        self.claim = claim  # claim(line) -> bool: whether this process writes the line (None: it does)
        self.depth = 0
        self.group = None  # the outermost compilation's group
        self.started = 0.0
        self.spent = {}  # compile seconds per line (the group's text)
        self.said = set()
        self.timer = None
        self.lock = threading.Lock()

    # what numba.core.event.Listener calls (numba compiles under its own lock: one at a time)
    def on_start(self, event):
        self.depth += 1
        if self.depth != 1:
            return
        g = group_of(event.data.get("dispatcher"))
        self.group = GROUPS[g] if g else None
        self.started = time.perf_counter()
        if self.group and self.group[0] not in self.said:
            left = self.delay_s - self.spent.get(self.group[0], 0.0)
            self.timer = threading.Timer(max(left, 0.0), self.say, (self.group,))
            self.timer.daemon = True
            self.timer.start()

    def on_end(self, event):
        self.depth -= 1
        if self.depth != 0:
            return
        if self.timer is not None:
            self.timer.cancel()
            self.timer = None
        if self.group:
            what = self.group[0]
            self.spent[what] = self.spent.get(what, 0.0) + time.perf_counter() - self.started
            if self.spent[what] >= self.delay_s:
                self.say(self.group)
        self.group = None

    def say(self, group):
        what, seconds = group
        with self.lock:
            if what in self.said:
                return
            self.said.add(what)
        if self.claim is not None and not self.claim(what):
            return
        stream = self.stream or sys.stderr
        try:
            print(f"compiling {what} (once after an install or upgrade, ~{seconds} s)", file=stream, flush=True)
        except (OSError, ValueError):  # a closed or broken stderr: nothing to tell
            pass


_installed = None  # (Notice, its numba listener)


def install(stream=None, delay_s: float = DELAY_S, claim=None) -> Notice:
    """Register a :class:`Notice` with numba's events (imports numba); again: the one already registered."""
    global _installed
    if _installed is None:
        from numba.core import event

        notice = Notice(stream, delay_s, claim)

        class Listener(event.Listener):
            def on_start(self, ev):
                notice.on_start(ev)

            def on_end(self, ev):
                notice.on_end(ev)

        _installed = (notice, Listener())
        event.register("numba:compile", _installed[1])
    return _installed[0]


def installed() -> Notice | None:
    """The :class:`Notice` :func:`install` registered (None: none yet)."""
    return _installed[0] if _installed is not None else None


def uninstall() -> None:
    """Unregister the notice :func:`install` registered (if any)."""
    global _installed
    if _installed is not None:
        from numba.core import event

        event.unregister("numba:compile", _installed[1])
        _installed = None


class _AfterImport(importlib.abc.MetaPathFinder):
    """Runs ``then()`` right after the module ``name`` is first imported (then steps out of the way): its
    loader's ``exec_module`` is wrapped, nothing else of its import changes."""

    def __init__(self, name: str, then):
        self.name, self.then = name, then

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run, then = loader.exec_module, self.then

        def exec_module(module):
            run(module)
            try:
                then()
            except Exception:  # pragma: no cover - the notice is a courtesy: never break the import
                pass

        loader.exec_module = exec_module
        return spec


def install_on_numba_import() -> None:
    """:func:`install` now if numba is imported, else when it is first imported."""
    if "numba" in sys.modules:
        install()
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport("numba", install))


def armed() -> dict | None:
    """The notice this process has (installed, or to be installed at numba's import) as ``{"delay_s": ...,
    "said": [the lines it wrote]}``, else None: what :mod:`tankmj.procs` hands its fork server, whose workers
    then have the notice too (without the lines already written here)."""
    if _installed is not None:
        return {"delay_s": _installed[0].delay_s, "said": sorted(_installed[0].said)}
    return {"delay_s": DELAY_S, "said": []} if any(isinstance(f, _AfterImport) for f in sys.meta_path) else None


class ForkClaims:
    """One line for a whole pool of processes forked from one server: made in the server, each line's token
    is one byte in a pipe of its own (non-blocking, inherited by every fork); the first process to read it
    writes the line, the others find the pipe empty."""

    def __init__(self, lines):
        import os

        self.pipes = {}
        for line in lines:
            r, w = os.pipe()
            os.write(w, b"1")
            os.close(w)
            os.set_blocking(r, False)
            self.pipes[line] = r

    def __call__(self, line) -> bool:
        import os

        r = self.pipes.get(line)
        if r is None:
            return True
        try:
            return os.read(r, 1) == b"1"
        except (BlockingIOError, OSError):
            return False

