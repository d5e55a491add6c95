"""The slot loop compiled in a worker process while the run is built (tankmj.warmup): the worker's stand-in
vehicle (solid cargo, no table) gives the slot loop the same argument types as the run it stands in for (else
the worker would compile something the run cannot use), the cache check tells a compiled signature from one
not compiled, and the wait waits for a worker compiling the run's types only, is never stuck on a dead one
and leaves no process behind."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from tankmj import procs, warmup
from tankmj.sim.build import build, mode_records
from tankmj.sim.kernel.loop import slot_loop
from tankmj.sim.scenario import load_scenario
from tankmj.sim.slots import Slots

SCEN = Path(__file__).resolve().parents[1] / "scenarios"


def _run_signature(scn, wheel_poses):
    """The slot loop's argument types for the run of ``scn`` as the runner makes them (the built run's
    vehicle with its liquid table)."""
    b = build(scn)
    sl = Slots([b.vehicle], mode_records(scn), nthread=1)
    rec, picks = sl.records(10, wheel_poses)
    try:
        return warmup.signature(slot_loop, sl.arguments(50, 250, 5, rec, picks))
    finally:
        sl.close()


@pytest.mark.parametrize("overrides, wheel_poses", [
    ([], True),  # the static run (T3 half full, the thesis vehicle), logged
    ([], False),
    (["vehicle=tri_axle_tank_semitrailer", "tank=T1"], True),  # another axle count and tank
    # slosh in three compartments (the compartments' table and six mode solves: slow)
    pytest.param(["liquid_model=slosh", "tank=docs/examples/T3_three_compartments.toml", "fill=[0.3, 0.8, 0.5]"], True,
                 marks=pytest.mark.slow),
])
def test_the_stand_in_gives_the_runs_signature(overrides, wheel_poses):
    try:
        scn = load_scenario(SCEN / "static.toml", overrides)
    except Exception as e:  # pragma: no cover - a scenario key renamed: say which
        pytest.fail(f"static.toml with {overrides}: {e}")
    sl, args = warmup.stand_in(warmup.job_of(scn, wheel_poses))
    sl.close()
    assert warmup.signature(slot_loop, args) == _run_signature(scn, wheel_poses)


def test_the_signature_sees_what_the_cargo_could_change():
    # (the check above is not vacuous: a table array of another layout or dtype than the stand-in's empty
    # table, as a liquid table could give, is another signature, which the worker would compile for nothing)
    scn = load_scenario(SCEN / "static.toml")
    sl, args = warmup.stand_in(warmup.job_of(scn, True))
    sl.close()
    base = warmup.signature(slot_loop, args)
    K = args[4]
    for tables in (K.tables._replace(coef=np.asfortranarray(K.tables.coef)),
                   K.tables._replace(n_p=K.tables.n_p.astype(np.int32))):
        other = args[:4] + (K._replace(tables=tables),) + args[5:]
        assert warmup.signature(slot_loop, other) != base


def test_cached_tells_a_compiled_signature_from_one_not_compiled(tmp_path, monkeypatch):
    # a cached function of its own module file; numba's cache folder as the suite set it
    mod = tmp_path / "warmup_probe_mod.py"
    mod.write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def f(x):
            return x + 1.0
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    m = importlib.import_module("warmup_probe_mod")
    sig = warmup.signature(m.f, (np.zeros(3),))
    assert warmup.cached(m.f, sig) is False
    m.f.compile(sig)
    assert warmup.cached(m.f, sig) is True  # loaded here
    del sys.modules["warmup_probe_mod"]
    m2 = importlib.import_module("warmup_probe_mod")  # a fresh dispatcher: nothing loaded, in the cache
    assert not m2.f.overloads
    assert warmup.cached(m2.f, sig) is True
    assert warmup.cached(m2.f, warmup.signature(m2.f, (1.0,))) is False
    del sys.modules["warmup_probe_mod"]


def _sleeper(job):
    time.sleep(job)
    return {"sig": "slept", "cpu_s": 0.0}


def _pending(sig, seconds):
    w = procs.Worker(procs.context(), _sleeper)
    w.send(seconds)
    warmup._pending = warmup._Pending(sig, w)
    return w


def _probe():
    from numba import njit

    @njit
    def g(x):
        return x

    return g


def test_wait_waits_for_a_worker_compiling_the_runs_types():
    g = _probe()
    args = (np.zeros(2),)
    w = _pending(warmup.signature(g, args), 1.5)
    t0 = time.monotonic()
    n = len(warmup.finished())
    warmup.wait(g, args)
    assert time.monotonic() - t0 >= 1.0  # it waited for the worker's answer
    assert warmup.finished()[n:] == [{"sig": "slept", "cpu_s": 0.0}]
    assert not w.proc.is_alive()
    warmup.wait(g, args)  # nothing pending: at once


def test_wait_does_not_wait_for_other_types_nor_a_dead_worker():
    g = _probe()
    w = _pending(warmup.signature(g, (1.0,)), 60)
    t0 = time.monotonic()
    warmup.wait(g, (np.zeros(2),))  # another signature: the worker is of no use, stopped
    assert time.monotonic() - t0 < 10
    assert not w.proc.is_alive()
    args = (np.zeros(2),)
    w = _pending(warmup.signature(g, args), 60)
    os.kill(w.proc.pid, 9)
    t0 = time.monotonic()
    warmup.wait(g, args)  # died: not waited for
    assert time.monotonic() - t0 < 10
    w = _pending(warmup.signature(g, args), 60)
    warmup.stop()
    assert not w.proc.is_alive()


def test_enabled_only_where_asked(monkeypatch):
    """Off with 0 (and its spellings); "always" anywhere; otherwise only in the program's own process (a
    compile notice armed), so not under pytest, which has none."""
    from tankmj import compilenote

    for off in ("0", "off", "No", " false "):
        monkeypatch.setenv(warmup.ENV, off)
        assert not warmup.enabled()
    monkeypatch.setenv(warmup.ENV, "always")
    assert warmup.enabled()
    assert compilenote.armed() is None  # (under pytest: no notice, so no worker by default)
    for default in ("1", ""):
        monkeypatch.setenv(warmup.ENV, default)
        assert not warmup.enabled()
    monkeypatch.delenv(warmup.ENV)
    assert not warmup.enabled()


def test_on_by_default_in_the_program_off_with_0(tmp_path):
    """In a process set up as the ``tankmj`` program is (the compile notice armed before numba's import,
    :func:`tankmj.cli.entry`): on without the variable and with 1, off with 0; in a pool's worker (a
    multiprocessing child) off whatever it says but "always"."""
    code = textwrap.dedent("""
        import json, os
        import multiprocessing as mp
        from tankmj import compilenote, warmup

        def child(q):
            os.environ.pop(warmup.ENV, None)
            q.put(warmup.enabled())

        if __name__ == "__main__":
            compilenote.install_on_numba_import()
            got = {}
            for v in (None, "1", "0"):
                if v is None:
                    os.environ.pop(warmup.ENV, None)
                else:
                    os.environ[warmup.ENV] = v
                got[str(v)] = warmup.enabled()
            ctx = mp.get_context("spawn")
            q = ctx.Queue()
            p = ctx.Process(target=child, args=(q,))
            p.start()
            got["worker"] = q.get(timeout=120)
            p.join(30)
            print(json.dumps(got))
    """)
    script = tmp_path / "probe_enabled.py"  # (a file: a spawned child imports the main module again)
    script.write_text(code)
    env = {k: v for k, v in os.environ.items() if k != warmup.ENV}
    p = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert got == {"None": (os.cpu_count() or 1) >= 2, "1": (os.cpu_count() or 1) >= 2, "0": False, "worker": False}


def test_a_program_that_ends_before_the_run_leaves_no_worker(tmp_path):
    # a cold cache (an empty numba cache folder): start() hands the slot loop to a worker; the program then
    # ends (as on a bad input found while building the run) at once, with the worker gone
    code = textwrap.dedent(f"""
        import sys, time
        from tankmj import warmup
        from tankmj.sim.scenario import load_scenario
        started = warmup.start(load_scenario({str(SCEN / "static.toml")!r}), wheel_poses=True)
        print(started, warmup._pending.worker.proc.pid if started else 0, flush=True)
        sys.exit(2)
    """)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), warmup.ENV: "always"}
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    took = time.monotonic() - t0
    assert p.returncode == 2, p.stderr
    started, pid = p.stdout.split()
    assert started == "True"
    deadline = time.monotonic() + 10
    while _alive(int(pid)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(int(pid))
    assert took < 60  # (the slot loop's cold compile alone is minutes here: it was not waited for)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_one_worker_at_a_time(monkeypatch):
    # a second start (another group of a batch) while a worker compiles: none more (the one pending is the
    # one the exit handler stops)
    monkeypatch.setenv(warmup.ENV, "always")
    w = _pending(("another",), 60)
    try:
        assert warmup.start(load_scenario(SCEN / "static.toml")) is False
        assert warmup._pending.worker is w
    finally:
        warmup.stop()
    assert not w.proc.is_alive()
