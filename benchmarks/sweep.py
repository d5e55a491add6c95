"""Sweep engines against each other on one sweep, and against a bare mj_step. Prints one JSON object.

    python benchmarks/sweep.py            # ~2-3 minutes on 2 cores

The sweep is scenarios/sweeps/case4_tanks_fills.toml (T1..T5 x fill 0.3, 0.5, 0.7: 15 case-4 runs of
2 s settling + 12 s, 14000 steps each), measured in this one process run:

- serial_us_per_sim_step: the sweep through `tankmj sweep --engine serial` (wall time over all the
  runs' steps, the liquid table builds included, as a user's serial sweep pays them);
  serial_loop_us_per_sim_step: the stepping loops alone;
- processes_us_per_sim_step: the same sweep through `tankmj sweep --engine processes` on all cores
  (wall time, process start-up and each worker's table builds included); processes_scaling =
  serial wall / processes wall (goal >= 1.7 on 2 cores);
- batch_us_per_sim_step_64 / _256: the batch engine (tankmj.sim.runner.run_many, compiled steps in parallel over the
  slots) stepping 64 and 256 variants (the 15 scenarios
  cycled, each with its own steer amplitude) together, loop time over nsim x steps (tables already
  built in this process); goal: at most 1.0x bare_us_per_step;
- bare_us_per_step: one bare mj_step of the same MJCF, no forces.

    python benchmarks/sweep.py --map      # the one-fifteenth thesis map, ~2-4 minutes on 2 cores

scenarios/sweeps/thesis_map_fifteenth.toml (T3 x 3 fills x 10 steers x 4 pressures = 120 runs, many of
which end early at a wheel lift-off): bare mj_step; `tankmj sweep --engine batch` on it from an empty
table cache (wall, tables built over the cores included); the batch loop on the same runs without slot
reuse (chunks of 64 stepped until their last run ends, as the engine did before) and with it (64 slots,
a finished run's slot takes the next run); per sim-step cost (loop time over the sim-steps the runs
needed; the best of two interleaved repetitions, wall and process CPU time) and its ratio to bare, the
mean number of simulations per global step; the full map's extrapolation (x 15: runs and tables).

    python benchmarks/sweep.py --exit-ramp   # the closed loop: 200 exit-ramp runs on the batch engine

200 runs of scenarios/standard/exit_ramp.toml (45..75 km/h x fills 0.3/0.5/0.7: the driver, the speed
controller and the road inside the compiled loop; the runs past the critical speed end at the lift-off):
the batch loop's time per sim-step against a bare mj_step (goal: at most 1.2x), and against the same 200
runs open loop (no road, no driver: the closed loop's own cost, the machine's load shared). The figure
is run 0's (the loop's time per sim-step when it ended: the last results not in it). Breakdown per kind
and repetition: main_thread_cpu_us_per_sim_step, the Python thread's CPU (the runs' builds, results and
metrics; it shares the 2 cores with the stepping threads) and whole_call_us_per_sim_step, run_many's
loop time with every result made, over the sim-steps. The closed loop's runs past the critical speed end
early, so their results are made while the others step (in the figure), the open loop's at the end (not).

    python benchmarks/sweep.py --memory   # peak memory of a 256-run batch, ~2-3 minutes

256 case-4 runs (the one-fifteenth map's runs cycled, 2 s + 12 s) through run_many, each configuration
in a fresh process: all 256 simulations in one batch with records for all of them (as before slot reuse)
against 64 slots whose records are summarized and released as each run ends; peak resident memory
(ru_maxrss) and the tracemalloc peak (numpy and Python allocations; MuJoCo's own are not in it).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import mujoco

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "scenarios" / "sweeps" / "case4_tanks_fills.toml"


def bare_us() -> float:
    m = mujoco.MjModel.from_xml_string((ROOT / "mjcf" / "tractor_semitrailer.xml").read_text())
    d = mujoco.MjData(m)
    for _ in range(500):
        mujoco.mj_step(m, d)
    n = 5000
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t0) / n * 1e6


def main():
    from tankmj.sim.runner import run_many
    from tankmj.sim.build import _TABLES
    from tankmj.sim.runner import run_one
    from tankmj.sim.scenario import scenario_from_dict
    from tankmj.sweep import load_sweep, plan, run_sweep

    sweep = load_sweep(SWEEP)
    jobs = plan(sweep)
    scns = [scenario_from_dict(j["data"], base_dir=j["base_dir"], name=j["name"]) for j in jobs]
    bare = bare_us()
    # warm-up: compile/load the numba kernels (not a table the sweep needs)
    run_one(scenario_from_dict({**jobs[0]["data"], "duration_s": 0.2, "settle_s": 0.1, "fill": 0.42},
                           base_dir=jobs[0]["base_dir"]))
    _TABLES.clear()
    # the stepping loops alone: the 15 runs in this process (tables built as they come)
    res = [run_one(s) for s in scns]
    steps = sum(r["timing"]["steps"] for r in res)
    loop = sum(r["timing"]["loop_s"] for r in res)
    # the same sweep through the sweep command, serial and on a process pool (tables built by each)
    out = Path(tempfile.mkdtemp())
    workers = os.cpu_count() or 1
    _TABLES.clear()  # the serial sweep builds its tables, as the process pool's workers do
    t0 = time.perf_counter()
    run_sweep(SWEEP, out / "s", engine="serial", progress=False)
    serial_wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_sweep(SWEEP, out / "p", engine="processes", workers=workers, progress=False)
    proc_wall = time.perf_counter() - t0
    shutil.rmtree(out, ignore_errors=True)
    # batch: the 15 scenarios cycled, each copy with its own steer amplitude (tables built above)
    batch = {}
    for n in (64, 256):
        variants = []
        for k in range(n):
            j = jobs[k % len(jobs)]
            d = {**j["data"], "steer": {**j["data"]["steer"], "amplitude_deg": 0.3 + 0.01 * k}}
            variants.append(scenario_from_dict(d, base_dir=j["base_dir"], name=f"v{k}"))
        t0 = time.perf_counter()
        rb = run_many(variants)
        wall = time.perf_counter() - t0
        tm = rb[0]["timing"]
        batch[n] = {"us_per_sim_step": tm["us_per_sim_step"], "wall_s": wall, "loop_s": tm["loop_s"],
                    "statuses": sorted({r["status"] for r in rb})}
    print(json.dumps({
        "bare_us_per_step": bare,
        "serial_us_per_sim_step": serial_wall / steps * 1e6,
        "serial_loop_us_per_sim_step": loop / steps * 1e6,
        "processes_us_per_sim_step": proc_wall / steps * 1e6,
        "processes_scaling": serial_wall / proc_wall,
        "processes_workers": workers,
        "batch_us_per_sim_step_64": batch[64]["us_per_sim_step"],
        "batch_us_per_sim_step_256": batch[256]["us_per_sim_step"],
        "batch_ratio_to_bare_64": batch[64]["us_per_sim_step"] / bare,
        "batch_ratio_to_bare_256": batch[256]["us_per_sim_step"] / bare,
        "batch_detail": batch,
        "runs": len(scns), "steps_per_run": steps // len(scns),
        "serial_wall_s": serial_wall, "processes_wall_s": proc_wall,
        "goals": {"batch_ratio_to_bare": 1.0, "processes_scaling": 1.7},
    }, indent=1))


MAP15 = ROOT / "scenarios" / "sweeps" / "thesis_map_fifteenth.toml"


EXIT_RAMP = ROOT / "scenarios" / "standard" / "exit_ramp.toml"


def exit_ramp_bench(n_runs: int = 200):
    """The closed loop on the batch engine: ``n_runs`` exit-ramp runs (the driver and the speed controller
    inside the compiled loop, the road under every wheel), entry speeds 45..75 km/h x fills 0.3/0.5/0.7
    (T3, kineto-static), on the batch engine's slots; per sim-step loop time against a bare mj_step."""
    from tankmj.sim.runner import run_many, run_one
    from tankmj.sim.scenario import load_scenario, scenario_from_dict

    bare = bare_us()
    run_one(load_scenario(EXIT_RAMP, ["duration_s=0.2", "settle_s=0.1"]))  # compile / load the kernels
    fills = (0.3, 0.5, 0.7)
    scns = [load_scenario(EXIT_RAMP, [f"fill={fills[k % 3]}", f"speed_kmh={45 + 30 * (k // 3) / (n_runs // 3):.3f}"])
            for k in range(n_runs)]
    for f in fills:  # the tables built before the clock starts
        run_one(load_scenario(EXIT_RAMP, [f"fill={f}", "duration_s=0.05", "settle_s=0.01"]))
    # the same runs open loop (no road, no driver: straight on the plane, the speed held), interleaved
    # with the closed loop twice: the machine's load moves, the ratio of the two is the closed loop's cost
    open_ = [load_scenario(EXIT_RAMP, [f"fill={fills[k % 3]}", f"speed_kmh={45 + 30 * (k // 3) / (n_runs // 3):.3f}"])
             for k in range(n_runs)]
    open_ = [scenario_from_dict({k: v for k, v in sc.as_dict().items() if k not in ("road", "driver")},
                                name=f"open{j}") for j, sc in enumerate(open_)]
    out = {"closed": [], "open": []}
    # the breakdown: the main thread's CPU (the runs' build, results and metrics, which share the cores
    # with the stepping threads) per sim-step, and the whole call (the last results included) per sim-step
    python, whole = {"closed": [], "open": []}, {"closed": [], "open": []}
    statuses = {}
    for rep in range(2):
        for kind, batch in (("closed", scns), ("open", open_)):
            st = {}
            c0 = time.thread_time()
            res = run_many(batch, stats=st)
            python[kind].append((time.thread_time() - c0) / st["sim_steps"] * 1e6)
            whole[kind].append(st["loop_s"] / st["sim_steps"] * 1e6)
            out[kind].append(res[0]["timing"]["us_per_sim_step"])
            if kind == "closed" and rep == 0:
                for r in res:
                    statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    closed, opened = min(out["closed"]), min(out["open"])
    print(json.dumps({"bare_us_per_step": bare, "closed_loop_us_per_sim_step": closed,
                      "open_loop_us_per_sim_step": opened, "closed_over_open": closed / opened,
                      "closed_ratio_to_bare": closed / bare, "open_ratio_to_bare": opened / bare, "goal_ratio": 1.2,
                      "runs": n_runs, "repetitions_us": out, "closed_statuses": statuses,
                      "main_thread_cpu_us_per_sim_step": python, "whole_call_us_per_sim_step": whole}, indent=1))


def _warm(jobs):
    from tankmj.sim.build import _TABLES
    from tankmj.sim.runner import run_one
    from tankmj.sim.scenario import scenario_from_dict

    run_one(scenario_from_dict({**jobs[0]["data"], "duration_s": 0.2, "settle_s": 0.1, "fill": 0.42},
                           base_dir=jobs[0]["base_dir"]))
    _TABLES.clear()


def map_bench():
    import tankmj  # noqa: F401  (sets NUMBA_CACHE_DIR from the user's cache first: compiled kernels stay)
    from tankmj.sim.runner import run_many
    from tankmj.sim.build import _TABLES
    from tankmj.sim.scenario import scenario_from_dict
    from tankmj.sweep import load_sweep, plan, run_sweep

    jobs = plan(load_sweep(MAP15))
    bare = bare_us()
    _warm(jobs)
    tmp = Path(tempfile.mkdtemp())
    os.environ["TANKMJ_CACHE_DIR"] = str(tmp / "cache")  # an empty table cache
    _TABLES.clear()
    t0 = time.perf_counter()
    summ = run_sweep(MAP15, tmp / "out", engine="batch", progress=False)
    sweep_wall = time.perf_counter() - t0
    scns = [scenario_from_dict(j["data"], base_dir=j["base_dir"], name=j["name"]) for j in jobs]
    out = {"bare_us_per_step": bare, "runs": len(jobs), "sweep_batch_wall_s": sweep_wall,
           "sweep_statuses": summ["statuses"]}
    # no reuse against reuse, twice each, interleaved (the machine is shared: its load drifts); wall and CPU
    # time (process CPU over the loop: the work, less sensitive to other processes than wall time)
    for name in ("no_reuse", "reuse"):
        out[name] = {"wall_s": [], "loop_s": [], "cpu_s": []}
    for rep in range(2):
        for name, chunks, slots in (("no_reuse", 64, None), ("reuse", len(scns), 64)):
            loop = steps = bsteps = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            res = []
            for k in range(0, len(scns), chunks):
                st = {}
                res += run_many(scns[k:k + chunks], slots=slots, stats=st)
                loop += st["loop_s"]
                steps += st["sim_steps"]
                bsteps += st["batch_steps"]
            o = out[name]
            o["wall_s"].append(time.perf_counter() - t0)
            o["cpu_s"].append(time.process_time() - c0)
            o["loop_s"].append(loop)
            o.update(sim_steps=int(steps), batch_steps=int(bsteps), mean_sims_per_batch_step=steps / bsteps)
    for name in ("no_reuse", "reuse"):
        o = out[name]
        loop, cpu = min(o["loop_s"]), min(o["cpu_s"])
        o.update(us_per_sim_step=loop / steps * 1e6, ratio_to_bare=loop / steps * 1e6 / bare,
                 cpu_us_per_sim_step=cpu / steps * 1e6, cpu_ratio_to_bare=cpu / steps * 1e6 / bare)
    st = sorted({(r["status"]) for r in res})
    steps = out["reuse"]["sim_steps"]
    out["statuses"] = st
    out["sim_steps"] = steps
    out["sweep_wall_us_per_sim_step"] = sweep_wall / steps * 1e6
    out["bare_x_sim_steps_s"] = bare * steps / 1e6
    out["bare_x_sim_steps_on_2_cores_s"] = bare * steps / 1e6 / 2
    out["full_map_extrapolated_s"] = 15 * sweep_wall
    out["goals"] = {"full_map_s": 180, "batch_ratio_to_bare": 1.0}
    shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(out, indent=1))


def memory_one(mode):
    import resource
    import tracemalloc

    from tankmj.sim.runner import run_many
    from tankmj.sim.scenario import scenario_from_dict
    from tankmj.sweep import load_sweep, plan

    jobs = plan(load_sweep(MAP15))
    scns = [scenario_from_dict(jobs[k % len(jobs)]["data"], base_dir=jobs[0]["base_dir"], name=f"v{k}")
            for k in range(256)]
    _warm(jobs)
    for sc in scns[:3]:  # the three tables, before the measurement
        run_many([scenario_from_dict({**sc.as_dict(), "duration_s": 0.05, "settle_s": 0.01}, base_dir=jobs[0]["base_dir"])])
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    st = {}
    t0 = time.perf_counter()
    run_many(scns, slots=None if mode == "all" else 64, stats=st)
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"mode": mode, "runs": 256, "tracemalloc_peak_MB": peak / 2**20, "ru_maxrss_MB": rss / 1024,
                      "ru_maxrss_before_MB": rss0 / 1024, "wall_s": wall, "sim_steps": st["sim_steps"],
                      "us_per_sim_step": st["loop_s"] / st["sim_steps"] * 1e6}))


def memory_bench():
    import subprocess
    import sys

    out = {}
    for mode in ("all", "slots64"):
        r = subprocess.run([sys.executable, __file__, "--memory-one", mode], capture_output=True, text=True, check=True)
        out[mode] = json.loads(r.stdout.strip().splitlines()[-1])
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    import sys

    if "--map" in sys.argv:
        map_bench()
    elif "--exit-ramp" in sys.argv:
        exit_ramp_bench()
    elif "--memory" in sys.argv:
        memory_bench()
    elif "--memory-one" in sys.argv:
        memory_one(sys.argv[sys.argv.index("--memory-one") + 1])
    else:
        main()
