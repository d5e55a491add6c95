"""tankmj's first uses run once, short, so that numba's cache holds every kernel they compile.

numba compiles tankmj's kernels at their first call (~110 s of CPU for the main job on a cold cache,
docs/vehicle.md "Compile cost") and caches them (:mod:`tankmj._numba_cache`). :func:`build` runs each
first use of :data:`USES` as the ``tankmj`` program in its own process, shortened (a run of 0.3 s
instead of 12), the main job first and alone (its warm-up worker already compiles on both cores), the
others two at a time; the kernels they compile are those a real use calls, because they are real uses.

Two callers:

- the install: the wheel's build (``setup.py``) runs ``python -m tankmj.precompile --into DIR`` with the
  repository's ``scenarios/`` and ships the cache in the wheel as ``tankmj/_kernels``; at its first
  import tankmj copies those files into the user's cache folder (:func:`tankmj._numba_cache.seed`).
  numba keeps checking every entry (the source's content, numba's and Python's versions, the CPU), so a
  wheel moved to another machine or Python recompiles what does not match, as without it;
- ``tankmj cache build``: the same into the user's own cache (an editable install, a cache cleared).

Nothing here is needed to run tankmj: a use that fails here is reported and the others go on.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

#: every use's runs shortened to this much simulated time (s) after this much settling
SHORT = ("--set", "duration_s=0.3", "--set", "settle_s=0.1")


class Use(NamedTuple):
    """One first use: what it is (for the progress lines) and its ``tankmj`` arguments; ``{scenarios}`` is
    the scenario folder, ``{out}`` a temporary folder."""

    name: str
    argv: tuple[str, ...]


#: the main job first (alone), then the other first uses the README and docs/ name
USES = (
    Use("the main job (a logged run of case 4, T3)",
        ("run", "{scenarios}/thesis/case4_T3.toml", *SHORT, "--out", "{out}/main.mcap")),
    Use("a tank's liquid (tankmj tank)", ("tank", "T1", "--fill", "0.5", "--ax", "-0.3", "--roll-deg", "2")),
    Use("the tri-axle semitrailer", ("run", "{scenarios}/thesis/case4_T3.toml", *SHORT, "--set",
                                     "vehicle=tri_axle_tank_semitrailer", "--set", "fill=0.3", "--out",
                                     "{out}/tri.mcap")),
    Use("compartments with the slosh model", ("run", "{scenarios}/standard/straight_braking_compartments.toml",
                                              *SHORT, "--set", "liquid_model=slosh", "--out", "{out}/cs.mcap")),
    Use("the slosh modes (tankmj slosh)", ("slosh", "T2", "--fill", "0.5")),
    Use("the closed loop (exit ramp)", ("run", "{scenarios}/standard/exit_ramp.toml", *SHORT, "--out",
                                        "{out}/er.mcap")),
    Use("a sweep on the batch engine", ("sweep", "{scenarios}/sweeps/smoke.toml", "--engine", "batch", "--out",
                                        "{out}/smoke_batch")),
    Use("a sweep on the processes engine", ("sweep", "{scenarios}/sweeps/smoke.toml", "--engine", "processes",
                                            "--out", "{out}/smoke_processes")),
)


class Outcome(NamedTuple):
    use: Use
    ok: bool
    wall_s: float
    detail: str  # the last line of the use's stderr when it failed


def _run(use: Use, scenarios: Path, out: Path, env: dict) -> Outcome:
    argv = [a.format(scenarios=scenarios, out=out) for a in use.argv]
    start = time.monotonic()
    p = subprocess.run([sys.executable, "-c", "import sys; from tankmj.cli import entry; sys.argv[0] = 'tankmj'; "
                        "entry()", *argv], env=env, cwd=out, capture_output=True, text=True)
    wall = time.monotonic() - start
    tail = (p.stderr.strip().splitlines() or [""])[-1]
    return Outcome(use, p.returncode == 0, wall, "" if p.returncode == 0 else f"exit {p.returncode}: {tail}")


def build(scenarios: Path, numba_dir: Path | None = None, say=print, workers: int = 2) -> list[Outcome]:
    """Runs :data:`USES` (the scenario files from ``scenarios``; a use whose file is missing is skipped) with
    numba's cache in ``numba_dir`` (None: the user's, as tankmj sets it) and liquid tables in a temporary
    cache; ``say(line)`` after each use. Returns each use's outcome."""
    from .paths import numba_cache_dir

    env = dict(os.environ, NUMBA_CACHE_DIR=str(numba_dir if numba_dir is not None else numba_cache_dir()))
    pkg_parent = str(Path(__file__).resolve().parents[1])  # this tankmj, whatever the child's sys.path
    env["PYTHONPATH"] = os.pathsep.join([pkg_parent] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    uses = [u for u in USES if all(Path(a.format(scenarios=scenarios, out="")).is_file()
                                   for a in u.argv if "{scenarios}" in a)]
    for u in USES:
        if u not in uses:
            say(f"precompile: skipped {u.name} (its scenario is not in {scenarios})")
    outcomes: list[Outcome] = []
    with tempfile.TemporaryDirectory(prefix="tankmj-precompile-") as tmp:
        env["TANKMJ_CACHE_DIR"] = str(Path(tmp) / "cache")  # liquid tables: not shipped, not the user's
        out = Path(tmp) / "out"
        out.mkdir()

        def one(u: Use) -> Outcome:
            o = _run(u, scenarios, out, env)
            say(f"precompile: {u.name}: {'done' if o.ok else 'FAILED ' + o.detail} ({o.wall_s:.0f} s)")
            return o

        if uses:
            outcomes.append(one(uses[0]))
        with ThreadPoolExecutor(max(1, workers)) as pool:
            outcomes += list(pool.map(one, uses[1:]))
    return outcomes


def _main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tankmj.precompile", description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=Path, required=True, help="the repository's scenarios/ folder")
    ap.add_argument("--into", type=Path, required=True,
                    help="the folder to hold numba's cache (made; emptied first)")
    a = ap.parse_args(argv)
    shutil.rmtree(a.into, ignore_errors=True)
    a.into.mkdir(parents=True)
    start = time.monotonic()
    res = build(a.scenarios.resolve(), a.into.resolve(), say=lambda s: print(s, flush=True))
    n = sum(1 for f in a.into.rglob("*") if f.is_file())
    print(f"precompile: {sum(o.ok for o in res)} of {len(res)} first uses compiled, {n} files, "
          f"{time.monotonic() - start:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
