"""Cost of one coupled simulation step against a bare mj_step of the same MJCF. Prints one JSON object.

    python benchmarks/step_cost.py

bare_us_per_step: mj_step alone (no Python forces) on the same MJCF; full_us_per_step: the whole coupled
step inside a case-4 T3 run (inputs, tyres, suspensions, brakes, steering, liquid lookup and inertia
update, mj_step, 100 Hz records and MCAP logging), wall time of the run loop over its steps; ratio =
full / bare in the same run; realtime_factor: simulated / loop wall time (settling included; the
one-off liquid-table build and MJCF compile excluded). Goal (issue 4): ratio <= 2.

logging_us_per_step: the MCAP logging's own cost, (logged run loop - unlogged run loop) per step, best of
``--repeat`` logged and unlogged runs (default 3); logging_cpu_us_per_step: the same in process CPU time
over the whole run (less sensitive to other work on the 2 shared cores).
Logging cost (issue 12), the two trees back to back on this machine (2 shared cores, other work running;
the CPU-time figure is the comparable one, wall figures moved with the load):
- before: JSON-schema logs (hand-built Foxglove schemas), 100 Hz plots and /tf (4 frames), one /scene
  with the static entities at t = 0: CPU 23.8 us/step (wall 23.5; 28.8 in an earlier quiet run);
- after: Foxglove protobuf schemas for /tf and the scenes, JSON plot channels, 50 Hz plots and /tf
  (14 frames: units, tank, liquid cg, every wheel), /scene/static 2 Hz, /scene/wheels 10 Hz (built once,
  updated in place), /scene 5 Hz: CPU 26.6 us/step (wall 36.3 while the unlogged loop also rose from 26
  to 38 us/step under load; 28.0 in an earlier quiet run, before the force arrows).
benchmarks/log_encoding.py: one 14-frame /tf message costs ~62 us as a JSON template, as protobuf with
the mcap writer and with foxglove-sdk alike, so the mcap writer (atomic rename, metadata) stays.
Cheap logging (issue 14), the two trees back to back (2 shared cores, load 3-5; CPU figures):
- before: 24.1 us/step (the baseline of the issue; 25.4 and 24.5 in cost runs back to back): the free
  surface by trimesh's mesh.section (~2 ms a frame, 9 us/step), one %-template and one mcap add_message
  per plot row, a protobuf message filled per /tf message, checked dicts for /scene and the wheel
  arrows, the static scene's road rebuilt from dicts;
- after: 5.6-5.9 us/step (wall 4.5-5.0): a compiled plane cut of the drawn mesh (tankmj/log/surface.py),
  every message of a 1 s chunk encoded in bulk (tankmj/log/wire.py, _compiled.py) and written in one
  call (tankmj/log/mcapfile.py, zstd level 1). Left, per 14 s run (~80 ms): zstd + CRC of the 7.6 MB
  of messages ~15 ms, the per-message Python of the scenes (/scene/wheels ~10, /scene ~6, static ~2),
  the plot rows ~7, building the tank mesh ~7.5, the writer's start ~7, deriving the fields ~4.
  After main's native stepping (merged): 5.6-5.7 us/step against main's 26.6 in the same minutes; the
  logged run 29.0 us CPU per step against 23.3 unlogged (main: 50.6 against 24.0).
Writer CPU (branch logcpu), the two trees back to back (2 shared cores, load 2-3): RunWriter._write's
thread time per 14 s case-4 run (inline, best of 10) 59.7-63.1 -> 54.1-55.3 ms, replayed 60 times
55-58 -> 48-50 ms (best), 66-67 -> 51-53 (median); the file the same bytes (1,741,306 for a fixed start
time). /scene/wheels by one compiled loop per chunk 9.1 -> 2.7 ms, the MCAP writer's messages in bulk,
the plot rows' digits ~25 % faster; zstd level 1 (~14 ms) and its CRC (~2) are now the largest part
(faster levels: -2..-3 ms for +12..+26 % file size, not taken). This benchmark's figures moved less than
the load between runs: before full 28.1, unlogged 19.2, bare 9.74 us/step, logging_cpu 14.1; after 27.6,
18.9, 10.45, 14.3 (the writer's ~7 ms per run is ~1 us/step of the ~100 ms a logged run adds).

Vehicle v2 (issue 10), CPU time (best of 5 x 3000 calls), v1 and v2 back to back on this machine:
bare mj_step 10.5 / 10.3 us; the kernel (forces + liquid) 8.7 us (v1, 10 lumped wheel sides) / 12.1 us
(v2, 18 tyres: duals as two tyres) / 8.2 us (v2's code at v1's work, one tyre per wheel side); the
vehicle step (kernel + mj_step2 + mj_step1) 20.7 / 23.1 us. The code itself is not slower; the two-tyre
duals cost ~0.4 us per Magic Formula evaluation (28 transcendental calls each).

slosh: the same scenario with liquid_model = "slosh" (the dynamic liquid, docs/slosh.md "In the vehicle"):
vehicle steps, force kernel and run loop in us per step, interleaved with the kineto-static ones (best of
``REPEAT``, the machine is shared); slosh_ratio = slosh / kineto-static run loop. Goal (issue 13): <= 1.10.
compartments_*: the same for the three-compartment T3 (30/70/50 %, six slosh mode records).

    python benchmarks/step_cost.py --stages   # the compiled step's stages alone (CPU us per step)

Per-step cost (branch perf, CPU, one slot, case-4 T3, 2 shared cores): calling the force kernel's and the
liquid step's functions as compiled calls cost ~2.3 us a step (numba passes a NamedTuple of arrays as
its members' scalars: ~1000 arguments a call); inlined into the step, the compiled step 17.0 -> 14.7 us
(force kernel 4.5 -> 3.4, liquid step 0.92 -> 0.20; mj_step2 + mj_step1 ~9.1 of it).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from numba import njit

from tankmj.sim.build import build
from tankmj.sim.runner import run_one
from tankmj.sim.scenario import load_scenario
from tankmj.sim.slots import Slots
from tankmj.vehicle import native as N
from tankmj.vehicle import physics as P

ROOT = Path(__file__).resolve().parents[1]


REPEAT = 3


@njit(cache=True)
def _forces_only(K, n):
    """The force kernel alone, ``n`` times on slot 0 (no integration: the same state each time)."""
    mj = N.views(K.mj.addr[0], K.mj.dims)
    for _ in range(n):
        P.sim_forces(0, K.index, K.params, K.inputs, K.state, mj, K.tables, K.road)


def stage_costs(scn, n=3000) -> dict:
    """``--stages``: CPU us per step of each stage of the compiled step, each run ``n`` times in one
    compiled call on one slot of ``scn`` (500 steps in; the stages' arrays unmanaged, as in the slot loop):
    the force kernel (tyres, brakes, suspensions, steering, fifth wheel) and its tyre/brake part alone,
    the liquid step, mj_step2 + mj_step1, the controllers (the open loop's playback), and the
    compiled step as a whole (``Slots.advance``, 100 steps a call). Compiled here uncached (a cached copy
    would keep the kernel it was compiled with: numba checks this file's date, not the package's)."""
    from tankmj.sim.kernel import control
    from tankmj.vehicle import liquid_step as L

    def nj(f):
        return njit(cache=False)(f)

    @nj
    def forces(K, n):
        K = N.unmanaged(K)
        mj = N.views(K.mj.addr[0], K.mj.dims)
        for _ in range(n):
            P.sim_forces(0, K.index, K.params, K.inputs, K.state, mj, K.tables, K.road)

    @nj
    def wheels(K, n):
        K = N.unmanaged(K)
        mj = N.views(K.mj.addr[0], K.mj.dims)
        for _ in range(n):
            P._wheels(0, K.index, K.params, K.inputs, K.state, mj, K.road)

    @nj
    def liquid(K, n):
        K = N.unmanaged(K)
        mj = N.views(K.mj.addr[0], K.mj.dims)
        for _ in range(n):
            L.liquid_after_step(0, K.index, K.params, K.state, mj, K.tables)

    @nj
    def mujoco_steps(K, n):
        a, fns = K.mj.addr[0], K.mj.fns
        for _ in range(n):
            N.call_md(fns[N.F_STEP2], a[N.A_MODEL], a[N.A_DATA])
            N.call_md(fns[N.F_STEP1], a[N.A_MODEL], a[N.A_DATA])

    @nj
    def controllers(K, C, n):
        K, C = N.unmanaged(K), N.unmanaged(C)
        mj = N.views(K.mj.addr[0], K.mj.dims)
        for j in range(n):
            control.step(0, 1000 + j, 0.001, K.inputs, C, mj, K)

    def cpu(f, reps=5):
        f()
        best = math.inf
        for _ in range(reps):
            c0 = time.process_time()
            f()
            best = min(best, time.process_time() - c0)
        return best / n * 1e6

    veh = build(scn).vehicle
    sl = Slots.of(veh)
    sl.advance(500)
    out = {"step": cpu(lambda: [sl.advance(100) for _ in range(n // 100)])}
    K, C = sl.kernel, sl.control
    C.open_loop.on[0] = 1  # (advance turned it off; the speed hold stays off: Slots.of sets no driven wheels)
    out["controllers"] = cpu(lambda: controllers(K, C, n))
    # (the stages below repeat one state: mj_step last, which moves it)
    out.update(forces=cpu(lambda: forces(K, n)), tyres_and_brakes=cpu(lambda: wheels(K, n)),
               liquid=cpu(lambda: liquid(K, n)), mj_step2_and_step1=cpu(lambda: mujoco_steps(K, n)))
    return out


def _stepping(scn):
    """A built, reset vehicle's one slot: (slots, step(n), forces())."""
    veh = build(scn).vehicle
    sl = Slots.of(veh)
    return veh, sl, (lambda n=1: sl.advance(n)), (lambda: _forces_only(sl.kernel, 1))


def _costs(scn, n):
    """(vehicle step, force kernel, run loop) in us per step, best of REPEAT."""
    veh, sl, step1, forces1 = _stepping(scn)
    step1(500)
    best = [math.inf] * 3
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        for _ in range(n):
            step1()
        step = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(n):
            forces1()
        forces = (time.perf_counter() - t0) / n
        loop = run_one(scn)["timing"]["us_per_step"]
        best = [min(a, b) for a, b in zip(best, (step * 1e6, forces * 1e6, loop))]
    return best


def slosh_cost(n=5000) -> dict:
    base = load_scenario(ROOT / "scenarios/thesis/case4_T3.toml")
    dyn = load_scenario(ROOT / "scenarios/thesis/case4_T3.toml", ['liquid_model="slosh"'])
    # three compartments (docs/examples/T3_three_compartments.toml, 30/70/50 %): six mode records
    c3 = [f"tank={ROOT / 'docs/examples/T3_three_compartments.toml'}", "fill=[0.3, 0.7, 0.5]"]
    base3 = load_scenario(ROOT / "scenarios/thesis/case4_T3.toml", c3)
    dyn3 = load_scenario(ROOT / "scenarios/thesis/case4_T3.toml", [*c3, 'liquid_model="slosh"'])
    ks, sl, ks3, sl3 = _costs(base, n), _costs(dyn, n), _costs(base3, n), _costs(dyn3, n)
    names = ("vehicle_step", "forces_and_liquid", "run_loop")
    return {"kineto_static_us": dict(zip(names, ks)), "slosh_us": dict(zip(names, sl)),
            "slosh_ratio": sl[2] / ks[2], "slosh_step_ratio": sl[0] / ks[0], "goal_slosh_ratio": 1.10,
            "compartments_kineto_static_us": dict(zip(names, ks3)), "compartments_slosh_us": dict(zip(names, sl3)),
            "compartments_slosh_ratio": sl3[2] / ks3[2], "compartments_slosh_step_ratio": sl3[0] / ks3[0]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stages", action="store_true", help="only the per-stage CPU cost of the compiled step")
    args = ap.parse_args()
    repeat = args.repeat
    scn = load_scenario(ROOT / "scenarios/thesis/case4_T3.toml")
    if args.stages:
        print(json.dumps({"stage_cpu_us_per_step": stage_costs(scn)}, indent=1))
        return
    m = mujoco.MjModel.from_xml_string(open(ROOT / "mjcf/tractor_semitrailer.xml").read())
    d = mujoco.MjData(m)
    n = 5000
    for _ in range(500):
        mujoco.mj_step(m, d)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    bare = (time.perf_counter() - t0) / n
    veh, sl, step1, forces1 = _stepping(scn)
    step1(500)
    t0 = time.perf_counter()
    for _ in range(n):
        step1()
    step_only = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        forces1()
    forces = (time.perf_counter() - t0) / n

    def cpu_us(f, k=3000):
        best = float("inf")
        for _ in range(5):
            c0 = time.process_time()
            for _ in range(k):
                f()
            best = min(best, (time.process_time() - c0) / k * 1e6)
        return best

    d2 = mujoco.MjData(veh.model)
    d2.qpos[:], d2.qvel[:] = veh.data.qpos, veh.data.qvel
    cpu_fig = {"bare_mj_step_cpu_us": cpu_us(lambda: mujoco.mj_step(veh.model, d2)),
               "vehicle_advance_cpu_us": cpu_us(step1), "forces_cpu_us": cpu_us(forces1),
               # the compiled step alone (tankmj.sim.kernel.step: kernel + mj_step2 + liquid + mj_step1, 100 steps a call)
               "native_step_cpu_us": cpu_us(lambda: step1(100), k=30) / 100,
               # the force kernel alone in one call of 100 (no Python call per evaluation)
               "forces_cpu_us_in_kernel": cpu_us(lambda: _forces_only(sl.kernel, 100), k=30) / 100}
    # the same kernel at v1's work (one tyre per wheel side, duals lumped): the cost of the code as such,
    # apart from the 18 Magic Formula evaluations of the two-tyre duals (v1 evaluated 10)
    one = sl.kernel._replace(index=sl.kernel.index._replace(tyre_count=np.ones_like(sl.kernel.index.tyre_count)))
    cpu_fig["forces_cpu_us_one_tyre_per_wheel"] = cpu_us(lambda: _forces_only(one, 100), k=30) / 100
    loops, rt = {}, {}
    cpu = {}
    for _ in range(repeat):
        for label, out in (("no_log", None), ("mcap", Path(tempfile.mkdtemp()) / "b.mcap")):
            c0 = time.process_time()
            res = run_one(scn, out=out)
            c = (time.process_time() - c0) / res["timing"]["steps"] * 1e6
            cpu[label] = min(cpu.get(label, c), c)
            if label not in loops or res["timing"]["us_per_step"] < loops[label]:
                loops[label] = res["timing"]["us_per_step"]
                rt[label] = (scn.settle_s + res["simulated_s"]) / res["timing"]["loop_s"]
    full = loops["mcap"]
    print(json.dumps({
        "bare_us_per_step": bare * 1e6,
        "full_us_per_step": full,
        "ratio": full / (bare * 1e6),
        "vehicle_step_us": step_only * 1e6,
        "ratio_without_logging": loops["no_log"] / (bare * 1e6),
        "unlogged_us_per_step": loops["no_log"],
        "logging_us_per_step": full - loops["no_log"],
        "logging_cpu_us_per_step": cpu["mcap"] - cpu["no_log"],
        "run_cpu_us_per_step": cpu,  # process CPU over the whole run call per step (table cached, MJCF compile in)
        "ratio_cpu_native_to_bare": cpu_fig["native_step_cpu_us"] / cpu_fig["bare_mj_step_cpu_us"],
        "forces_and_liquid_us": forces * 1e6,
        **cpu_fig,
        "realtime_factor": rt["mcap"],
        "realtime_factor_without_logging": rt["no_log"],
        "goal_ratio": 2.0,
        "slosh": slosh_cost(n),
        "note": "full = the case-4 T3 run loop (inputs, forces, liquid update, mj_step, 100 Hz records and MCAP "
                "logging) per step; realtime factors exclude the one-off liquid-table build and MJCF compile",
    }, indent=1))


if __name__ == "__main__":
    main()
