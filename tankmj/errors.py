"""The one exception type a user mistake raises.

A bad input (unknown key, fill out of range, infeasible geometry, negative
density, unreadable file) raises :class:`TankmjError` with a message that
names the field and what is allowed; the CLI prints it on one line and exits 2.
"""

from __future__ import annotations


def _rebuild(cls, text: str, state: dict):
    e = cls.__new__(cls)
    Exception.__init__(e, text)
    e.__dict__.update(state)
    return e


class _Picklable:
    """An exception whose ``__init__`` takes other arguments than its message survives pickling (a worker
    process raises it, the parent re-raises it: :mod:`tankmj.procs`)."""

    def __reduce__(self):
        return _rebuild, (type(self), str(self), dict(self.__dict__))


class TankmjError(_Picklable, ValueError):
    """A user-facing error: ``field`` names the offending input."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


def require(cond: bool, field: str, message: str) -> None:
    """Raise :class:`TankmjError` unless ``cond`` holds."""
    if not cond:
        raise TankmjError(field, message)


class UnknownKeyError(TankmjError):
    """An unknown key in an input table: ``field`` is the key's place (``steer.foo``), ``detail`` what is
    allowed, ``hint`` how to change a table's kind ("" when that does not apply)."""

    def __init__(self, field: str, detail: str, hint: str = ""):
        self.detail, self.hint = detail, hint
        super().__init__(field, f"unknown key{detail}{hint}")


def check_keys(d, allowed, where: str) -> None:
    """:class:`UnknownKeyError` for the first key of the table ``d`` not in ``allowed`` (named ``where.key``,
    the allowed keys listed: a set's sorted, a sequence's in its order)."""
    for k in d:
        if k not in allowed:
            names = sorted(allowed) if isinstance(allowed, (set, frozenset, dict)) else allowed
            raise UnknownKeyError(f"{where}.{k}", f"; allowed: {', '.join(names)}")


class RunTimeout(_Picklable, Exception):
    """A run stopped at its wall-time limit (:class:`tankmj.sim.runner.Deadline`): not a user mistake (so
    not a TankmjError); a sweep makes it a ``timeout`` row. ``simulated_s``: how far the run had got (0
    while settling or before the stepping loop)."""

    def __init__(self, limit_s: float, simulated_s: float = 0.0, settling: bool = False):
        self.limit_s, self.simulated_s, self.settling = float(limit_s), float(simulated_s), settling
        where = "while settling" if settling else f"at t = {simulated_s:.2f} s of simulated time"
        super().__init__(f"no result within {limit_s:g} s of wall time (the run's timeout); stopped {where}")
