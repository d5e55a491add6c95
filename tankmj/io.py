"""The one place that reads TOML files and writes files atomically, and strict JSON output.

- :func:`read_toml`: a TOML file as a dict; a missing, unreadable, non-UTF-8 or invalid file raises one
  :class:`~tankmj.errors.TankmjError` naming the file (a UTF-8 byte-order mark is accepted; a syntax error
  is reported on one line).
- :func:`atomic_write` / :func:`atomic_write_text`: write through a temporary file in the same folder,
  then rename (never a half-written file); a folder that does not exist, a path that is a folder or under
  a file, a read-only file system or a full disk raise one TankmjError naming the path.
- :func:`strict_json`: ``json.dumps`` that never prints ``NaN`` / ``Infinity``: a non-finite number is
  ``null`` and its place is listed, with the reason, under ``"null_reasons"``.
- Temporary files (:func:`temp_file`): ``.<name>.tankmj-<pid>.<random><suffix>`` beside the target, locked
  (``flock``) by their writer while it writes. A writer killed by SIGKILL, the OOM killer or a power cut
  leaves its temporary file behind; :func:`remove_stale_temps` removes those whose writer is gone (its
  process no longer exists and nobody holds the lock), and is called where the next writer starts: an
  atomic write of the same file, a run log in the same folder, a sweep in the same output folder.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import time
import tomllib
from pathlib import Path

from .errors import TankmjError


def read_toml(path, what: str) -> dict:
    """Read the TOML file ``path``; errors name ``what`` (e.g. "scenario", "design file") and the path."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise TankmjError(what, f"{path} does not exist") from None
    except IsADirectoryError:
        raise TankmjError(what, f"{path} is a folder, not a .toml file") from None
    except OSError as e:
        raise TankmjError(what, f"{path} cannot be read: {e.strerror or e}") from None
    return parse_toml(raw, what, str(path))


def parse_toml(raw: bytes | str, what: str, where: str) -> dict:
    """TOML text (bytes or str) as a dict, with :func:`read_toml`'s error messages."""
    if isinstance(raw, bytes):
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise TankmjError(what, f"{where} is not UTF-8 text (byte {e.start})") from None
    else:
        text = raw.removeprefix("\ufeff")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = " ".join(str(e).split())
        raise TankmjError(what, f"{where} is not valid TOML: {msg}") from None


def fmt_number(x) -> str:
    """A number as a user wrote it, short but never rounded to another value (1.0000001 stays
    1.0000001, 0.5 is 0.5, 80 is 80): for error messages that quote a refused value."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return repr(x)
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


def os_error_text(e: OSError) -> str:
    """A short, one-line description of an OS error (``No space left on device``)."""
    return e.strerror or str(e) or type(e).__name__


def ensure_dir(path, what: str) -> Path:
    """The folder ``path``, created with its parents if missing; one clear error naming ``what`` when it
    is a file or cannot be created."""
    d = Path(path)
    if d.exists() and not d.is_dir():
        raise TankmjError(what, f"{d} is a file; give a folder")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise TankmjError(what, f"cannot create the folder {d}: {os_error_text(e)}") from None
    return d


def _check_target(path: Path, what: str):
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise TankmjError(what, f"{path} is a folder; give a file path")
    p = parent
    while not p.exists() and p != p.parent:
        p = p.parent
    if p.exists() and not p.is_dir():
        raise TankmjError(what, f"{path}: {p} is a file, not a folder")
    if not parent.exists():
        raise TankmjError(what, f"folder {parent} does not exist")


TEMP_MARK = "tankmj-"
_TEMP = re.compile(r"^\.(?P<target>.+)\." + TEMP_MARK + r"(?P<pid>\d+)\.[a-z0-9_]+(\.[A-Za-z0-9]+)?$")
STALE_AGE_S = 10.0  # a temporary file younger than this is never stale (its writer may be starting)


class FolderLock:
    """One writer at a time for a folder's results: ``with FolderLock(path, what, busy):`` holds an exclusive
    ``flock`` on the file ``path`` (made if missing, never removed) while the block runs; a second writer is
    refused at once, ``TankmjError(what, busy)``. The lock goes with the process (a killed writer leaves none
    held). Where ``flock`` is missing (another OS) nothing is locked."""

    def __init__(self, path: Path, what: str, busy: str):
        self.path, self.what, self.busy, self.fh = Path(path), what, busy, None

    def __enter__(self):
        try:
            self.fh = open(self.path, "a")
        except OSError as e:
            raise TankmjError(self.what, f"cannot write in {self.path.parent}: {os_error_text(e)}") from None
        try:
            import fcntl

            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:
            pass
        except OSError:
            self.fh.close()
            raise TankmjError(self.what, self.busy) from None
        return self

    def __exit__(self, *exc):
        self.fh.close()


def temp_file(path: Path, suffix: str) -> tuple[int, str]:
    """A new temporary file for ``path`` in its folder, named ``.<name>.tankmj-<pid>.<random><suffix>``, open
    and locked (``flock``) by this process until the descriptor closes; returns (fd, its path). Raises OSError."""
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.{TEMP_MARK}{os.getpid()}.",
                               suffix=suffix)
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except (ImportError, OSError):  # no flock here (another OS, some network file systems): the pid check stays
        pass
    return fd, tmp


def remove_stale_temps(folder, target=None) -> int:
    """Remove the temporary files of :func:`temp_file` in ``folder`` whose writer is gone: the process named
    in the file's name does not exist (or is this one's number reused: not this process's own file) and
    nobody holds the file's lock, and the file is older than :data:`STALE_AGE_S`. ``target``: only the
    temporaries of this file name, or a callable that says which target names to consider. Never raises;
    returns how many were removed."""
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    removed = 0
    now = time.time()
    for name in names:
        m = _TEMP.match(name)
        if not m or int(m["pid"]) == os.getpid():
            continue
        if target is not None and not (target(m["target"]) if callable(target) else m["target"] == target):
            continue
        p = os.path.join(folder, name)
        try:
            if now - os.stat(p).st_mtime < STALE_AGE_S or _alive(int(m["pid"])):
                continue
            fd = os.open(p, os.O_RDONLY)
        except OSError:
            continue
        try:
            try:
                import fcntl

                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # fails while a live writer holds it
            except ImportError:
                pass
            os.unlink(p)
            removed += 1
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process (PermissionError): it exists
        return True
    return True


def atomic_write(path, write, what: str = "out", mode: int | None = 0o644):
    """Call ``write(tmp)`` on a temporary file next to ``path`` (:func:`temp_file`), then rename it onto
    ``path``; stale temporaries of ``path`` left by a killed writer are removed first.

    ``mode``: the file's permissions (mkstemp's 0600 would make the result private); None keeps 0600.
    """
    path = Path(path)
    _check_target(path, what)
    parent = path.parent if str(path.parent) else Path(".")
    remove_stale_temps(parent, path.name)
    try:
        fd, tmp = temp_file(path, path.suffix or ".tmp")
    except OSError as e:
        raise TankmjError(what, f"cannot write in {parent}: {os_error_text(e)}") from None
    try:
        write(tmp)
        if mode is not None:
            os.chmod(tmp, mode & ~_umask())
        os.replace(tmp, path)
    except OSError as e:
        _unlink(tmp)
        raise TankmjError(what, f"cannot write {path}: {os_error_text(e)}") from None
    except BaseException:
        _unlink(tmp)
        raise
    finally:
        os.close(fd)


def atomic_write_text(path, text: str, what: str = "out", fsync: bool = False, mode: int | None = 0o644):
    """Write ``text`` to ``path`` atomically (``fsync``: flushed to the disk before the rename)."""

    def write(tmp):
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            fh.write(text)
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())

    atomic_write(path, write, what, mode)


def _unlink(p):
    try:
        os.unlink(p)
    except OSError:
        pass


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def is_environment_error(e: BaseException) -> bool:
    """Whether ``e`` (or what caused it) is a failure of the environment (disk full, I/O error, a file
    system that refuses writes), not of the input: such a failure is retried, never recorded as a result."""
    seen = 0
    while e is not None and seen < 8:
        if isinstance(e, OSError) and not isinstance(e, (FileNotFoundError, IsADirectoryError, NotADirectoryError)):
            return True
        if isinstance(e, MemoryError):
            return True
        e = e.__cause__ or e.__context__
        seen += 1
    return False



def strict(obj, path: str = "", reasons: dict | None = None):
    """``obj`` with every non-finite float replaced by None (its path and reason added to ``reasons``);
    numpy scalars and arrays become Python numbers and lists."""
    if reasons is None:
        reasons = {}
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        obj = obj.tolist()
    if isinstance(obj, bool) or obj is None or isinstance(obj, (str, int)):
        return obj
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        reasons[path or "."] = "not a number (NaN)" if math.isnan(obj) else ("+infinity" if obj > 0 else "-infinity")
        return None
    if isinstance(obj, dict):
        return {k: strict(v, f"{path}.{k}" if path else str(k), reasons) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v, f"{path}.{i}" if path else str(i), reasons) for i, v in enumerate(obj)]
    return str(obj)


def strict_json(obj, **kw) -> str:
    """``obj`` as strict JSON (no NaN / Infinity tokens): non-finite numbers are ``null`` and a top-level
    dict gains ``"null_reasons": {"metrics.rwa": "not a number (NaN)", ...}`` when there were any."""
    reasons: dict = {}
    clean = strict(obj, "", reasons)
    if reasons and isinstance(clean, dict):
        clean["null_reasons"] = reasons
    return json.dumps(clean, allow_nan=False, **kw)
