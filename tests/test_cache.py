"""The persistent liquid-table cache (tankmj.liquid.cache), the cache folder (tankmj.paths), numba's cache folder."""

import json
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import tankmj
from tankmj import paths
from tankmj.liquid import cache
from tankmj.liquid.solve import LiquidSolver
from tankmj.liquid.table import LiquidTable
from tankmj.tank.configs import config, design_from_dict

ROOT = Path(__file__).resolve().parent.parent
PKG = Path(tankmj.__file__).resolve().parent
CHEAP = dict(n_check=20, max_nodes=24, tol_cg_m=4e-3, tol_inertia_rel=2e-2)  # a quick build (~1 s)


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("TANKMJ_CACHE_DIR", str(tmp_path / "c"))
    monkeypatch.delenv("TANKMJ_NO_CACHE", raising=False)
    return tmp_path / "c"


def _env(**kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for k, v in kw.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = str(v)
    return env


def _forces(n=400, seed=3):
    rng = np.random.default_rng(seed)
    f = np.c_[rng.uniform(-1.4, 1.4, n), rng.uniform(-1.4, 1.4, n), -rng.uniform(0.6, 1.2, n)]
    return np.vstack([f, [[0.0, 0.0, -1.0], [0.0, -0.0, -1.0], [1.0, 1.0, -1.0], [-5.0, 3.0, -1.0]]])


def _key(tank="T3", density=1000.0, fill=0.5, **settings):
    return cache.table_key(LiquidSolver(config(tank) if isinstance(tank, str) else tank, density), fill, **settings)


def _tank(L=14.63, name="d"):
    inf = float("inf")  # the conventional cylinder (T3's radii) of length L
    return design_from_dict({"longitudinal": {"H_m": 2.04, "L_m": L, "R1_m": inf, "R2_m": inf, "R3_m": inf,
                                              "R4_m": inf, "R5_m": inf}}, name=name)


# --- the folder ---------------------------------------------------------------------------------


def test_cache_dir_precedence(monkeypatch, tmp_path):
    monkeypatch.setenv("TANKMJ_CACHE_DIR", str(tmp_path / "own"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert paths.cache_dir("tables") == tmp_path / "own" / "tables"
    monkeypatch.delenv("TANKMJ_CACHE_DIR")
    assert paths.cache_dir("numba") == tmp_path / "xdg" / "tankmj" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")
    assert paths.cache_dir("tables") == Path.home() / ".cache" / "tankmj" / "tables"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert paths.cache_dir("tables") == Path.home() / ".cache" / "tankmj" / "tables"
    with pytest.raises(ValueError):
        paths.cache_dir("../x")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TANKMJ_CACHE_DIR", "rel")
    assert paths.cache_dir("tables") == tmp_path / "rel" / "tables"


def test_suite_cache_is_not_in_home(tankmj_cache_dir):
    assert Path(os.environ["TANKMJ_CACHE_DIR"]) == tankmj_cache_dir
    assert not str(tankmj_cache_dir).startswith(str(Path.home() / ".cache"))


# --- the key ------------------------------------------------------------------------------------


def test_key_changes_with_every_input_and_only_then(monkeypatch):
    base = _key()
    assert _key() == base  # a new solver, the same inputs
    assert _key(p_max=1) == base and _key(seed=0, n_check=200) == base  # the defaults, spelled out
    changed = [_key(fill=0.5000001), _key(density=1000.001), _key(tank="T1"), _key(p_max=0.9), _key(q_max=0.9),
               _key(tol_cg_m=3e-4), _key(tol_inertia_rel=1e-3), _key(n_check=201), _key(max_nodes=81), _key(seed=1),
               _key(tank=_tank(L=14.64))]
    assert len({base, *changed}) == len(changed) + 1
    assert cache.table_key(LiquidSolver(config("T3"), 1000.0, n_gauss=16), 0.5) != base
    # the shape counts, not the name or where the tank came from
    assert _key(tank=_tank(name="one")) == _key(tank=_tank(name="two"))
    with pytest.raises(tankmj.errors.TankmjError, match="unknown"):
        _key(nodes=3)
    # a change of the solver's or the table's code is another key
    monkeypatch.setattr(cache, "code_version", lambda: {"version": tankmj.__version__, "source_hash": "edited"})
    assert _key() != base


def test_key_stable_in_a_new_process():
    code = ("from tankmj.liquid import cache; from tankmj.liquid.solve import LiquidSolver; "
            "from tankmj.tank.configs import config; "
            "print(cache.table_key(LiquidSolver(config('T3'), 1000.0), 0.5), config('T5').geometry_hash)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [_key(), config("T5").geometry_hash]


def test_code_version_hashes_the_solver_table_and_tank_sources():
    v = cache.code_version()
    assert v["version"] == tankmj.__version__ and len(v["source_hash"]) == 16


# --- entries ------------------------------------------------------------------------------------


def _assert_same_table(a: LiquidTable, b: LiquidTable, same_build=True):
    """Lookups bit-identical, same arrays and summary (``same_build`` False: two builds, build_s differs)."""
    for f in _forces():
        assert np.array_equal(a.lookup(*f), b.lookup(*f))  # bit-identical
        n1, z1 = a.free_surface(*f)
        n2, z2 = b.free_surface(*f)
        assert np.array_equal(n1, n2) and z1 == z2
    assert np.array_equal(a.lookup_many(_forces()), b.lookup_many(_forces()))
    for x, y in zip(a.arrays(), b.arrays()):
        assert np.array_equal(x, y)
    sa, sb = a.summary(), b.summary()
    if not same_build:
        sa.pop("build_s"), sb.pop("build_s")
    assert sa == sb
    assert a.settings == b.settings and a.mass_kg == b.mass_kg and np.array_equal(a.static_cg_m, b.static_cg_m)
    assert (a.p_max, a.q_max, a.fill, a.density) == (b.p_max, b.q_max, b.fill, b.density)


def test_round_trip_is_bit_identical(cache_dir):
    solver = LiquidSolver(config("T3"))
    built = cache.get_table(solver, 0.5, **CHEAP)
    assert cache.is_cached(solver, 0.5, **CHEAP)
    t0 = time.perf_counter()
    loaded = cache.get_table(LiquidSolver(config("T3")), 0.5, on_build=lambda: pytest.fail("built again"), **CHEAP)
    assert time.perf_counter() - t0 < 0.5 * built.build_s
    assert loaded is not built
    _assert_same_table(built, loaded)
    a = loaded.arrays()
    assert a.C.shape == (len(a.P) - 1, len(a.Q) - 1, 16, 10) and a.C.flags.c_contiguous
    assert np.array_equal(a.iP, 1 / np.diff(a.P)) and a.p_max == loaded.p_max
    files = sorted(p.name for p in (cache_dir / "tables").iterdir())
    assert len(files) == 2 and files[0].endswith(".json") and files[1].endswith(".npz")


def test_no_cache_env_builds_and_writes_nothing(cache_dir, monkeypatch):
    monkeypatch.setenv("TANKMJ_NO_CACHE", "1")
    assert not cache.enabled()
    calls = []
    t = cache.get_table(LiquidSolver(config("T3")), 0.5, on_build=lambda: calls.append(1), **CHEAP)
    assert calls == [1] and t.n_solves > 0 and not cache_dir.exists()
    monkeypatch.setenv("TANKMJ_NO_CACHE", "0")
    assert cache.enabled()


@pytest.mark.parametrize("damage", ["garbage_npz", "truncated_npz", "bad_json", "other_arrays", "empty_json"])
def test_corrupt_entry_is_rebuilt(cache_dir, damage):
    solver = LiquidSolver(config("T3"))
    good = cache.get_table(solver, 0.5, **CHEAP)
    key = cache.table_key(solver, 0.5, **CHEAP)
    npz, js = cache_dir / "tables" / f"{key}.npz", cache_dir / "tables" / f"{key}.json"
    if damage == "garbage_npz":
        npz.write_bytes(b"not a zip")
    elif damage == "truncated_npz":
        npz.write_bytes(npz.read_bytes()[:1000])
    elif damage == "bad_json":
        js.write_text("{")
    elif damage == "empty_json":
        js.write_text("")
    else:  # the npz of another table under this key
        other = cache.get_table(solver, 0.6, **CHEAP)
        npz.write_bytes((cache_dir / "tables" / f"{cache.table_key(solver, 0.6, **CHEAP)}.npz").read_bytes())
        assert other is not None
    with pytest.warns(cache.CacheWarning, match="rebuilding"):
        t = cache.get_table(solver, 0.5, **CHEAP)
    _assert_same_table(good, t, same_build=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = cache.get_table(solver, 0.5, on_build=lambda: pytest.fail("not overwritten"), **CHEAP)
    _assert_same_table(t, again)


def test_unwritable_cache_folder_warns_and_returns_the_table(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("TANKMJ_CACHE_DIR", str(blocker))
    with pytest.warns(cache.CacheWarning, match="not cached"):
        t = cache.get_table(LiquidSolver(config("T3")), 0.5, **CHEAP)
    assert t.max_cg_error_m <= CHEAP["tol_cg_m"]


def test_failed_write_leaves_no_temporary_file(cache_dir, monkeypatch):
    def boom(a, b):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cache.os, "replace", boom)
    with pytest.warns(cache.CacheWarning, match="No space left"):
        cache.get_table(LiquidSolver(config("T3")), 0.5, **CHEAP)
    assert list((cache_dir / "tables").iterdir()) == []


_WRITER = """
import sys, time
from tankmj.liquid import cache
from tankmj.liquid.solve import LiquidSolver
from tankmj.tank.configs import config
solver = LiquidSolver(config("T3"))
start = float(sys.argv[1])
while time.time() < start:
    time.sleep(0.005)
built = []
cache.get_table(solver, 0.5, on_build=lambda: built.append(1), n_check=20, max_nodes=24, tol_cg_m=4e-3, tol_inertia_rel=2e-2)
print("built" if built else "loaded")
"""


def test_concurrent_writers_both_end_with_a_valid_entry(cache_dir):
    script = cache_dir.parent / "writer.py"
    script.write_text(_WRITER)
    env = _env(TANKMJ_CACHE_DIR=cache_dir)
    # both import first (~1-2 s), then start building at the same instant, so their writes overlap
    start = time.time() + 6.0
    procs = [subprocess.Popen([sys.executable, str(script), str(start)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=180) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert "CacheWarning" not in err, err
    assert "built" in [o.strip() for o, _ in outs]  # (usually both: they start together)
    names = sorted(p.name for p in (cache_dir / "tables").iterdir())
    assert len(names) == 2 and not any(n.endswith(".tmp") for n in names)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t = cache.get_table(LiquidSolver(config("T3")), 0.5, on_build=lambda: pytest.fail("entry invalid"), **CHEAP)
    _assert_same_table(t, LiquidTable(LiquidSolver(config("T3")), 0.5, **CHEAP), same_build=False)


def test_prebuild_builds_the_missing_tables_once(cache_dir):
    specs = [("T3", 1000.0, 0.5), ("T3", 1000.0, 0.5), ("T3", 1000.0, 0.7), ("nope.toml", 1000.0, 0.5)]
    said = []
    out = cache.prebuild(specs, workers=2, say=said.append)
    assert (out["needed"], out["cached"], out["built"], out["failed"]) == (2, 0, 2, 1)
    assert any("nope.toml" in s for s in said)
    for fill in (0.5, 0.7):
        cache.get_table(LiquidSolver(config("T3"), 1000.0), fill, on_build=lambda: pytest.fail("not prebuilt"))
    again = cache.prebuild(specs[:3], workers=2)
    assert (again["needed"], again["cached"], again["built"]) == (2, 2, 0)


# --- the command ----------------------------------------------------------------------------------


def _cli(*args, **env):
    p = subprocess.run([sys.executable, "-m", "tankmj.cli", *args], capture_output=True, text=True, env=_env(**env),
                       timeout=120)
    return p.returncode, p.stdout, p.stderr


def test_cli_cache_info_and_clear(cache_dir):
    cache.get_table(LiquidSolver(config("T3")), 0.5, **CHEAP)
    (cache_dir / "tables" / "mine.txt").write_text("not the cache's")
    rc, out, err = _cli("cache", "info", TANKMJ_CACHE_DIR=cache_dir)
    assert rc == 0, err
    assert str(cache_dir / "tables") in out and "1 entry" in out
    rc, out, _ = _cli("cache", "info", "--verbose", TANKMJ_CACHE_DIR=cache_dir)
    assert rc == 0 and "T3" in out and "fill 0.500" in out
    rc, out, _ = _cli("cache", "info", "--json", TANKMJ_CACHE_DIR=cache_dir)
    d = json.loads(out)
    assert d["entries"] == 1 and d["bytes"] > 0 and d["tables"] == str(cache_dir / "tables")
    rc, out, _ = _cli("cache", "clear", TANKMJ_CACHE_DIR=cache_dir)
    assert rc == 0 and "removed 1 liquid-table entry" in out
    assert [p.name for p in (cache_dir / "tables").iterdir()] == ["mine.txt"]  # others' files stay
    rc, out, _ = _cli("cache", "info", TANKMJ_CACHE_DIR=cache_dir)
    assert rc == 0 and "0 entries" in out


def test_cli_cache_errors_are_one_line_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for args in (("cache",), ("cache", "info"), ("cache", "purge")):
        rc, out, err = _cli(*args, TANKMJ_CACHE_DIR=blocker if args == ("cache", "info") else tmp_path)
        assert rc == 2 and err.count("\n") == 1 and err.startswith("tankmj: error:"), (args, err)


# --- numba's cache folder ---------------------------------------------------------------------------


def test_numba_cache_lands_in_the_user_cache_not_the_package(tmp_path):
    start = time.time()
    code = ("import os, numpy as np; import tankmj.vehicle.liquid_step as K; "
            "print(os.environ['NUMBA_CACHE_DIR']); q = np.zeros(4); K.mat2quat(np.eye(3), q); print(q)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env=_env(TANKMJ_CACHE_DIR=tmp_path, NUMBA_CACHE_DIR=None))
    assert p.returncode == 0, p.stderr
    folder = Path(p.stdout.split()[0])  # numba/<hash of the package's sources>: an edit gets a fresh cache
    assert folder.parent == tmp_path / "numba" and len(folder.name) == 16
    written = [f for f in (tmp_path / "numba").rglob("*") if f.suffix in (".nbi", ".nbc")]
    assert any("mat2quat" in f.name for f in written)
    fresh = [f for f in PKG.rglob("*") if f.suffix in (".nbi", ".nbc") and f.stat().st_mtime >= start - 1]
    assert fresh == []
    # a folder the user chose is kept
    p = subprocess.run([sys.executable, "-c", "import os, tankmj; print(os.environ['NUMBA_CACHE_DIR'])"],
                       capture_output=True, text=True, timeout=60,
                       env=_env(TANKMJ_CACHE_DIR=tmp_path, NUMBA_CACHE_DIR=tmp_path / "mine"))
    assert p.stdout.strip() == str(tmp_path / "mine")


_KERNEL_STATS = ("import json, os, numpy as np; import tankmj.vehicle.liquid_step as K; q = np.zeros(4); "
                 "K.mat2quat(np.eye(3), q); s = K.mat2quat.stats; print(json.dumps([K.__file__, "
                 "os.environ['NUMBA_CACHE_DIR'], sum(s.cache_hits.values()), sum(s.cache_misses.values())]))")


def _copy_package(to: Path) -> Path:
    import shutil

    shutil.copytree(PKG, to / "tankmj", ignore=shutil.ignore_patterns("__pycache__", "_kernels"))
    return to


def _kernel_stats(pythonpath: Path, **env):
    p = subprocess.run([sys.executable, "-c", _KERNEL_STATS], capture_output=True, text=True, timeout=300,
                       env=dict(_env(**env), PYTHONPATH=str(pythonpath)), cwd=pythonpath)  # not the checkout's
    assert p.returncode == 0, p.stderr
    file, folder, hits, misses = json.loads(p.stdout)  # numba's counts of loads from its cache and compiles
    return Path(file), Path(folder), hits, misses


def test_kernels_are_cached_by_their_place_in_the_package_not_its_path(tmp_path):
    # two installs of the same sources at two paths share numba's cache: what one compiled the other loads
    a, b = _copy_package(tmp_path / "a"), _copy_package(tmp_path / "b")
    nb = tmp_path / "nb"
    file, folder, hits, misses = _kernel_stats(a, NUMBA_CACHE_DIR=nb)
    assert file.is_relative_to(a) and misses == 1 and hits == 0  # compiled
    assert list((nb / "tankmj" / "vehicle").glob("liquid_step.mat2quat-*.nbi")), sorted(nb.rglob("*"))
    file, folder, hits, misses = _kernel_stats(b, NUMBA_CACHE_DIR=nb)
    assert file.is_relative_to(b) and hits == 1 and misses == 0  # loaded, not compiled
    # an edit of the file is a miss (numba's own check of the source's content stays)
    f = b / "tankmj" / "vehicle" / "liquid_step.py"
    f.write_text(f.read_text() + "\n# edited\n")
    _, _, hits, misses = _kernel_stats(b, NUMBA_CACHE_DIR=nb)
    assert hits == 0 and misses == 1
    # a function outside the package is cached where numba puts it (its own locator)
    mod = tmp_path / "mine.py"
    mod.write_text("from numba import njit\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    p = subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); import tankmj, mine; "
                        "print(mine.f(1))", str(tmp_path)], capture_output=True, text=True, timeout=120,
                       env=_env(NUMBA_CACHE_DIR=nb), cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.strip() == "2", p.stderr
    assert not list((nb / "tankmj").rglob("mine*")) and list(nb.rglob("mine.f-*.nbi"))


def test_an_install_seeds_the_users_cache_with_the_kernels_its_build_compiled(tmp_path):
    # an install's wheel ships numba's cache as tankmj/_kernels (setup.py): its first import copies them into
    # the user's folder, once, and the kernel loads instead of compiling
    built, inst = _copy_package(tmp_path / "built"), _copy_package(tmp_path / "site")
    _kernel_stats(built, NUMBA_CACHE_DIR=tmp_path / "wheel_kernels")  # what the build's precompile does
    import shutil

    shutil.copytree(tmp_path / "wheel_kernels", inst / "tankmj" / "_kernels")
    file, folder, hits, misses = _kernel_stats(inst, TANKMJ_CACHE_DIR=tmp_path / "user", NUMBA_CACHE_DIR=None)
    assert folder.parent == tmp_path / "user" / "numba" and hits == 1 and misses == 0, (hits, misses)
    marker = folder / tankmj._numba_cache.SEEDED
    assert marker.is_file()
    # once: a kernel removed from the user's folder is not copied again (it compiles and is saved there)
    for f in (folder / "tankmj" / "vehicle").glob("liquid_step.mat2quat-*"):
        f.unlink()
    _, _, hits, misses = _kernel_stats(inst, TANKMJ_CACHE_DIR=tmp_path / "user", NUMBA_CACHE_DIR=None)
    assert hits == 0 and misses == 1
    # a folder the user chose is theirs: nothing is copied into it
    _, _, hits, misses = _kernel_stats(inst, TANKMJ_CACHE_DIR=tmp_path / "user", NUMBA_CACHE_DIR=tmp_path / "mine")
    assert misses == 1 and not (tmp_path / "mine" / tankmj._numba_cache.SEEDED).exists()


def test_sweep_prebuilds_its_distinct_tables_before_the_runs(tmp_path, monkeypatch):
    from tankmj.sweep import run_sweep

    seen = {}

    class Stop(Exception):
        pass

    def fake(specs, workers, mp_context=None, say=None):
        seen.update(specs=list(specs), workers=workers)
        raise Stop  # the runs would come next

    monkeypatch.setattr(cache, "prebuild", fake)
    with pytest.raises(Stop):
        run_sweep(ROOT / "scenarios" / "sweeps" / "smoke.toml", tmp_path / "out", workers=2, progress=False)
    # 4 runs (fill 0.4, 0.6 x liquid, solid): the specs name the tank, density and fill of each
    assert seen["workers"] == 2 and len(seen["specs"]) == 4
    assert {(t, f) for t, _, f in seen["specs"]} == {("T3", 0.4), ("T3", 0.6)}


# --- kernels compiled ahead of use (tankmj.precompile, setup.py, tankmj cache build) ---------------------


def test_the_precompiled_first_uses_are_real_commands_on_the_repositorys_scenarios(tmp_path):
    # each first use the install compiles is a command the program accepts, on a scenario the repository has
    from tankmj import cli, precompile

    parser = cli._build_parser()
    names = set()
    for use in precompile.USES:
        argv = [a.format(scenarios=ROOT / "scenarios", out=tmp_path) for a in use.argv]
        for a in argv:
            if a.endswith(".toml"):
                assert Path(a).is_file(), (use.name, a)
        ns = parser.parse_args(argv)
        names.add(ns.cmd)
    # the main job first (alone: its warm-up worker uses the second core), and every kind of first use
    assert precompile.USES[0].argv[:2] == ("run", "{scenarios}/thesis/case4_T3.toml")
    assert {"run", "tank", "slosh", "sweep"} <= names


def test_cache_build_needs_the_repositorys_scenarios(tmp_path):
    rc, out, err = _cli("cache", "build", "--scenarios", str(tmp_path), TANKMJ_CACHE_DIR=tmp_path)
    assert rc == 2 and err.count("\n") == 1 and "cache build: --scenarios" in err and "thesis/case4_T3.toml" in err, err


def test_the_build_backend_asks_for_the_dependencies_only_when_it_compiles(monkeypatch):
    import importlib.util
    import tomllib

    spec = importlib.util.spec_from_file_location("tankmj_backend", ROOT / "_build" / "tankmj_backend.py")
    backend = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(backend)
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    # setuptools' own answer (it runs setup.py) stands for itself here
    monkeypatch.setattr(backend._setuptools, "get_requires_for_build_wheel", lambda config_settings=None: ["wheel"])
    monkeypatch.setenv(backend.ENV, "1")
    assert set(deps) <= set(backend.get_requires_for_build_wheel())
    monkeypatch.setenv(backend.ENV, "0")
    assert backend.get_requires_for_build_wheel() == ["wheel"]
