"""Session setup: the suite's caches stay out of the user's home.

Set at configure time, before any test module imports tankmj (which fixes numba's
cache folder at its import): the liquid-table cache (``TANKMJ_CACHE_DIR``) is a
fresh temporary folder per session, removed at the end; numba's compiled kernels
go to pytest's own cache folder (kept between sessions: a recompile costs ~7 s)
unless the user set ``NUMBA_CACHE_DIR``; a fresh one starts from the kernels of
tankmj's own folder for these sources (an install's, README line 1).
"""

import os
import shutil
import signal
import tempfile
from pathlib import Path

import pytest


@pytest.hookimpl(trylast=True)
def pytest_configure(config):
    # Ctrl-C as a terminal has it: a shell without job control starts a background command (`pytest &` in a
    # script) with SIGINT ignored, and every command a test starts would inherit that and ignore the
    # interrupts the tests send it
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    # tankmj's own folder for these sources (importing tankmj names it, numba is not imported yet): the kernels
    # README line 1's install compiled, or the commands run since
    from tankmj import _numba_cache

    home = os.environ["NUMBA_CACHE_DIR"]
    root = Path(tempfile.mkdtemp(prefix="tankmj-test-cache-"))
    config._tankmj_cache_dir = root
    os.environ["TANKMJ_CACHE_DIR"] = str(root)
    if not chosen:
        cache = getattr(config, "cache", None)
        folder = cache.mkdir("tankmj-numba") if cache is not None else root / "numba"
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
        _numba_cache.seed(str(folder), home)  # a fresh folder starts from them (copied in once)


def pytest_unconfigure(config):
    root = getattr(config, "_tankmj_cache_dir", None)
    if root is not None:
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="session")
def tankmj_cache_dir(pytestconfig) -> Path:
    """The session's cache root (``TANKMJ_CACHE_DIR``)."""
    return pytestconfig._tankmj_cache_dir


# --- the fast tier: `pytest -m "not slow"` for everyday work (under a minute); `.ci/run` runs everything ---
# Marked from measured durations (`pytest --durations=0`, 2-core machine): the modules that run vehicle
# simulations, sweeps, validation or FEM studies by the dozen, and the single tests above ~2 s elsewhere.
SLOW_MODULES = {
    "test_batch", "test_cache", "test_closedloop", "test_compartments", "test_liquid_body", "test_optimize", "test_slosh", "test_slosh_lagrange", "test_slosh_vehicle",
    "test_standard", "test_sweep", "test_sweep_faults", "test_validation", "test_vehicle_v2", "test_viewer",
}
SLOW_TESTS = (
    "test_run.py::test_thesis_scenario_summary_shows_the_printed_values",
    "test_run.py::test_braking_with_liquid_moves_little_with_the_time_step",  # ~9 s: builds the T5 table
    "test_liquid.py::test_table_against_exact_solves", "test_liquid.py::test_against_cut_mesh",
    "test_report.py::test_report_peaks_are_the_runs_metrics", "test_report.py::test_compare_two_logs",
    "test_cli.py::test_loadshift_png_and_csv", "test_cli.py::test_readable_table_and_list",
    "test_report.py::test_report_writes_figures_and_summary",
    "test_log_bulk.py::test_free_surface_cut_of_the_liquid_tables",  # builds the compartment table
    "test_log_bulk.py::test_run_log_channels_and_counts_follow_the_rates[slosh]",
    "test_sweep_timeout.py::test_dask_",  # a LocalCluster each: 6-14 s
    "test_dask_cluster.py::test_a_worker_killed",  # a scheduler and two workers as processes, 40 s of runs: 40-60 s
    "test_slosh_compartments.py::test_three_compartments_lane_change_keeps_the_liquid_mass",
    "test_slosh_compartments.py::test_batch_with_mixed_mode_counts_agrees_with_serial",
    "test_slosh_compartments.py::test_the_log_has_each_compartments_modes",
    "test_slosh_compartments.py::test_a_sweep_with_slosh_in_compartments_batch_equals_serial",
    "test_fmu.py::test_slosh_response_", "test_fmu.py::test_runs_in_a_host_without_python",  # 5-10 s each
    "test_mesh_tank.py::test_a_vehicle_run_with_a_mesh_tank",  # a vehicle run with its own table
    # the potential-flow inertias: the finite-element cases with modes (1-6 s each); the closed forms stay fast
    "test_slosh_equivalent.py::test_partly_filled_circle", "test_slosh_equivalent.py::test_rectangle_equivalent_model",
    "test_slosh_equivalent.py::test_a_rotation_drives", "test_slosh_equivalent.py::test_full_rectangle_series",
    "test_slosh_equivalent.py::test_partly_filled_rectangle_three_surfaces[0.3]",
    # real signals to real commands (10-40 s each), a non-editable install (a pip build, then the kernels
    # compile for the installed path: minutes cold), worker pools and a killed run (5-10 s)
    "test_interrupts.py::test_optimize_", "test_interrupts.py::test_sweep_", "test_interrupts.py::test_validate_",
    "test_interrupts.py::test_installed_", "test_interrupts.py::test_workers_import_",
    "test_interrupts.py::test_imap_unordered_", "test_interrupts.py::test_a_killed_log_writer_",
    "test_interrupts.py::test_a_second_ctrl_c_", "test_interrupts.py::test_a_full_numba_cache_",
    "test_interrupts.py::test_ctrl_c_while_the_command_imports_", "test_interrupts.py::test_workers_compiling_",
    "test_first_contact.py::test_tankmj_slosh_prints_each_compartment",  # six FE solves in a subprocess, ~10 s
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        mod = item.path.stem
        node = f"{item.path.name}::{item.name}"
        if mod in SLOW_MODULES or node.startswith(SLOW_TESTS):
            item.add_marker(pytest.mark.slow)
