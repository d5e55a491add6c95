"""What a tankmj command does with SIGINT and SIGTERM: one meaning for both, and moments that wait for them.

- SIGINT (Ctrl-C) raises Python's KeyboardInterrupt; :mod:`tankmj.cli` makes SIGTERM raise
  :class:`Terminated`, a KeyboardInterrupt too, so whatever cleans up after an interrupt (a run's log
  finalised, a pool's workers killed, a table's finished rows kept) cleans up after either. A command
  that stops on one exits with :func:`exit_code`, 128 + the signal (130, 143): the shell's convention.
- :func:`cause`: an interrupt that landed while a C extension initialised reaches us as another error
  (``ImportError: initialization failed``) caused by the KeyboardInterrupt; it is still the interrupt.
- :func:`deferred`: a block that a signal must not cut in half (a log being finalised): a signal that
  comes during it is raised when it ends.
- :func:`keep_swallowed`: an interrupt raised where Python can only print it and go on (a ctypes callback
  of llvmlite while numba compiles, a ``__del__``) is sent again, so the command still stops on it.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C's KeyboardInterrupt."""

    signum = signal.SIGTERM


_seen = False  # an interrupt came (the handlers below, or a dropped one :func:`_resend` sent again)


def raise_terminated(signum, frame):
    """A SIGTERM handler: raise :class:`Terminated`."""
    global _seen
    _seen = True
    raise Terminated


def raise_interrupt(signum, frame):
    """A SIGINT handler: Python's own (raise KeyboardInterrupt), noted."""
    global _seen
    _seen = True
    raise KeyboardInterrupt


def exit_code(e: KeyboardInterrupt) -> int:
    """128 + the signal that raised ``e`` (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + int(getattr(e, "signum", signal.SIGINT))


def describe(e: KeyboardInterrupt) -> str:
    return "terminated (SIGTERM)" if isinstance(e, Terminated) else "interrupted"


def cause(e: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt that ``e`` is, or that caused it, else None."""
    seen = 0
    while e is not None and seen < 16:
        if isinstance(e, KeyboardInterrupt):
            return e
        e = e.__cause__ or e.__context__
        seen += 1
    return None


@contextlib.contextmanager
def deferred():
    """Within the block SIGINT and SIGTERM are noted, not acted on; at its end the first one noted is sent
    again (``signal.raise_signal``), so the handler of the moment acts on it as if it came then (Ctrl-C's
    KeyboardInterrupt, the command's SIGTERM, a sweep's handler), unless the block is already ending with an
    exception. In the main thread only (elsewhere, where no signal handler runs, a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []

    def note(signum, frame):
        got.append(signum)

    old = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    ok = False
    try:
        yield
        ok = True
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if ok and got:
            signal.raise_signal(got[0])


RESEND_S = 0.02  # a dropped interrupt is sent again this long after (outside the callback by then)


def _resend(unraisable) -> None:
    """``sys.unraisablehook``: a KeyboardInterrupt (Ctrl-C, or :class:`Terminated`) that Python could not
    raise (it came inside a callback and would be printed as "Exception ignored" and dropped) is the same
    signal sent again, acted on by the handler of the moment at the next chance outside the callback;
    anything else as Python reports it, unless an interrupt came (then it is dropped)."""
    global _seen
    e = unraisable.exc_value
    if isinstance(e, KeyboardInterrupt):
        _seen = True
        # from another thread a moment later: sent from here, the handler would run (and raise) inside this
        # hook, inside the callback still, and be dropped again
        import _thread

        t = threading.Timer(RESEND_S, _thread.interrupt_main, (int(getattr(e, "signum", signal.SIGINT)),))
        t.daemon = True
        t.start()
        return
    if _seen:  # what the objects an interrupt cut short raise when they are destroyed: the command is ending
        return
    sys.__unraisablehook__(unraisable)


def keep_swallowed() -> None:
    """Install :func:`_resend` (the tankmj program does, for its whole run). Without it a Ctrl-C while numba
    compiles on a cold cache was lost about one time in three: llvmlite calls back into Python during the
    compile, the interrupt is raised in the callback and dropped (the command ran on, or failed later with
    numba's ``RuntimeError: no compiled object yet``). After an interrupt, what the objects it cut short
    raise in their destructors (llvmlite's half-made pass options: an AttributeError) is not printed.
    SIGINT's handler, if it is still Python's own, becomes :func:`raise_interrupt` (the same, noted)."""
    sys.unraisablehook = _resend
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, raise_interrupt)
