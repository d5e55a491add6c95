"""Cold compile cost of the numba kernels, per kernel group, of the first uses a new user makes. Prints one JSON
object.

    python benchmarks/compile_cost.py                  # the main job and `tankmj tank`, ~1-3 minutes on 2 cores
    python benchmarks/compile_cost.py --command "tank T3 --fill 0.5"  # any tankmj command line (repeatable)
    python benchmarks/compile_cost.py --warm           # each command run a second time on the same cache

Each command runs in a fresh subprocess, on this tree's ``tankmj`` (PYTHONPATH), with an empty cache (``TANKMJ_CACHE_DIR`` a new temporary folder:
no compiled kernels, no liquid tables; ``NUMBA_CACHE_DIR`` unset, so tankmj names it), as the first use
after an install or an upgrade does. The child records every numba compilation (``numba.core.event``'s
``numba:compile`` events) with its process CPU time and wall time exclusive of the compilations nested in
it, and gives each to its nearest tankmj function (numba's own implementations, e.g. of ``np.unique``, to
the tankmj kernel whose typing compiled them). Per command:

- wall_s, cpu_s: the child's wall time and its CPU time (user + system);
- compile_cpu_s, compile_wall_s: the compilations' total;
- groups: compile CPU s per kernel group (the tankmj subpackage of the function: vehicle, tank, liquid,
  log, sim), functions: the costliest functions (CPU s, with how many signatures each compiled);
- stderr: the lines the command wrote on stderr (the compile notice, :mod:`tankmj.compilenote`).

Timings move with the load of the machine (2 shared cores): compare trees back to back.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_COMMANDS = ("run scenarios/thesis/case4_T3.toml --out {tmp}/case4_T3.mcap", "tank T3 --fill 0.5")


def _child(argv: list[str], out: str) -> None:
    """Run one tankmj command line in this process with a compile-event recorder; write the records to ``out``."""
    import tankmj  # noqa: F401  (first: it names NUMBA_CACHE_DIR before numba is imported)
    from numba.core import event

    stack, rows = [], []

    class Recorder(event.Listener):
        def on_start(self, ev):
            stack.append([ev.data.get("dispatcher"), time.process_time(), time.perf_counter(), 0.0, 0.0])

        def on_end(self, ev):
            d, c0, w0, cc, cw = stack.pop()
            dc, dw = time.process_time() - c0, time.perf_counter() - w0
            f = getattr(d, "py_func", None)
            name = f"{f.__module__}.{f.__qualname__}" if f is not None else str(d)
            rows.append({"name": name, "cpu": dc - cc, "wall": dw - cw, "depth": len(stack),
                         "owner": next((n for n in [name, *(_name(s[0]) for s in reversed(stack))] if n.startswith("tankmj.")), "")})
            if stack:
                stack[-1][3] += dc
                stack[-1][4] += dw

    def _name(d):
        f = getattr(d, "py_func", None)
        return f"{f.__module__}.{f.__qualname__}" if f is not None else ""

    event.register("numba:compile", Recorder())
    from tankmj.cli import entry

    sys.argv = ["tankmj", *argv]
    code = 0
    try:
        entry()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    from tankmj import warmup

    Path(out).write_text(json.dumps({"rows": rows, "exit": code, "workers": warmup.finished()}))


def measure(command: str, warm: bool = False, top: int = 12) -> dict:
    """Cold (and with ``warm``, then warm) cost of one command line, each in a fresh subprocess."""
    with tempfile.TemporaryDirectory(prefix="tankmj_compile_cost_") as tmp:
        argv = shlex.split(command.format(tmp=tmp))
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env["TANKMJ_CACHE_DIR"] = os.path.join(tmp, "cache")
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])  # this tree's tankmj
        res = {"command": "tankmj " + command.format(tmp="<tmp>")}
        for phase in ("cold", "warm") if warm else ("cold",):
            rec = os.path.join(tmp, f"{phase}.json")
            r0 = os.times()
            w0 = time.perf_counter()
            p = subprocess.run([sys.executable, __file__, "--child", rec, "--", *argv], cwd=ROOT, env=env,
                               capture_output=True, text=True)
            wall = time.perf_counter() - w0
            r1 = os.times()
            data = json.loads(Path(rec).read_text()) if os.path.exists(rec) else {"rows": [], "exit": p.returncode}
            rows = data["rows"]
            groups, funcs, count = collections.defaultdict(float), collections.defaultdict(float), collections.Counter()
            for r in rows:
                owner = r["owner"] or r["name"]
                groups[owner.split(".")[1] if owner.startswith("tankmj.") else "other"] += r["cpu"]
                funcs[owner] += r["cpu"]
                if r["name"] == owner:
                    count[owner] += 1
            workers = data.get("workers", [])
            res[phase] = {
                "exit": data["exit"], "wall_s": round(wall, 2),
                "cpu_s": round((r1.children_user - r0.children_user) + (r1.children_system - r0.children_system)
                               + sum(w["cpu_s"] for w in workers), 2),
                "warmup_worker_cpu_s": round(sum(w["cpu_s"] for w in workers), 2),
                "compile_cpu_s": round(sum(r["cpu"] for r in rows), 2),
                "compile_wall_s": round(sum(r["wall"] for r in rows), 2),
                "groups": {k: round(v, 2) for k, v in sorted(groups.items(), key=lambda kv: -kv[1])},
                "functions": {f"{k} x{count[k]}": round(v, 2) for k, v in sorted(funcs.items(), key=lambda kv: -kv[1])[:top]},
                "stderr": [ln for ln in p.stderr.splitlines() if ln.strip()][-8:],
            }
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--command", action="append", help="a tankmj command line ({tmp}: a temporary folder); repeatable")
    ap.add_argument("--warm", action="store_true", help="run each command a second time on the same cache")
    ap.add_argument("--top", type=int, default=12, help="how many functions to list per command")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("rest", nargs="*", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        _child(a.rest, a.child)
        return
    import platform

    out = {"python": platform.python_version(), "cpus": os.cpu_count(), "load_1min": os.getloadavg()[0],
           "results": [measure(c, a.warm, a.top) for c in (a.command or DEFAULT_COMMANDS)]}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
