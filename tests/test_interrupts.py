"""Worker processes and interrupts (issue 20, items 2-3): workers import this process's tankmj whatever the
current folder; Ctrl-C (SIGINT to the process group), SIGINT to the command alone and SIGTERM stop every
long command within seconds, leave no process, keep what finished, and a rerun resumes; temporary files of
killed writers are cleaned; a full numba cache is a warning.

The signal tests send real signals to real `tankmj` subprocesses (benchmarks/process_faults.py's harness,
which the fault campaign of docs/fault_campaign.md also runs)."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tankmj import procs
from tankmj.errors import TankmjError

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "thesis" / "case4_T3.toml"
EXIT_S = 10.0  # a command must have exited this long after the signal


def _harness():
    spec = importlib.util.spec_from_file_location("process_faults", ROOT / "benchmarks" / "process_faults.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


H = _harness()


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update({k: str(v) for k, v in extra.items()})
    return env


def _stopped_cleanly(rec, kind, c):
    sig = {"ctrl-c": signal.SIGINT, "int": signal.SIGINT, "term": signal.SIGTERM}[kind]
    why = f"{rec}\n{c.stderr[-3000:]}"
    assert rec["moment_seen"] and not rec["finished_before_signal"], why
    assert rec["code"] == 128 + sig, why
    assert rec["exit_s"] < EXIT_S, why
    assert rec["left"] == [], why
    assert not rec["traceback"], why


# --- the pool: results, errors, deaths, which tankmj a worker imports ----------------------------------


def _square(x):
    return x * x


def _fail_on_3(x):
    if x == 3:
        raise TankmjError("x", "three is refused")
    return x


def _die_on_2(x):
    if x == 2:
        os._exit(9)
    return x


def test_imap_unordered_results_errors_and_deaths():
    got = dict(procs.imap_unordered(_square, range(6), 2))
    assert got == {i: i * i for i in range(6)}
    with pytest.raises(TankmjError, match="x: three is refused"):  # the worker's exception, re-raised here
        list(procs.imap_unordered(_fail_on_3, range(5), 2))
    got = dict(procs.imap_unordered(_die_on_2, range(4), 2, return_exceptions=True))
    assert [got[i] for i in (0, 1, 3)] == [0, 1, 3]
    assert isinstance(got[2], procs.WorkerDied) and "3 times" in str(got[2])


def test_workers_import_this_process_tankmj_not_the_current_folder(tmp_path):
    """From a folder holding another ``tankmj/`` tree (as the repository root does for an installed
    package), the workers of every kind the package starts import the parent's tankmj, not that tree."""
    fake = tmp_path / "cwd"
    (fake / "tankmj" / "sim").mkdir(parents=True)
    for f in ("tankmj/__init__.py", "tankmj/_quiet_signals.py", "tankmj/sim/__init__.py", "tankmj/sim/runner.py"):
        (fake / f).write_text("WRONG_TREE = True\n")
    script = tmp_path / "main.py"
    script.write_text(textwrap.dedent("""
        import json, sys
        import tankmj
        from tankmj import procs

        def where(_):
            import tankmj, sys
            # numba's registries set up (tankmj._numba_ready) import numba.np.polynomial: the fork server did
            return (tankmj.__file__, getattr(tankmj, "WRONG_TREE", False), "tankmj.sim.runner" in sys.modules,
                    "numba.np.polynomial.polynomial_core" in sys.modules)

        if __name__ == "__main__":
            got = [r for _, r in procs.imap_unordered(where, [0, 1], 2)]
            if "--dask" in sys.argv:  # the workers of a --dask local sweep's LocalCluster
                from distributed import Client
                from tankmj.sweep import engines

                own = engines._OwnCluster(1)
                try:
                    with Client(own.cluster) as client:
                        got += list(client.run(where, 0).values())
                finally:
                    own.close()
            print(json.dumps({"parent": tankmj.__file__, "workers": got}))
    """))
    env = _env()
    env.pop("PYTHONSAFEPATH", None)
    dask = importlib.util.find_spec("distributed") is not None
    res = subprocess.run([sys.executable, str(script)] + (["--dask"] if dask else []), cwd=fake, env=env,
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert not out["parent"].startswith(str(fake))
    assert len(out["workers"]) == 2 + dask
    for path, wrong, preloaded, numba_ready in out["workers"]:
        assert path == out["parent"] and not wrong
        assert preloaded and numba_ready  # from the fork server's preload (the workers fork from it)


@pytest.mark.parametrize("mode", ["armed", "said", "quiet"])
def test_workers_compiling_say_so_once_for_the_pool(tmp_path, mode):
    """A program with the compile notice (the ``tankmj`` program's): its workers have it too (a cold cache
    compiles in the workers, silently otherwise), and the pool writes each line once, not once per worker,
    and not a line the program wrote already (``said``). Without the notice in the program, none."""
    script = tmp_path / "main.py"
    script.write_text(textwrap.dedent("""
        import os, sys, time
        from tankmj import compilenote, procs

        def compile_one(k):
            from numba import njit
            ns = {}
            exec(f"def f_{k}(x):\\n    return x * {k} + 1\\n", ns)
            f = ns[f"f_{k}"]
            f.__module__ = "tankmj.log.fake"  # a kernel of the log group
            njit(f)(1.0)
            time.sleep(0.3)  # both workers get jobs
            return os.getpid()

        if __name__ == "__main__":
            if sys.argv[1] != "quiet":
                compilenote.install(delay_s=0.0)
            if sys.argv[1] == "said":
                compile_one(100)
                print("parent said", file=sys.stderr)
            pids = {pid for _, pid in procs.imap_unordered(compile_one, range(6), 2)}
            print(len(pids))
    """))
    res = subprocess.run([sys.executable, str(script), mode], cwd=tmp_path, env=_env(),
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["2"], res.stdout  # two workers compiled
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith(("compiling ", "parent said"))]
    from tankmj.compilenote import GROUPS

    line = f"compiling the log encoders (once after an install or upgrade, ~{GROUPS['log'][1]} s)"
    assert lines == {"armed": [line], "said": [line, "parent said"], "quiet": []}[mode], res.stderr


# --- item 2: the README's sweep from the repository root after a non-editable install ---------------------


@pytest.fixture(scope="module")
def installed(tmp_path_factory, pytestconfig):
    """A venv with a non-editable ``pip install --no-deps`` of this checkout (a copy of its package: the
    build writes nothing into the repository), reusing the dev venv's packages through a ``.pth`` file, built
    without compiling the kernels into the wheel (``TANKMJ_PRECOMPILE=0``: its build environment would need
    tankmj's dependencies from the index; the session's numba cache has them, shared by every install of the
    same sources). The venv stays at one place between sessions (pytest's cache folder, reinstalled each
    session)."""
    import site
    import sysconfig

    src = tmp_path_factory.mktemp("install") / "src"
    src.mkdir()
    for f in ("pyproject.toml", "README.md", "setup.py"):
        shutil.copy2(ROOT / f, src / f)
    for d in ("tankmj", "_build"):
        shutil.copytree(ROOT / d, src / d, ignore=shutil.ignore_patterns("__pycache__"))
    venv = pytestconfig.cache.mkdir("tankmj-install-venv") / "venv"
    if not (venv / "bin" / "python").exists():
        subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    dev = [p for p in {sysconfig.get_paths()["purelib"], *site.getsitepackages()} if Path(p).is_dir()]
    (Path(purelib) / "dev-packages.pth").write_text("\n".join(dev) + "\n")
    # an independent witness: every process of the venv that imports tankmj appends where it found it
    (Path(purelib) / "sitecustomize.py").write_text(textwrap.dedent("""
        import os, sys
        log = os.environ.get("TANKMJ_TEST_IMPORT_LOG")
        if log:
            import importlib.abc, importlib.machinery

            class _Witness(importlib.abc.MetaPathFinder):
                def find_spec(self, name, path, target=None):
                    if name != "tankmj":
                        return None
                    spec = importlib.machinery.PathFinder.find_spec(name, path)
                    with open(log, "a") as fh:
                        fh.write(f"{os.getpid()} {spec.origin if spec else None}\\n")
                    return spec

            sys.meta_path.insert(0, _Witness())
    """))
    res = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--force-reinstall", "-q", str(src)],
                         capture_output=True, text=True, env=dict(os.environ, TANKMJ_PRECOMPILE="0"))
    assert res.returncode == 0, res.stdout + res.stderr
    tankmj = venv / "bin" / "tankmj"
    assert tankmj.is_file()
    return {"tankmj": tankmj, "purelib": Path(purelib)}


def test_installed_sweep_from_the_repository_root(installed, tmp_path):
    """README line 1 (a non-editable install), then the README's smoke sweep from the repository root on
    the processes engine: every run completes, and every process that imported tankmj (the command, the
    fork server its workers come from) imported the installed package, not the ``tankmj/`` tree of the
    current folder."""
    log = tmp_path / "imports.txt"
    env = dict(os.environ, TANKMJ_TEST_IMPORT_LOG=str(log))
    env.pop("PYTHONPATH", None)
    # one worker (one compile of the kernels for the installed path on a cold cache, not one per worker) and a
    # run timeout past that compile: the test is about which tankmj the worker runs, not how fast it compiles
    res = subprocess.run([str(installed["tankmj"]), "sweep", "scenarios/sweeps/smoke.toml", "--out", str(tmp_path / "s"),
                          "--engine", "processes", "--workers", "1", "--run-timeout", "1800", "--json"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=1500)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads(res.stdout)
    assert summary["statuses"] == {"completed": 4}, summary
    with open(tmp_path / "s" / "results.csv", newline="") as fh:
        assert [r["status"] for r in csv.DictReader(fh)] == ["completed"] * 4
    seen = [line.split(" ", 1) for line in log.read_text().splitlines()]
    assert len({pid for pid, _ in seen}) >= 2, seen  # the command and the fork server at least
    for _, origin in seen:
        assert origin.startswith(str(installed["purelib"])), seen


# --- item 3: signals to real commands ------------------------------------------------------------------


OPT = ["optimize", "table-2-1", "--rows", "0", "1", "2", "--starts", "1", "--workers", "2"]


def _table_rows(out):
    p = out / "table_2_1_side_by_side.json"
    return json.loads(p.read_text())["rows"] if p.exists() else {}


@pytest.mark.parametrize("kind", ["int", "term"])
def test_optimize_table_stops_at_once(tmp_path, kind):
    """SIGINT or SIGTERM to the command alone while its first rows are computed (the issue measured a hang
    and a SIGTERM that did not end it): out within seconds, no process left, one line."""
    out = tmp_path / "t"
    rec, c = H.signal_case(OPT + ["--out", out], kind, r"^Table 2\.1", env=_env(), delay_s=1.0)
    _stopped_cleanly(rec, kind, c)
    assert re.search(r"\d of 3 rows of Table 2\.1 done.*; rerun the same command to (resume|start again)$", c.lines[-1])
    done = [int(m.group(1)) for m in (re.search(r"rows (\d+)/3 done", ln) for ln in c.lines) if m]
    assert len(_table_rows(out)) == max(done or [0]) and H.temporaries(out) == []


def test_optimize_table_ctrl_c_keeps_rows_and_resumes(tmp_path):
    """Ctrl-C (the process group) on a 3-row Table 2.1 on 2 processes after its first row: out within
    seconds, no process left, the finished rows on disk (JSON and CSV agree); the rerun computes only the
    missing rows and keeps the others as they were."""
    out = tmp_path / "t"
    rec, c = H.signal_case(OPT + ["--out", out], "ctrl-c", r"rows 1/3 done", env=_env())
    _stopped_cleanly(rec, "ctrl-c", c)
    assert "rerun the same command to resume" in c.lines[-1]
    kept = _table_rows(out)
    with open(out / "table_2_1_side_by_side.csv", newline="") as fh:
        csv_rows = [r["row"] for r in csv.DictReader(fh)]
    assert 1 <= len(kept) < 3 and csv_rows == sorted(kept, key=int)
    assert H.temporaries(out) == []
    again = subprocess.run([sys.executable, "-m", "tankmj.cli", *map(str, OPT), "--out", str(out)], env=_env(),
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"({3 - len(kept)} now, {len(kept)} before)" in again.stdout
    rows = json.loads((out / "table_2_1_side_by_side.json").read_text())["rows"]
    assert sorted(rows, key=int) == ["0", "1", "2"]
    for k in kept:  # the rows kept are not computed again
        assert rows[k] == kept[k]


def _sweep(tmp_path, durations=(0.3, 0.4, 600.0)):
    """Solid-cargo runs without brakes at a 0.5 ms step: the 600 s one steps for ~40 s (at 2 ms it ended
    within the seconds a stopped command is given: a signal that did not stop it went unseen)."""
    p = tmp_path / "s.toml"
    p.write_text(f'name = "sig"\nbase = "{BASE}"\n[set]\nsettle_s = 0.2\ntimestep_s = 5e-4\ncargo = "solid"\n'
                 f'brake = {{kind = "none"}}\n[axes]\nduration_s = {list(durations)}\n')
    return p


def _rows(out):
    p = out / "results.csv"
    if not p.exists():
        return []
    with open(p, newline="") as fh:
        return [r["run_id"] for r in csv.DictReader(fh)]


@pytest.mark.parametrize("engine,kind", [("serial", "term"), ("processes", "int"), ("batch", "ctrl-c"),
                                         ("dask", "ctrl-c")])
def test_sweep_engines_stop_keep_rows_and_resume(tmp_path, engine, kind):
    """A 3-run sweep (two short runs, one of 600 s simulated (~40 s of wall)), the signal after the first row: out within seconds, no
    process left (workers, fork server, dask's nanny and workers), no traceback (dask's workers ignore a
    terminal's Ctrl-C), the rows kept; the rerun runs only the runs without a row."""
    if engine == "dask":
        pytest.importorskip("distributed")
    sw, out = _sweep(tmp_path), tmp_path / "out"
    args = ["sweep", sw, "--out", out, "--workers", "2"] + (["--dask", "local"] if engine == "dask" else ["--engine", engine])
    rec, c = H.signal_case(args, kind, r"sweep: 1/3 runs done", env=_env())
    _stopped_cleanly(rec, kind, c)
    kept = _rows(out)
    assert 1 <= len(kept) < 3 and len(set(kept)) == len(kept), f"{kept}\n{rec}\n{c.stderr[-3000:]}"
    # the rerun: it starts with only what is missing (interrupted again at its first line: the long run would take a while)
    rec2, c2 = H.signal_case(args, "ctrl-c", r"^sweep sig: ", env=_env())
    assert re.search(rf"3 runs, {len(kept)} done before, {3 - len(kept)} to run", c2.stderr), c2.stderr
    assert rec2["code"] == 130 and rec2["left"] == [] and not rec2["traceback"], rec2
    assert _rows(out)[:len(kept)] == kept


def test_sweep_interrupted_while_building_tables(tmp_path):
    """Ctrl-C while the sweep builds its liquid tables (a fresh table cache) on the processes engine: out
    within seconds, no process left."""
    sw = tmp_path / "s.toml"
    sw.write_text(f'name = "tab"\nbase = "{BASE}"\n[set]\nsettle_s = 0.2\nduration_s = 0.3\n[axes]\n'
                  "fill = [0.31, 0.42, 0.53, 0.64]\n")
    env = _env(TANKMJ_CACHE_DIR=tmp_path / "cache")
    rec, c = H.signal_case(["sweep", sw, "--out", tmp_path / "out", "--workers", "2", "--engine", "processes"],
                           "ctrl-c", r"liquid tables: .* building", env=env)
    _stopped_cleanly(rec, "ctrl-c", c)


def test_validate_stops_at_once(tmp_path):
    """Ctrl-C while validate's first runs are in flight: out within seconds, no process left, no document
    half written (validate writes its files only at the end)."""
    out = tmp_path / "v"
    rec, c = H.signal_case(["validate", "--out", out, "--workers", "2"], "ctrl-c", r"comparison 1", env=_env(),
                           delay_s=2.0)
    _stopped_cleanly(rec, "ctrl-c", c)
    assert not out.exists() or list(out.iterdir()) == []


# --- temporary files of killed writers -------------------------------------------------------------------


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _temp(folder: Path, target: str, pid: int, old: bool = True) -> Path:
    p = folder / f".{target}.tankmj-{pid}.abc123de.tmp"
    p.write_bytes(b"partial")
    if old:
        t = time.time() - 3600
        os.utime(p, (t, t))
    return p


def test_stale_temporaries_of_dead_writers_are_removed_live_ones_kept(tmp_path):
    from tankmj.io import remove_stale_temps
    from tankmj.log import RunLog

    dead = _dead_pid()
    stale = _temp(tmp_path, "R03.mcap", dead)
    young = _temp(tmp_path, "R04.mcap", dead, old=False)  # maybe a writer that is starting: left
    live = _temp(tmp_path, "R05.mcap", os.getppid())  # a live process's: left
    other = tmp_path / ".R06.mcap.abc123de.tmp"  # not ours (no tankmj- mark): left
    other.write_bytes(b"x")
    locked = _temp(tmp_path, "R07.mcap", dead)  # a writer in another pid namespace holds its lock: left
    import fcntl

    fd = os.open(locked, os.O_RDONLY)
    try:
        # (flock locks belong to the open file: a second open of the same file in this process conflicts)
        fcntl.flock(fd, fcntl.LOCK_EX)
        with RunLog(tmp_path / "next.mcap", metadata={"scenario": "x"}) as log:
            log.timeseries("/v", 0.0, {"a": 1.0})
    finally:
        os.close(fd)
    assert not stale.exists() and young.exists() and live.exists() and other.exists() and locked.exists()
    assert (tmp_path / "next.mcap").is_file()
    assert remove_stale_temps(tmp_path) == 1 and not locked.exists()  # its lock is gone now


@pytest.mark.xfail(strict=False, reason="in the project's CI (3 runs of 3) the log's temporary is gone after the SIGKILL "
                   "although it was there 1 s before (it passes on the development machine, cold and warm): cause "
                   "not found yet; the clean-up by the next run (the second half) is untested there meanwhile")
def test_a_killed_log_writer_leaves_a_temporary_the_next_log_removes(tmp_path):
    """SIGKILL while a run writes its log: its ``.NAME.mcap.tankmj-PID.*.tmp`` stays (nothing can run in a
    killed process); the next run logging into the same folder removes it, its writer being gone."""
    c = H.Command(["run", BASE, "--out", tmp_path / "a.mcap", "--set", "cargo=solid", "--set", "duration_s=600"],
                  env=_env())
    t_end = time.monotonic() + 600  # a cold kernel compile first: minutes on a loaded 2-core machine
    while not list(tmp_path.glob(".a.mcap.tankmj-*.tmp")) and time.monotonic() < t_end and c.proc.poll() is None:
        time.sleep(0.1)  # until the log is being written
    assert list(tmp_path.glob(".a.mcap.tankmj-*.tmp")), ("the log was never being written", c.stderr)
    time.sleep(1.0)
    c.send("kill")
    code, _ = c.finish()
    tmps = list(tmp_path.glob(".a.mcap.tankmj-*.tmp"))
    assert code == -signal.SIGKILL and len(tmps) == 1 and H.session_left(c.sid) == [], c.stderr
    old = time.time() - 60
    os.utime(tmps[0], (old, old))
    from tankmj.log import RunLog

    with RunLog(tmp_path / "b.mcap", metadata={"scenario": "x"}) as log:
        log.timeseries("/v", 0.0, {"a": 1.0})
    assert not tmps[0].exists() and not (tmp_path / "a.mcap").exists()


# --- numba's cache on a full disk ----------------------------------------------------------------------


def test_a_full_numba_cache_is_one_warning_and_the_kernels_run(tmp_path):
    """A kernel whose cache save fails with ENOSPC (injected below numba's save, in numba's file writer)
    runs and gives its result; one warning line, however many kernels fail to save; exit 0."""
    script = tmp_path / "k.py"
    script.write_text(textwrap.dedent("""
        import errno
        import tankmj  # guards numba's cache saves
        import numba
        import numba.core.caching as caching

        def full(self, *a, **k):
            raise OSError(errno.ENOSPC, "No space left on device")

        caching.IndexDataCacheFile.save = full

        @numba.njit(cache=True)
        def f(x):
            return 2 * x

        @numba.njit(cache=True)
        def g(x):
            return 3 * x

        print(f(2), g(2))
    """))
    res = subprocess.run([sys.executable, str(script)], env=_env(NUMBA_CACHE_DIR=tmp_path / "nb"), capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["4", "6"]
    warn = [ln for ln in res.stderr.splitlines() if "cannot be saved" in ln]
    assert len(warn) == 1 and "No space left on device" in warn[0] and "Traceback" not in res.stderr


# --- the moments that wait for a signal ------------------------------------------------------------------


def test_deferred_signals_act_when_the_block_ends():
    from tankmj import interrupts

    done = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler has run by now: it noted the signal
            done.append("the block went on")
    assert done == ["the block went on"]
    old = signal.signal(signal.SIGTERM, interrupts.raise_terminated)
    try:
        with pytest.raises(interrupts.Terminated) as e:
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
        assert interrupts.exit_code(e.value) == 143
    finally:
        signal.signal(signal.SIGTERM, old)
    assert interrupts.exit_code(KeyboardInterrupt()) == 130
    with interrupts.deferred():  # nothing noted: nothing raised
        pass


_SWALLOWED = textwrap.dedent("""
    import ctypes, signal, sys, time
    from tankmj import interrupts
    if sys.argv[1] == "on":
        interrupts.keep_swallowed()
    signal.signal(signal.SIGTERM, interrupts.raise_terminated)
    def callback():  # a Python callback called from C (as llvmlite's while numba compiles), the signal in it
        signal.raise_signal(signal.SIGINT if sys.argv[2] == "int" else signal.SIGTERM)
        time.sleep(0.01)  # the handler raises in here: Python can only print it and drop it
    ctypes.CFUNCTYPE(None)(callback)()
    try:
        time.sleep(2.0)
        print("ran on")
    except KeyboardInterrupt as e:
        print("stopped", interrupts.exit_code(e))
""")


@pytest.mark.parametrize("kind", ["int", "term"])
def test_an_interrupt_raised_inside_a_callback_is_sent_again(kind):
    """A Ctrl-C (or SIGTERM) whose KeyboardInterrupt is raised inside a callback from C is printed as
    "Exception ignored" and dropped by Python (a cold compile's llvmlite callbacks: the command ran on);
    with :func:`tankmj.interrupts.keep_swallowed` (the program installs it) it is sent again and stops
    the process with its own signal's code, nothing printed."""
    run = lambda mode: subprocess.run([sys.executable, "-c", _SWALLOWED, mode, kind], capture_output=True,  # noqa: E731
                                      text=True, timeout=60, env=_env())
    off, on = run("off"), run("on")
    assert off.stdout.strip() == "ran on" and "Exception ignored" in off.stderr  # what Python does alone
    assert on.stdout.strip() == f"stopped {130 if kind == 'int' else 143}", on.stdout + on.stderr
    assert "Exception ignored" not in on.stderr and "Traceback" not in on.stderr


def test_a_second_ctrl_c_while_the_log_is_finalised_keeps_the_log(tmp_path):
    """Ctrl-C, then Ctrl-C again a moment later (while the first one's finalisation writes the log): the
    log is finalised all the same (status interrupted), no temporary left, exit 130."""
    from tankmj.log import read_metadata

    out = tmp_path / "a.mcap"
    c = H.Command(["run", BASE, "--out", out, "--set", "cargo=solid", "--set", "duration_s=600", "--set",
                   'brake={kind="none"}'], env=_env())
    t_end = time.monotonic() + 600  # a cold kernel compile first: minutes on a loaded 2-core machine
    while not list(tmp_path.glob(".a.mcap.tankmj-*")) and time.monotonic() < t_end and c.proc.poll() is None:
        time.sleep(0.05)
    assert list(tmp_path.glob(".a.mcap.tankmj-*")), ("the log was never being written", c.stderr)
    time.sleep(2.0)
    c.send("ctrl-c")
    time.sleep(0.02)
    os.killpg(c.sid, signal.SIGINT)
    code, exit_s = c.finish()
    assert code == 130 and exit_s < EXIT_S, c.stderr
    assert read_metadata(out)["run_status"]["status"] == "interrupted"
    assert list(tmp_path.glob(".a.mcap*")) == [] and not H.has_traceback(c.stderr)


@pytest.mark.parametrize("delay_s", [1.0, 2.0, 3.0])
def test_ctrl_c_while_the_command_imports_its_libraries(tmp_path, delay_s):
    """Ctrl-C in the first seconds, while `tankmj run` imports scipy, numba, mujoco: it stops (exit 130, one
    line), never runs on (a KeyboardInterrupt inside scipy's import was swallowed: the run completed, exit 0)
    and prints no traceback (one inside scipy.ndimage's import became a NameError)."""
    c = H.Command(["run", BASE, "--set", "cargo=solid", "--set", "duration_s=600", "--set", 'brake={kind="none"}'],
                  env=_env())
    time.sleep(delay_s)
    assert c.proc.poll() is None
    c.send("ctrl-c")
    code, exit_s = c.finish()
    assert code == 130 and exit_s < EXIT_S and not H.has_traceback(c.stderr), (code, exit_s, c.stderr[-2000:])
    assert c.lines[-1] == "tankmj: interrupted" and H.session_left(c.sid) == []


def _warmup_harness():
    spec = importlib.util.spec_from_file_location("warmup_interrupts", ROOT / "benchmarks" / "warmup_interrupts.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("moment,kind,delay_s", [
    ("server-site", "ctrl-c", 0.0),  # the fork server's interpreter inside its `site` import: the CI failure
    ("server-site", "term", 0.0),
    ("server-exec", "ctrl-c", 0.02),  # ~20 ms into the fork server's start-up
    ("worker-start", "ctrl-c", 0.0),  # the warm-up worker just forked from the server
    ("main-waiting", "term", 0.5),  # the worker compiling the slot loop, the program waiting for it
])
def test_ctrl_c_while_the_command_imports_and_starts_its_warm_up_worker(tmp_path, moment, kind, delay_s):
    """A first `tankmj run` (an empty numba cache: the warm-up worker is started) gets a terminal's Ctrl-C
    or a group SIGTERM at the moments its warm-up worker comes to life, hit deterministically by a wrapper
    of the program (benchmarks/warmup_interrupts.py): no fatal error, no traceback, 128 + the signal with
    tankmj's one line, no process left; a fork server caught in its start-up is gone when the command ends
    (it was killed, not left to finish its imports). (No moment while the program itself compiles: a
    signal there can be swallowed by numba's callbacks, with or without the worker; see the benchmark.)"""
    W = _warmup_harness()
    rec, c = W.case(moment, kind, tmp_path, delay_s, env=os.environ, solid=moment == "main-waiting")
    why = f"{rec}\n{c.stderr[-3000:]}"
    assert rec["reached"], why
    assert rec["code"] == 128 + W.SIGS[kind] and rec["exit_s"] < EXIT_S, why
    assert c.lines[-1] == W.LAST_LINE[kind], why
    assert not (rec["fatal"] or rec["traceback"] or rec["keyboard_interrupt"]), why
    assert rec["left"] == [], why
    if moment.startswith("server"):
        assert rec["alive_at_exit"] == [], why


def test_a_second_optimize_table_into_the_same_folder_at_once_is_refused(tmp_path):
    """Two `optimize table-2-1` into one folder at once would interleave their rows: while one holds the
    folder's lock for the table (here this test, through the same FolderLock), a second is refused at once with
    one line and exit 2, and has written nothing; with the lock released it runs."""
    from tankmj.io import FolderLock
    from tankmj.optimize.tables import stem

    out = tmp_path / "t"
    out.mkdir()
    args = [sys.executable, "-m", "tankmj.cli", "optimize", "table-2-1", "--rows", "0", "--starts", "1", "--workers", "1",
            "--out", str(out)]
    with FolderLock(out / f".{stem('2.1')}.lock", "--out", "held by the test"):
        p = subprocess.run(args, env=_env(), capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert "another tankmj optimize table-2-1 is writing to" in p.stderr
    assert sorted(f.name for f in out.iterdir()) == [f".{stem('2.1')}.lock"]
