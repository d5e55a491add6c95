"""A terminal's Ctrl-C (SIGINT to the process group) or a group SIGTERM at the moments a first `tankmj run`
starts its warm-up worker (:mod:`tankmj.warmup`): the fork server's interpreter starting, the worker just
forked, the worker compiling. Prints one JSON record per case and the counts.

    python benchmarks/warmup_interrupts.py [--repeat 3] [--delays 0 0.01 0.03 0.1 0.3] [--out /tmp/wi]

Each case is `tankmj run scenarios/thesis/case4_T3.toml` on a cold numba cache (an empty ``NUMBA_CACHE_DIR``:
the slot loop is not cached, so the program starts the worker) in a session of its own, through a wrapper
of the program (:data:`HOOK`, the ``tankmj`` entry point with two of multiprocessing's functions wrapped)
that sends the signal to its own process group at the moment asked:

- ``server-exec``: ``delay`` s after the fork server's ``exec`` (multiprocessing.util.spawnv_passfds
  returned): Python's start-up, its ``site`` import, the first preload module's import;
- ``server-site``: while the fork server imports ``site`` (a ``sitecustomize`` on its ``PYTHONPATH`` that
  marks the moment, then sleeps 0.5 s): where a Ctrl-C printed Python's fatal ``init_import_site`` error;
- ``worker-start``: ``delay`` s after the fork server reported the worker's pid (forked, its first instructions);
- ``worker-compiling``: 1 s + ``delay`` after that (the worker compiles the slot loop, this process the rest);
- ``main-waiting``: ``delay`` s after the program's first slot-loop call began to wait for the worker
  (:func:`tankmj.warmup.wait`; with ``--solid`` within seconds: nothing else to compile).

``--solid``: the run with solid cargo and no log (``--set cargo=solid``, no ``--out``), whose program compiles
almost nothing itself; the default is the main job with its log, whose program compiles the tank, liquid
and log kernels beside the worker: a signal there may land inside numba's compile in this process, where
a KeyboardInterrupt raised in a ctypes callback or a ``__del__`` / weakref callback of numba or llvmlite is
printed as "Exception ignored in ..." and dropped (the command then runs on, or fails later with another
error): a fault of the program's own compile, with the worker off as well (3 of 8 Ctrl-Cs at 4-11 s into a
cold run with ``TANKMJ_WARMUP=0``), not of the worker, which ignores signals.

A case is clean when the command exits with 128 + the signal within 10 s, its last stderr line is
tankmj's one line (``tankmj: interrupted`` / ``tankmj: terminated (SIGTERM)``), stderr holds no traceback, no
"Fatal Python error" and no KeyboardInterrupt, and no process of its session is alive 5 s later
(:func:`process_faults.session_left`). tests/test_interrupts.py runs :func:`case` at each moment once.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "thesis" / "case4_T3.toml"
MOMENTS = ("server-exec", "server-site", "worker-start", "worker-compiling", "main-waiting")
SIGS = {"ctrl-c": signal.SIGINT, "term": signal.SIGTERM}
LAST_LINE = {"ctrl-c": "tankmj: interrupted", "term": "tankmj: terminated (SIGTERM)"}
EXIT_S = 10.0

#: the ``tankmj`` program with the moment's signal: run as a script (its ``__main__`` guard keeps the
#: wrapping out of the worker, which imports the main module as multiprocessing's children do)
HOOK = textwrap.dedent('''\
    import os, signal, sys, threading, time

    MOMENT = os.environ["_WI_MOMENT"]
    DELAY = float(os.environ["_WI_DELAY"])
    SIG = int(os.environ["_WI_SIGNAL"])
    FLAGS = os.environ.get("_WI_SITE_FLAGS")


    def send(what, pid):
        sys.stderr.write(f"hook: signal {SIG} at {what} (pid {pid})\\n")
        sys.stderr.flush()
        os.killpg(0, SIG)


    def later(s, what, pid):
        t = threading.Timer(s, send, (what, pid))
        t.daemon = True
        t.start()


    if __name__ == "__main__":
        import multiprocessing.forkserver as mpf
        import multiprocessing.util as mpu

        if FLAGS:
            sys.path.insert(0, os.environ["_WI_SITE_DIR"])  # the fork server's PYTHONPATH: its sitecustomize
        _spawn, _read, _n = mpu.spawnv_passfds, mpf.read_signed, [0]

        def spawnv_passfds(path, args, passfds):
            pid = _spawn(path, args, passfds)
            if "forkserver" in repr(args):
                if MOMENT == "server-exec":
                    time.sleep(DELAY)
                    send("server-exec", pid)
                elif MOMENT == "server-site":
                    flag, t_end = os.path.join(FLAGS, str(pid)), time.monotonic() + 60
                    while not os.path.exists(flag) and time.monotonic() < t_end:
                        time.sleep(0.001)
                    send("server-site" if os.path.exists(flag) else "server-site-not-seen", pid)
            return pid

        def read_signed(fd):
            v = _read(fd)
            _n[0] += 1
            if _n[0] == 1 and MOMENT == "worker-start":
                if DELAY:
                    later(DELAY, "worker-start", v)
                else:
                    send("worker-start", v)
            elif _n[0] == 1 and MOMENT == "worker-compiling":
                later(1.0 + DELAY, "worker-compiling", v)
            return v

        mpu.spawnv_passfds, mpf.read_signed = spawnv_passfds, read_signed
        if MOMENT == "main-waiting":
            from tankmj import warmup

            _wait = warmup.wait

            def wait(dispatcher, args):
                if warmup.pending():
                    later(DELAY, "main-waiting", warmup._pending.worker.proc.pid)
                return _wait(dispatcher, args)

            warmup.wait = wait
        from tankmj.cli import entry

        sys.argv[0] = "tankmj"
        entry()
''')

#: on the fork server's ``PYTHONPATH`` (server-site): marks that this interpreter imports ``site``, then stays there
SITE = textwrap.dedent('''\
    import os, time

    _d = os.environ.get("_WI_SITE_FLAGS")
    if _d:
        open(os.path.join(_d, str(os.getpid())), "w").close()
        time.sleep(0.5)
''')


def _harness():
    spec = importlib.util.spec_from_file_location("process_faults", ROOT / "benchmarks" / "process_faults.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


H = _harness()


def case(moment: str, kind: str, tmp: Path, delay_s: float = 0.0, env=None, solid: bool = False) -> tuple[dict, object]:
    """One case in the folder ``tmp`` (its own empty numba cache): the record and the command
    (:class:`process_faults.Command`). ``solid``: the solid-cargo run without a log (see the module)."""
    tmp = Path(tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    hook = tmp / "tankmj_hooked"
    hook.write_text(f"#!{sys.executable}\n" + HOOK)
    hook.chmod(0o755)
    env = dict(os.environ if env is None else env)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update({"NUMBA_CACHE_DIR": str(tmp / "numba"), "TANKMJ_WARMUP": "1", "_WI_MOMENT": moment,
                "_WI_DELAY": str(delay_s), "_WI_SIGNAL": str(int(SIGS[kind]))})
    if moment == "server-site":
        (tmp / "site").mkdir(exist_ok=True)
        (tmp / "site" / "sitecustomize.py").write_text(SITE)
        (tmp / "flags").mkdir(exist_ok=True)
        env.update({"_WI_SITE_DIR": str(tmp / "site"), "_WI_SITE_FLAGS": str(tmp / "flags")})
    args = ["run", BASE, "--set", "cargo=solid"] if solid else ["run", BASE, "--out", tmp / "x.mcap"]
    c = H.Command(args, env=env, tankmj=str(hook))
    reached = c.wait_line(rf"^hook: signal \d+ at {moment} ", timeout=600)
    c.t_signal = time.monotonic()
    code, exit_s = c.finish(30.0)
    pids = [int(w.split()[-1].rstrip(")")) for w in c.lines if w.startswith("hook: signal")]
    alive_at_exit = [p for p in pids if _alive(p)]  # the fork server / worker at the moment the command ended
    text = c.stderr
    rec = {"moment": moment, "kind": kind, "delay_s": delay_s, "reached": reached, "code": code,
           "exit_s": round(exit_s, 2), "last_line": c.lines[-1] if c.lines else "",
           "traceback": "Traceback (most recent call last)" in text, "fatal": "Fatal Python error" in text,
           "keyboard_interrupt": "KeyboardInterrupt" in text, "alive_at_exit": alive_at_exit,
           "left": H.session_left(c.sid)}
    rec["clean"] = bool(reached and code == 128 + SIGS[kind] and exit_s < EXIT_S and rec["last_line"] == LAST_LINE[kind]
                        and not (rec["traceback"] or rec["fatal"] or rec["keyboard_interrupt"]) and rec["left"] == [])
    return rec, c


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="rounds over the moments and delays")
    ap.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.01, 0.03, 0.1, 0.3])
    ap.add_argument("--moments", nargs="+", default=list(MOMENTS), choices=MOMENTS)
    ap.add_argument("--kinds", nargs="+", default=["ctrl-c"], choices=sorted(SIGS))
    ap.add_argument("--solid", action="store_true", help="the solid-cargo run without a log (see above)")
    ap.add_argument("--out", default=None, help="folder for the cases (default: a temporary one)")
    a = ap.parse_args()
    base = Path(a.out or tempfile.mkdtemp(prefix="warmup_interrupts_"))
    counts = {"clean": 0, "not-clean": 0, "not-reached": 0}
    t0 = time.monotonic()
    n = 0
    for r in range(a.repeat):
        for moment in a.moments:
            for kind in a.kinds:
                for d in (a.delays if moment != "server-site" else [0.0]):
                    n += 1
                    rec, c = case(moment, kind, base / f"c{n:03d}", d, solid=a.solid)
                    rec["round"] = r
                    if not rec["clean"]:
                        rec["stderr"] = c.stderr[-2000:]
                    print(json.dumps(rec), flush=True)
                    counts["clean" if rec["clean"] else "not-reached" if not rec["reached"] else "not-clean"] += 1
    print(json.dumps({"cases": n, **counts, "solid": a.solid, "wall_s": round(time.monotonic() - t0, 1),
                      "load": os.getloadavg()[0]}), flush=True)


if __name__ == "__main__":
    main()
