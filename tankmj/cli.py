"""The ``tankmj`` command.

    tankmj tank CONFIG [--fill B] [--ax G] [--ay G] [--roll-deg D] [--pitch-deg D]
                       [--density RHO] [--json] [--mesh FILE.stl|.obj]
    tankmj tank --list
    tankmj loadshift T1 T2 T3 T4 --fill 0.3 0.6 0.9 --out FILE.png
    tankmj slosh CONFIG --fill F [--modes N] [--density RHO] [--json]
    tankmj optimize pitch|roll|table-2-1|table-2-2|table-2-3 ...
    tankmj run SCENARIO [--out RUN.mcap] [--set KEY=VALUE ...] [--json]
    tankmj log RUN.mcap | report RUN.mcap [--out DIR] | compare A.mcap B.mcap ... --out DIR
    tankmj validate [--out DIR] [--json] [--recalibrate] [--calibration PATH]
    tankmj sweep SWEEP.toml --out DIR [--workers N] [--engine ...] [--dask ADDRESS] | sweep-report DIR
    tankmj cache info [--verbose] [--json] | cache clear
    tankmj fmu TANK --fill F --liquid-model kineto_static|slosh --out TANK.fmu

A user mistake prints one line naming the field and what is allowed, and
exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from . import interrupts
from .errors import TankmjError


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        # a negative number as an option's value also in scientific notation (--ax -1e-3), or inf / nan
        # (refused with the option's own message): argparse's own pattern knows only -1 and -1.5
        import re

        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)

    def error(self, message):  # one line, exit 2 (argparse's default prints the usage too)
        print(f"tankmj: error: {message}", file=sys.stderr)
        sys.exit(2)


def _build_parser():
    p = _Parser(prog="tankmj", description="Partly filled liquid tank trucks: tank geometry, kineto-static liquid, vehicle runs.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"tankmj {__version__}")
    sub = p.add_subparsers(dest="cmd", parser_class=_Parser)

    t = sub.add_parser("tank", help="liquid properties of a tank for a fill and an acceleration field")
    t.add_argument("config", nargs="?", help="T1..T5, a design .toml file or a mesh (.stl .obj .ply .off)")
    t.add_argument("--list", action="store_true", help="list the named configurations")
    t.add_argument("--fill", type=float, nargs="+", default=[0.5],
                   help="liquid volume / tank volume, 0..1 (default 0.5); for a design with bulkheads_m one fill per "
                        "compartment, rear to front (a single number: that fill in every compartment)")
    t.add_argument("--ax", type=float, default=0.0, help="longitudinal acceleration in g (braking < 0)")
    t.add_argument("--ay", type=float, default=0.0, help="lateral acceleration in g (left turn > 0)")
    t.add_argument("--roll-deg", type=float, default=0.0, help="tank roll angle in deg (left side up > 0)")
    t.add_argument("--pitch-deg", type=float, default=0.0, help="tank pitch angle in deg (nose down > 0)")
    t.add_argument("--density", type=float, default=None, help="liquid density in kg/m^3 (default 1384.7, thesis 5.3.5)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--mesh", metavar="FILE", help="write the tank's watertight mesh and exit; the format by the file's "
                                                  "ending: .stl, .obj, .ply or .off")
    t.add_argument("--plot", metavar="FILE.png", help="also draw the tank and its liquid (side view and cross-section)")

    ls = sub.add_parser("loadshift", help="compare configurations: cg shifts and inertia vs acceleration (Figs 3.12-3.17)")
    ls.add_argument("configs", nargs="+", help="configurations or design files, e.g. T1 T2 T3 T4")
    ls.add_argument("--fill", type=float, nargs="+", default=[0.3, 0.6, 0.9], help="fill ratios (default 0.3 0.6 0.9)")
    ls.add_argument("--amax", type=float, default=0.7, help="largest acceleration in g (default 0.7)")
    ls.add_argument("--points", type=int, default=8, help="accelerations per curve (default 8)")
    ls.add_argument("--density", type=float, default=None, help="liquid density in kg/m^3")
    ls.add_argument("--out", required=True, help="output PNG")
    ls.add_argument("--csv", help="also write the numbers as CSV")
    sl = sub.add_parser("slosh", help="linear sloshing modes (lateral, longitudinal) and their spring-mass model")
    sl.add_argument("config", help="T1..T5, a design .toml file or a mesh (.stl .obj .ply .off)")
    sl.add_argument("--fill", type=float, nargs="+", required=True,
                    help="liquid volume / tank volume, in (0, 1); for a design with bulkheads_m one fill per compartment, "
                         "rear to front (a single number: that fill in every compartment)")
    sl.add_argument("--modes", type=int, default=4, help="modes per direction, 3..20 (default 4)")
    sl.add_argument("--density", type=float, default=None, help="liquid density in kg/m^3 (default 1384.7, thesis 5.3.5)")
    sl.add_argument("--json", action="store_true", help="print one JSON object (names in docs/slosh.md)")
    rn = sub.add_parser("run", help="headless vehicle run of a scenario, logged to MCAP")
    rn.add_argument("scenario", help="scenario .toml (see scenarios/)")
    rn.add_argument("--out", help="MCAP log to write (opens in Foxglove)")
    rn.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    rn.add_argument("--json", action="store_true", help="print one JSON object")
    cs = sub.add_parser("critical-speed", help="the lowest entry speed at which a wheel lifts, by bisection on runs")
    cs.add_argument("scenario", help="scenario .toml (e.g. scenarios/standard/exit_ramp.toml)")
    cs.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    cs.add_argument("--lo", type=float, default=20.0, help="the bracket's low end, km/h (default 20)")
    cs.add_argument("--hi", type=float, default=120.0, help="the bracket's high end, km/h (default 120)")
    cs.add_argument("--tol", type=float, default=0.5, help="the bracket's final width, km/h (default 0.5)")
    cs.add_argument("--json", action="store_true", help="print one JSON object")
    lg = sub.add_parser("log", help="what an MCAP run log holds")
    lg.add_argument("file")
    rp = sub.add_parser("report", help="PNG plots and a peaks summary read back from a run log")
    rp.add_argument("file", help="run log (.mcap) written by tankmj run")
    rp.add_argument("--out", default=None, help="folder for the plots (default: next to the log)")
    cp = sub.add_parser("compare", help="overlay several run logs (e.g. the five tanks) with a table of peaks")
    cp.add_argument("files", nargs="+", help="run logs (.mcap)")
    cp.add_argument("--out", required=True, help="folder for the plots and the table")
    cp.add_argument("--labels", nargs="+", help="one label per log (default: the scenario names)")
    va = sub.add_parser("validate", help="compare with the thesis's DLF/LTR results (as stated, and calibrated)",
                        description="Compare with the thesis's DLF/LTR results: at the inputs as stated, and at the steer "
                                    "calibrated on T3's LTR peak. The calibration is read from --calibration PATH, else the "
                                    "packaged default (tankmj/data/validation_calibration.toml). --recalibrate finds it again "
                                    "and writes it to --calibration PATH, else to <out>/validation_calibration.toml; it never "
                                    "writes into the installed package (to update the packaged default in a source checkout, "
                                    "pass --calibration tankmj/data/validation_calibration.toml).")
    va.add_argument("--out", help="folder for validation.md, its tables and plots (e.g. docs/)")
    va.add_argument("--json", action="store_true", help="print one JSON object")
    va.add_argument("--workers", type=int, default=None, help="parallel runs (default: all cores)")
    va.add_argument("--recalibrate", action="store_true",
                    help="find the calibrated steer again by root-finding and write it to --calibration PATH, else to "
                         "<out>/validation_calibration.toml (never into the installed package)")
    va.add_argument("--calibration", metavar="PATH", default=None,
                    help="calibration file to read (default: the packaged tankmj/data/validation_calibration.toml), "
                         "or to write with --recalibrate")
    sw = sub.add_parser("sweep", help="run a sweep file (tanks x fills x inputs ...) into a resumable results table")
    sr = sub.add_parser("sweep-report", help="PNG maps from a sweep's results")
    from .sweep_cli import add_cli_arguments

    add_cli_arguments(sw, sr)
    _cache_parser(sub)
    from .fmu.cli import add_cli_arguments as fmu_arguments

    fmu_arguments(sub.add_parser("fmu", help="the tank's liquid as an FMI 2.0 co-simulation FMU (docs/fmu.md)"))

    op = sub.add_parser("optimize", help="tank shape optimisation (SQP): pitch plane, roll plane, thesis tables")
    osub = op.add_subparsers(dest="what", parser_class=_Parser)
    pp = osub.add_parser("pitch", help="optimal eight-arc longitudinal section (thesis section 2.4, 3.5)")
    pp.add_argument("--objective", required=True, help="dx | dz | zcg | xz")
    pp.add_argument("--fill", type=float, required=True, help="fill ratio in (0, 1)")
    pp.add_argument("--ax", type=float, default=0.6, help="braking deceleration magnitude in g (default 0.6)")
    pp.add_argument("--weights", type=float, nargs=2, default=[0.5, 0.5], metavar=("L1", "L2"), help="xz weights, sum 1")
    pp.add_argument("--lateral", default="rectangular", help="rectangular (2D model, 2.44 m) | circular | a design/section .toml")
    pp.add_argument("--starts", type=int, default=4, help="SLSQP starts (default 4)")
    pp.add_argument("--seed", type=int, default=0)
    pp.add_argument("--out", required=True, help="design file to write (.toml); a .png beside it")
    pp.add_argument("--json", action="store_true", help="print the optimum as one JSON object")
    rp = osub.add_parser("roll", help="optimal roll-plane section of Kang's eight arcs (T5's section)")
    rp.add_argument("--objective", required=True, help="dy | mo | yz | sum-dy | sum-yz")
    rp.add_argument("--fill", type=float, help="one fill ratio (dy, mo, yz)")
    rp.add_argument("--fill-range", type=float, nargs=2, metavar=("B1", "B2"), help="fill range (sum-dy, sum-yz)")
    rp.add_argument("--fills", type=int, default=7, help="fills spread over the range (default 7)")
    rp.add_argument("--ay", type=float, default=0.3, help="lateral acceleration in g (default 0.3)")
    rp.add_argument("--weights", type=float, nargs=2, default=[0.5, 0.5], metavar=("L1", "L2"))
    rp.add_argument("--starts", type=int, default=4)
    rp.add_argument("--seed", type=int, default=0)
    rp.add_argument("--out", required=True, help="section/design file to write (.toml); a .png beside it")
    rp.add_argument("--json", action="store_true", help="print the optimum as one JSON object")
    for t in ("2.1", "2.2", "2.3"):
        tp = osub.add_parser(f"table-{t.replace('.', '-')}", help=f"reproduce thesis Table {t} row by row, in parallel")
        tp.add_argument("--out", required=True, help="output folder (CSV and PNG)")
        tp.add_argument("--starts", type=int, default=3)
        tp.add_argument("--seed", type=int, default=0)
        tp.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
        tp.add_argument("--rows", type=int, nargs="*", help="only these row indices (0-based)")
        tp.add_argument("--restart", action="store_true",
                        help="discard the rows in --out (an interrupted table resumes from them by default)")
    return p


def _atomic_write(path: Path, write, what: str = "out"):
    """Write through a temporary file in the same folder, then rename (:func:`tankmj.io.atomic_write`)."""
    from .io import atomic_write

    atomic_write(path, write, what)


def _finite(name, v, lo=-math.inf, hi=math.inf, what="a finite number"):
    from .io import fmt_number

    if v is None:
        return
    if not (math.isfinite(v) and lo <= v <= hi):
        raise TankmjError(name, f"must be {what}, got {fmt_number(v)}")


def _density(v):
    from .liquid.solve import DEFAULT_DENSITY

    if v is None:
        return DEFAULT_DENSITY
    if not (math.isfinite(v) and v > 0):
        from .io import fmt_number

        raise TankmjError("--density", f"must be a positive density in kg/m^3, got {fmt_number(v)}")
    return v


def cmd_list():
    from .tank.configs import CONFIG_NAMES, config, table_3_1

    rows = table_3_1()
    print(f"{'config':6} {'lateral':14} {'L (m)':>7} {'H (m)':>6} {'volume (m3)':>12} {'vs ref':>8} {'area (m2)':>10}  radii R1..R5 (m)")
    for name in CONFIG_NAMES:
        r = rows[name]
        radii = " ".join(f"{r[f'R{i}_m']:g}" for i in range(1, 6))
        try:
            t = config(name)
            vol = f"{t.volume:12.3f}"
            mis = f"{t.meta['volume_mismatch_percent']:+7.2f}%"
            area = f"{t.surface_area:10.2f}"
        except TankmjError:
            vol, mis, area = f"{'--':>12}", f"{'--':>8}", f"{'--':>10}"
        print(f"{name:6} {r['lateral_section'][:14]:14} {r['L_m']:7.2f} {r['H_m']:6.2f} {vol} {mis} {area}  {radii}")
    print("Volumes are matched to T3's (47.818 m3) through Zc3 where Table 3.1 allows; 'vs ref' is the remaining mismatch.")
    print("T5: Table 3.1 radii with the roll-plane optimum tankmj derived for Kang's section (docs/optimisation.md).")


def cmd_tank(a):
    from .liquid import solver_for
    from .tank.configs import resolve
    from .tank.meshtank import MeshTank, describe_roll

    if a.list:
        cmd_list()
        return 0
    if not a.config:
        raise TankmjError("config", "is required: T1..T5 or a design .toml file (or --list)")
    tank = resolve(a.config)
    if a.mesh:
        ext = Path(a.mesh).suffix.lower()
        if ext not in (".stl", ".obj", ".ply", ".off"):
            raise TankmjError("--mesh", f"file must end in .stl, .obj, .ply or .off, got {a.mesh!r}")
        mesh = tank.mesh()
        _atomic_write(Path(a.mesh), lambda tmp: mesh.export(tmp, file_type=ext[1:]), "--mesh")
        rel = 100 * (mesh.volume / tank.volume - 1)
        print(f"wrote {a.mesh}: {len(mesh.faces)} faces, watertight={mesh.is_watertight}, volume {mesh.volume:.4f} m3 ({rel:+.3f} % of exact {tank.volume:.4f})")
        return 0
    for f in a.fill:
        _finite("--fill", f, 0.0, 1.0, "in [0, 1] (liquid volume / tank volume)")
    _finite("--ax", a.ax, -5, 5, "a finite acceleration in g within +-5")
    _finite("--ay", a.ay, -5, 5, "a finite acceleration in g within +-5")
    _finite("--roll-deg", a.roll_deg, -89.9, 89.9, "an angle in deg within +-89.9")
    _finite("--pitch-deg", a.pitch_deg, -89.9, 89.9, "an angle in deg within +-89.9")
    rho = _density(a.density)
    if a.plot and not a.plot.lower().endswith(".png"):
        raise TankmjError("--plot", f"must be a .png file, got {a.plot!r}")
    if a.plot and isinstance(tank, MeshTank):
        raise TankmjError("--plot", "is not drawn for a mesh tank yet (its sections: tankmj.tank.meshtank.MeshTank.section)")
    from .liquid.compartments import compartment_fills, compartment_records

    comp = None
    fills = compartment_fills(tank, a.fill if len(a.fill) > 1 else a.fill[0])
    solver = solver_for(tank, rho, fills)  # compartments: each filled on its own (tankmj.liquid.compartments)
    if fills is not None:
        from .liquid.solve import body_force

        fill = solver.fill
        comp = compartment_records(solver, body_force(a.ax, a.ay, math.radians(a.roll_deg), math.radians(a.pitch_deg)))
    else:
        fill = a.fill[0]
    st = solver.solve(fill, a.ax, a.ay, math.radians(a.roll_deg), math.radians(a.pitch_deg))
    out = {
        "config": tank.name,
        "fill": fill,
        "ax_g": a.ax,
        "ay_g": a.ay,
        "roll_deg": a.roll_deg,
        "pitch_deg": a.pitch_deg,
        "density_kg_m3": rho,
        "tank_volume_m3": tank.volume,
        "liquid_volume_m3": st.volume_m3,
        "mass_kg": st.mass_kg,
        "cg_m": st.cg_m.tolist(),
        "static_cg_m": st.static_cg_m.tolist(),
        "shift_m": st.shift_m.tolist(),
        "inertia_cg_kgm2": st.inertia_cg_kgm2.tolist(),
        "surface_area_m2": tank.surface_area,
        "free_surface_normal": st.normal.tolist(),
        "free_surface_level_m": st.level_m,
        "free_surface_area_m2": st.free_surface_area_m2,
        "dimensions_m": tank.dimensions,
        "volume_mismatch_percent": tank.meta.get("volume_mismatch_percent"),
        **({"pools": st.extra["pools"]} if "pools" in st.extra else {}),
    }
    if comp is not None:
        out["bulkheads_m"] = list(tank.bulkheads)
        out["compartments"] = comp
        if a.plot:
            raise TankmjError("--plot", "is not drawn for a compartmented tank yet (the JSON lists each compartment)")
    if a.plot:
        from .report.tankplot import plot_state

        _atomic_write(Path(a.plot), lambda tmp: plot_state(tank, st, tmp), "--plot")
        # on stderr: stdout stays the table (or the one JSON object)
        print(f"wrote {a.plot}: side view and cross-section of {tank.name} with its liquid", file=sys.stderr)
    if a.json:
        from .io import strict_json

        print(strict_json(out))
        return 0
    d = tank.dimensions
    print(f"tank {tank.name}: L {d['length_m']:.3f} m, W {d['width_m']:.3f} m, H {d['height_m']:.3f} m; roll section {describe_roll(tank)}")
    print(f"  volume {tank.volume:.4f} m3, wall area {tank.surface_area:.3f} m2")
    print(f"fill {fill:.4g}, ax {a.ax:+.3f} g, ay {a.ay:+.3f} g, roll {a.roll_deg:+.2f} deg, pitch {a.pitch_deg:+.2f} deg, density {rho:g} kg/m3")
    print(f"  liquid volume {st.volume_m3:.4f} m3, mass {st.mass_kg:.1f} kg")
    fmt = lambda v: "  ".join(f"{x:+9.4f}" for x in v)  # noqa: E731
    print(f"{'':14}{'x':>9}  {'y':>9}  {'z':>9}   (m, tank frame: x fwd, y left, z up)")
    print(f"  {'cg':12}{fmt(st.cg_m)}")
    print(f"  {'static cg':12}{fmt(st.static_cg_m)}")
    print(f"  {'shift':12}{fmt(st.shift_m)}")
    print("  inertia about the cg (kg m^2):")
    for row, lab in zip(st.inertia_cg_kgm2, "xyz"):
        print(f"    {lab}  " + "  ".join(f"{v:13.1f}" for v in row))
    n = st.normal
    if comp is not None:
        print(f"  compartments (bulkheads at {', '.join(f'{x:g}' for x in tank.bulkheads)} m), rear to front:")
        for c in comp:
            cg = fmt(c["cg_m"]) if "cg_m" in c else "  (empty)"
            print(f"    x {c['x_range_m'][0]:+7.3f}..{c['x_range_m'][1]:+7.3f} m  fill {c['fill']:.3f}  mass {c['mass_kg']:9.1f} kg  cg{cg}")
        print(f"  free surfaces: each compartment's own, normal {n[0]:+.4f} {n[1]:+.4f} {n[2]:+.4f}")
        return 0
    print(f"  free surface: {n[0]:+.4f} x {n[1]:+.4f} y {n[2]:+.4f} z = {st.level_m:.4f} m, area {st.free_surface_area_m2:.3f} m2")
    return 0


def cmd_slosh(a):
    """Sloshing modes of a tank's mid-length roll section and centre-plane section (docs/slosh.md)."""
    from .liquid.slosh import tank_dict, tank_modes
    from .tank.configs import resolve

    from .io import fmt_number

    for f in a.fill:
        _finite("--fill", f, 0.0, 1.0, "in (0, 1) (liquid volume / tank volume)")
    if not 3 <= a.modes <= 20:
        raise TankmjError("--modes", f"must be an integer in [3, 20], got {a.modes}")
    tank = resolve(a.config)
    if tank.bulkheads or tank.baffles:  # each compartment and bay its own modes
        from .liquid.slosh import partitioned_modes

        from .liquid.compartments import compartment_fills

        fills = compartment_fills(tank, a.fill) or tuple(a.fill)  # (baffles alone: one compartment)
        if not any(0.0 < f < 1.0 for f in fills):
            raise TankmjError("--fill", f"must be in (0, 1) for a compartment at least: an empty or full one has no free "
                                        f"surface, got {' '.join(fmt_number(f) for f in fills)}")
        d = partitioned_modes(tank, fills, n_modes=a.modes, density=_density(a.density))
        if a.json:
            print(json.dumps(d))
            return 0
        from .report.summary import partitioned_lines

        print("\n".join(partitioned_lines(d)))
        return 0
    if len(a.fill) != 1:
        raise TankmjError("--fill", f"{tank.name} has no bulkheads: give one fill, got {len(a.fill)}")
    fill = a.fill[0]
    if not 0.0 < fill < 1.0:
        raise TankmjError("--fill", f"must be in (0, 1): an empty or full tank has no free surface, got {fmt_number(fill)}")
    d = tank_dict(tank_modes(tank, fill, n_modes=a.modes, density=_density(a.density)))
    if a.json:
        print(json.dumps(d))
        return 0
    print(f"tank {d['config']}, fill {d['fill']:.4g}: liquid {d['liquid_mass_kg']:.1f} kg, static free surface z = {d['free_surface_level_m']:.4f} m")
    for key, what in (("lateral", "lateral (roll-plane section at mid-length, y)"), ("longitudinal", "longitudinal (centre-plane section, x)")):
        s = d[key]
        print(f"{what}: {s['section']}, free surface {s['free_surface_width_m']:.3f} m wide, "
              f"{s['liquid_mass_per_m_kg_m']:.1f} kg per m of section, cg z {s['cg_height_m']:.4f} m")
        print(f"  {'mode':>4} {'f (Hz)':>8} {'symmetry':>13} {'m_n/m':>8} {'m_n (kg)':>10} {'l_n (m)':>8} {'h_n (m)':>8} {'hinge (m)':>9}")
        for i, m in enumerate(s["modes"], 1):
            h = "--" if m["height_m"] is None else f"{m['height_m']:.4f}"
            hh = "--" if m["hinge_height_m"] is None else f"{m['hinge_height_m']:.4f}"
            print(f"  {i:4d} {m['frequency_hz']:8.4f} {m['symmetry']:>13} {m['mass_fraction']:8.4f} {m['mass_kg']:10.1f} "
                  f"{m['pendulum_length_m']:8.4f} {h:>8} {hh:>9}")
        f = s["fixed"]
        print(f"  fixed mass m_0/m {f['mass_fraction']:.4f} ({f['mass_kg']:.1f} kg) at z {f['height_m']:.4f} m")
    print("masses in kg: section mass fractions times the tank's liquid mass (strip model); heights in the tank frame (z up)")
    return 0


def cmd_loadshift(a):
    from .report import loadshift as ls
    from .tank.configs import resolve

    for f in a.fill:
        _finite("--fill", f, 0.0, 1.0, "in (0, 1]")
        if f <= 0:
            raise TankmjError("--fill", "must be > 0 for a load-shift comparison")
    _finite("--amax", a.amax, 0.0, 1.0, "an acceleration in g in (0, 1]")
    if a.amax <= 0:
        raise TankmjError("--amax", "must be > 0")
    if not (2 <= a.points <= 50):
        raise TankmjError("--points", f"must be in [2, 50], got {a.points}")
    if not a.out.lower().endswith(".png"):
        raise TankmjError("--out", f"must be a .png file, got {a.out!r}")
    rho = _density(a.density)
    tanks = {}
    for c in a.configs:
        t = resolve(c)
        tanks[t.name] = t
    import numpy as np

    accels = np.linspace(0.0, a.amax, a.points)
    print(f"load shift for {', '.join(tanks)} at fills {', '.join(f'{f:g}' for f in a.fill)}", file=sys.stderr)
    data = ls.compute(tanks, a.fill, accels, rho, progress=ls.stderr_progress)
    _atomic_write(Path(a.out), lambda tmp: ls.plot(data, list(tanks), a.fill, accels, tmp))
    print(f"wrote {a.out}")
    if a.csv:
        _atomic_write(Path(a.csv), lambda tmp: ls.write_csv(data, accels, tmp))
        print(f"wrote {a.csv}")
    return 0


def _progress_bar(prefix):
    def show(k, n, *rest):
        bar = "#" * int(30 * k / n)
        extra = f"  {rest[0]:.1f} s" if rest and isinstance(rest[0], float) and len(rest) == 1 else ""
        print(f"\r{prefix} [{bar:<30}] {k}/{n}{extra}", end="" if k < n else "\n", file=sys.stderr, flush=True)

    return show


def _rows_progress():
    """``progress(done, total, elapsed_s, eta_s)`` of a table's rows on stderr: a bar updated in place on a
    terminal, else one line per finished row."""
    tty = sys.stderr.isatty()

    def _hms(x: float) -> str:
        x = int(round(x))
        return f"{x // 3600}:{x % 3600 // 60:02d}:{x % 60:02d}" if x >= 3600 else f"{x // 60}:{x % 60:02d}"

    def show(k, n, elapsed, eta):
        eta_text = "?" if eta is None else _hms(eta)
        if tty:
            bar = "#" * int(30 * k / n) if n else ""
            print(f"\r\033[K  rows [{bar:<30}] {k}/{n}, elapsed {_hms(elapsed)}, ETA {eta_text}",
                  end="" if k < n else "\n", file=sys.stderr, flush=True)
        else:
            print(f"  rows {k}/{n} done, elapsed {_hms(elapsed)}, ETA {eta_text}", file=sys.stderr, flush=True)

    return show


def cmd_optimize(a, argv_text):
    from .optimize import output

    if a.what is None:
        raise TankmjError("optimize", "needs one of: pitch, roll, table-2-1, table-2-2, table-2-3")
    if a.what.startswith("table-"):
        from .optimize import tables

        t = a.what[len("table-"):].replace("-", ".")
        from .io import FolderLock, ensure_dir

        out = ensure_dir(a.out, "--out")
        if a.starts < 1:
            raise TankmjError("--starts", "must be >= 1")
        n_all = len(tables.thesis_rows(t))
        bad = [i for i in a.rows or [] if not 0 <= i < n_all]
        if bad:
            raise TankmjError("--rows", f"row indices are 0..{n_all - 1} (Table {t} has {n_all} rows), got {bad[0]}")
        # one writer per table and folder: a second one at once is refused (it would interleave the rows)
        with FolderLock(out / f".{tables.stem(t)}.lock", "--out",
                        f"another tankmj optimize {a.what} is writing to {out} (use another --out folder)"):
            return _optimize_table(a, t, out, n_all)
    if not a.out.lower().endswith(".toml"):
        raise TankmjError("--out", f"must be a .toml file, got {a.out!r}")
    if a.starts < 1:
        raise TankmjError("--starts", "must be >= 1")
    png = Path(a.out).with_suffix(".png")
    if a.what == "pitch":
        from .optimize.pitch import OBJECTIVES, PitchProblem

        if a.objective not in OBJECTIVES:
            raise TankmjError("--objective", f"unknown objective {a.objective!r}; allowed: {', '.join(OBJECTIVES)}")
        _finite("--fill", a.fill, 0.0, 1.0, "in (0, 1)")
        lateral = a.lateral
        if lateral not in ("rectangular", "circular"):
            from .tank.configs import load_design

            lateral = load_design(lateral).roll
        prob = PitchProblem(a.objective, a.fill, a.ax, lateral=lateral, weights=tuple(a.weights))
        res = prob.solve(n_starts=a.starts, seed=a.seed, progress=_progress_bar("  starts"))
        _atomic_write(Path(a.out), lambda tmp: Path(tmp).write_text(output.pitch_design_toml(prob, res.x, argv_text)))
        sec = prob.build(res.x).long
        _atomic_write(png, lambda tmp: output.plot_sections(
            tmp, {"optimised": sec, "uniform, same volume": output.uniform_reference(prob)},
            f"{a.objective} optimum, fill {a.fill:g}, ax {a.ax:g} g (cf. thesis Fig. 2.10)"))
        rec = prob.record(res.x)
    else:
        from .optimize.roll import ROLL_OBJECTIVES, RollProblem, conicity
        from .tank.section import circular

        if a.objective not in ROLL_OBJECTIVES:
            raise TankmjError("--objective", f"unknown objective {a.objective!r}; allowed: {', '.join(ROLL_OBJECTIVES)}")
        if a.objective.startswith("sum"):
            if not a.fill_range:
                raise TankmjError("--fill-range", f"is required for {a.objective}")
            b1, b2 = a.fill_range
            if not (0 < b1 < b2 < 1):
                raise TankmjError("--fill-range", f"must satisfy 0 < B1 < B2 < 1, got {b1:g} {b2:g}")
            if a.fills < 2:
                raise TankmjError("--fills", "must be >= 2")
            import numpy as np

            fills = tuple(np.linspace(b1, b2, a.fills))
        else:
            if a.fill is None:
                raise TankmjError("--fill", f"is required for {a.objective}")
            _finite("--fill", a.fill, 0.0, 1.0, "in (0, 1)")
            fills = (a.fill,)
        prob = RollProblem(a.objective, fills, a.ay, weights=tuple(a.weights))
        res = prob.solve(n_starts=a.starts, seed=a.seed, progress=_progress_bar("  starts"))
        from .tank.configs import table_3_1

        _atomic_write(Path(a.out), lambda tmp: Path(tmp).write_text(
            output.roll_design_toml(prob, res.x, argv_text, table_3_1()["T3"]["L_m"])))
        sec = prob.build(res.x)
        ref = circular(2 * math.sqrt(prob.area / math.pi))
        _atomic_write(png, lambda tmp: output.plot_sections(
            tmp, {"optimised": sec, "circle, same area": ref}, f"{a.objective} optimum, ay {a.ay:g} g (Kang's generic arcs)", "y (m)"))
        rec = prob.record(res.x)
        rec.update(conicity(sec))
    if a.json:
        print(json.dumps({k: (v if not isinstance(v, float) or math.isfinite(v) else "inf") for k, v in rec.items()}))
    else:
        from .report.summary import optimum_lines

        for line in optimum_lines(a.what, a.objective, rec):
            print(line)
    print(f"wrote {a.out} and {png}; {res.feasible_starts}/{len(res.runs)} starts feasible, objective spread {res.spread:.3g}",
          file=sys.stderr if a.json else sys.stdout)
    return 0


def _optimize_table(a, t, out, n_all):
    from .optimize import tables

    store = tables.TableStore(out, t, a.starts, a.seed, restart=a.restart)
    n = n_all if not a.rows else len(set(a.rows))
    have = len(set(a.rows or range(n_all)) & store.rows.keys())
    print(f"Table {t}: {n} rows, {a.starts} SLSQP starts each, {a.workers or os.cpu_count()} processes"
          + (f"; {have} done before, in {store.json}" if have else ""), file=sys.stderr)
    try:
        rows, secs = tables.run_table(t, a.starts, a.seed, a.workers, a.rows, progress=_rows_progress(), store=store)
    except KeyboardInterrupt as e:  # the finished rows are in the store: a rerun resumes from them
        kept = len(set(a.rows or range(n_all)) & store.rows.keys())
        print(f"tankmj: {interrupts.describe(e)}: {kept} of {n} rows of Table {t} done"
              + (f", in {store.csv}; rerun the same command to resume" if kept else "; rerun the same command to start again"),
              file=sys.stderr)
        return interrupts.exit_code(e)
    _atomic_write(store.png, lambda tmp: tables.plot_table(store.ordered(), tmp, t))
    ok = sum(1 for r in rows if r.get("status") == "ok")
    print(f"wrote {store.csv} and .png: {ok}/{len(rows)} rows solved"
          + (f" ({len(rows) - have} now, {have} before)" if have else "") + f" in {secs:.0f} s")
    return 0


def cmd_run(a):
    from .sim.runner import run_one, stderr_progress
    from .sim.scenario import load_scenario

    scn = load_scenario(a.scenario, a.set)  # named for what it runs (the log, the summary, compare's labels)
    if a.out and not a.out.lower().endswith(".mcap"):
        raise TankmjError("--out", f"must be an .mcap file, got {a.out!r}")
    if a.out and str(Path(a.out).parent) not in ("", "."):  # runs/case4_T3.mcap: the folder made as report's --out is
        from .io import ensure_dir

        ensure_dir(Path(a.out).parent, "--out")
    quiet = a.json or not sys.stderr.isatty()
    from .io import strict_json

    # SIGTERM (timeout, schedulers) is a KeyboardInterrupt here too (main): the log is finalised as on Ctrl-C
    res = run_one(scn, out=a.out, progress=None if quiet else stderr_progress)
    from .vehicle.tire import vehicle_notes

    for note in vehicle_notes(scn.load_vehicle()):  # what of a tyre file the model does not do, once, after the
        print(f"tankmj: note: {note}", file=sys.stderr)  # run (a refused input stays one line)
    from .report import thesis_ref

    th = thesis_ref.for_run(res, scn.as_dict())
    if th is not None:
        res["thesis"] = th  # a run of a thesis case: its printed values beside ours (docs/validation.md explains)
    # a diverged simulation is a result (its status, why, no metrics), but not a run a script should go on
    # with: exit 1 (2 is a bad input), with the log finalised and the reason on stderr
    code = 1 if res["status"] == "diverged" else 0
    if code:
        print(f"tankmj run: the simulation diverged, no metrics: {res['message']}", file=sys.stderr)
    if a.json:
        print(strict_json(res))
        return code
    from .report.summary import summary_lines

    for line in summary_lines(res, scn.as_dict()):
        print(line)
    if th is not None and res["metrics"]:  # (a diverged run has no numbers to put beside the thesis's)
        for line in thesis_ref.format_for_run(th):
            print(line)
    if a.out:
        print(f"  log: {a.out} (open it in Foxglove: File > Open local file)")
    return code


def cmd_critical_speed(a):
    from .io import strict_json
    from .sim.critical import critical_speed

    quiet = a.json or not sys.stderr.isatty()
    prog = None if quiet else (lambda v, f: print(f"  {v:7.2f} km/h: {'lift-off' if f else 'passes'}", file=sys.stderr))
    res = critical_speed(a.scenario, a.set, a.lo, a.hi, a.tol, progress=prog)
    if a.json:
        print(strict_json(res))
        return 0
    v = res["critical_speed_kmh"]
    print(f"critical speed: {v:.2f} km/h (bracket {res['bracket_kmh'][0]:.2f}-{v:.2f}, {len(res['runs'])} runs)"
          if v is not None else f"critical speed: none ({res['note']})")
    return 0


def cmd_report(a):
    from .report.runplots import report

    if not Path(a.file).is_file():  # (its default --out is named after the file)
        raise TankmjError(str(a.file), "is not a file: give a run log (.mcap) written by tankmj run")
    out = Path(a.out) if a.out else Path(a.file).with_suffix("")
    res = report(a.file, out)
    print(f"wrote {len(res['files'])} files to {out}")
    return 0


def cmd_compare(a):
    from .report.runplots import compare

    res = compare(a.files, Path(a.out), labels=a.labels)
    print(f"wrote {len(res['files'])} files to {a.out}")
    md = [f for f in res["files"] if str(f).endswith(".md")]
    if md:
        print(Path(md[0]).read_text())
    return 0


def cmd_validate(a):
    from .report.validate import validate

    res = validate(out=Path(a.out) if a.out else None, workers=a.workers, recalibrate=a.recalibrate,
                   progress=None if a.json else _stderr, calibration_path=Path(a.calibration) if a.calibration else None)
    if a.json:
        from .io import strict_json

        print(strict_json({k: v for k, v in res.items() if k != "text"}))
    else:
        print(res["text"])
    return 0


def _stderr(msg):
    print(msg, file=sys.stderr, flush=True)


# --- tankmj cache info | clear: the user's liquid-table cache (tankmj.liquid.cache) ----------------


def _cache_parser(sub):
    c = sub.add_parser("cache", help="the liquid-table cache: where it is, what it holds; clear it; compile the "
                                     "kernels ahead of use")
    csub = c.add_subparsers(dest="action", parser_class=_Parser)
    ci = csub.add_parser("info", help="cache folder, number of entries, total size")
    ci.add_argument("--verbose", "-v", action="store_true", help="one line per entry")
    ci.add_argument("--json", action="store_true", help="print one JSON object")
    csub.add_parser("clear", help="remove every liquid-table entry")
    cb = csub.add_parser("build", help="compile the kernels of tankmj's first uses now (a regular install did it "
                                       "while it was built; an editable one compiles at first use)")
    cb.add_argument("--scenarios", type=Path, default=None,
                    help="the repository's scenarios/ folder (default: ./scenarios)")


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024


def cmd_cache(a):
    from . import paths
    from .liquid import cache

    folder = cache.tables_dir()
    if a.action is None:
        raise TankmjError("cache", "needs one of: info, clear, build")
    if a.action == "build":
        return _cache_build(a.scenarios)
    for d in (paths.cache_root(), folder):
        if d.exists() and not d.is_dir():
            raise TankmjError("cache", f"{d} is not a folder (set TANKMJ_CACHE_DIR to another place)")
    try:
        if a.action == "clear":
            n = cache.clear()
            print(f"removed {n} liquid-table entr{'y' if n == 1 else 'ies'} from {folder}")
            return 0
        ents = cache.entries()
    except OSError as e:
        raise TankmjError("cache", f"{folder}: {e.strerror or e}") from None
    total = sum(e["bytes"] for e in ents)
    numba = str(paths.numba_cache_dir())
    kern = paths.numba_cache_usage(Path(numba))
    damaged = sum(1 for e in ents if "problem" in e)
    if a.json:
        print(json.dumps({"root": str(paths.cache_root()), "tables": str(folder), "entries": len(ents), "bytes": total,
                          "damaged": damaged, "enabled": cache.enabled(), "numba_cache_dir": numba,
                          "numba_files": kern.files, "numba_bytes": kern.bytes,
                          "numba_other_versions": kern.others, "numba_other_versions_bytes": kern.others_bytes,
                          **({"list": ents} if a.verbose else {})}, indent=1))
        return 0
    print(f"cache: {paths.cache_root()}")
    print(f"liquid tables: {folder}: {len(ents)} entr{'y' if len(ents) == 1 else 'ies'}, {_size(total)}"
          + (f", {damaged} damaged (rebuilt when next needed; tankmj cache info -v lists them)" if damaged else "")
          + ("" if cache.enabled() else f" (disabled by {cache.ENV_DISABLE})"))
    print(f"numba kernels: {numba}: {kern.files} files, {_size(kern.bytes)} (compiled once per version of "
          f"tankmj's sources)" + (f"; {kern.others} other version{'s' if kern.others != 1 else ''} beside it, "
                                  f"{_size(kern.others_bytes)}" if kern.others else ""))
    if a.verbose:
        for e in ents:
            if "problem" in e:
                print(f"  {e['key'][:12]}  {_size(e['bytes']):>9}  {e['problem']}")
            else:
                print(f"  {e['key'][:12]}  {e['tank']:<12} fill {e['fill']:.3f}  {e['density_kg_m3']:g} kg/m^3  "
                      f"{e['nodes']:>6} nodes  {_size(e['bytes']):>9}  built in {e['build_s']:.1f} s  {e['created']}")
    return 0


def _cache_build(scenarios):
    from . import paths, precompile

    folder = scenarios if scenarios is not None else Path("scenarios")
    if not (folder / "thesis" / "case4_T3.toml").is_file():
        raise TankmjError("cache build: --scenarios", f"{folder} is not the repository's scenarios/ folder (it has no "
                          "thesis/case4_T3.toml)")
    _stderr(f"compiling the kernels of {len(precompile.USES)} first uses into {paths.numba_cache_dir()} "
            "(1-3 minutes on 2 cores)")
    start = time.monotonic()
    res = precompile.build(folder.resolve(), say=_stderr)
    bad = [o for o in res if not o.ok]
    print(f"compiled the kernels of {len(res) - len(bad)} of {len(res)} first uses in {time.monotonic() - start:.0f} s")
    return 1 if bad else 0


def cmd_log(a):
    from .log import read_metadata, read_run

    runs = read_run(a.file)
    meta = read_metadata(a.file)
    print(f"{a.file}:")
    import textwrap

    for topic, msgs in runs.items():
        span = f"{msgs[0][0]:.2f} .. {msgs[-1][0]:.2f} s" if msgs else "empty"
        fields = list(msgs[0][1]) if msgs else []
        print(f"  {topic:12} {len(msgs):7d} messages, {span}, {len(fields)} fields")
        if fields:  # the names a script or Foxglove plot reads (e.g. /vehicle.ltr)
            print(textwrap.fill(", ".join(fields), width=110, initial_indent="    ", subsequent_indent="    "))
    for name, rec in meta.items():
        keys = ", ".join(sorted(rec)[:8])
        print(f"  metadata {name}: {keys}{' ...' if len(rec) > 8 else ''}")
        if name == "run_status":
            print(f"    log: {rec.get('status')}; simulation: {rec.get('simulation', '?')} {rec.get('simulation_message', '')}".rstrip())
    return 0


def main(argv=None) -> int:
    """The command (module imports are light, the subcommands import what they need, so that a Ctrl-C or a
    SIGTERM at start-up also ends in one line). SIGTERM is this function's from its first line to its
    return when called in the main thread: it raises :class:`tankmj.interrupts.Terminated`, a KeyboardInterrupt, so every
    command stops on it as on Ctrl-C; the sweep command installs its own handling inside (the queue
    stopped, runs in flight given a moment) and restores this one. Exit status after a signal: 128 + its
    number (130 SIGINT, 143 SIGTERM)."""
    import signal
    import threading

    old = signal.signal(signal.SIGTERM, interrupts.raise_terminated) if threading.current_thread() is threading.main_thread() else None
    try:
        return _main(argv)
    except KeyboardInterrupt as e:  # before or after the command's own handling (parsing, imports, shutdown)
        print(f"tankmj: {interrupts.describe(e)}", file=sys.stderr)
        return interrupts.exit_code(e)
    except Exception as e:  # an interrupt that became another error (one during a C extension's import)
        k = interrupts.cause(e)
        if k is None:
            raise
        print(f"tankmj: {interrupts.describe(k)}", file=sys.stderr)
        return interrupts.exit_code(k)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


#: what each command imports before it starts, with SIGINT / SIGTERM held (tankmj.interrupts.deferred): a
#: Ctrl-C that lands inside a library's import can be swallowed by the library (the command then ran on as
#: if nothing came) or turned into another error (a traceback); held, it acts once the imports are done
_IMPORTS = {
    "tank": ("tankmj.liquid.table", "tankmj.tank.configs"), "loadshift": ("tankmj.liquid.table", "matplotlib"),
    "slosh": ("tankmj.liquid.slosh",), "run": ("tankmj.sim.runner",), "log": ("tankmj.log",),
    "report": ("tankmj.report.runplots",), "compare": ("tankmj.report.runplots",),
    "validate": ("tankmj.report.validate", "tankmj.sim.runner"),
    "sweep": ("tankmj.sweep.orchestrate", "tankmj.sim.runner"), "sweep-report": ("tankmj.report.sweepmaps",),
    "optimize": ("tankmj.optimize.tables", "tankmj.optimize.roll", "matplotlib"),
}


def _import_for(a) -> None:
    import importlib

    names = list(_IMPORTS.get(a.cmd, ()))
    if a.cmd == "sweep" and getattr(a, "dask", None):
        names.append("distributed")
    with interrupts.deferred():
        for name in names:
            try:
                importlib.import_module(name)
            except ImportError:  # the command says what is missing when it needs it (e.g. dask)
                pass


def _main(argv=None) -> int:
    parser = _build_parser()
    a = parser.parse_args(argv)
    try:
        _import_for(a)
        if a.cmd == "tank":
            return cmd_tank(a)
        if a.cmd == "loadshift":
            return cmd_loadshift(a)
        if a.cmd == "slosh":
            return cmd_slosh(a)
        if a.cmd == "run":
            return cmd_run(a)
        if a.cmd == "critical-speed":
            return cmd_critical_speed(a)
        if a.cmd == "log":
            return cmd_log(a)
        if a.cmd == "report":
            return cmd_report(a)
        if a.cmd == "compare":
            return cmd_compare(a)
        if a.cmd == "validate":
            return cmd_validate(a)
        if a.cmd == "sweep":
            from .sweep_cli import cli_sweep

            return cli_sweep(a)
        if a.cmd == "sweep-report":
            from .sweep_cli import cli_sweep_report

            return cli_sweep_report(a)
        if a.cmd == "cache":
            return cmd_cache(a)
        if a.cmd == "fmu":
            from .fmu.cli import cli_fmu

            return cli_fmu(a)
        if a.cmd == "optimize":
            return cmd_optimize(a, "tankmj " + " ".join(sys.argv[1:] if argv is None else argv))
        parser.print_help()
        print("tankmj: error: a command is required (the list above; tankmj COMMAND --help for one)", file=sys.stderr)
        return 2
    except TankmjError as e:
        print(f"tankmj: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(f"tankmj: {interrupts.describe(e)}", file=sys.stderr)
        return interrupts.exit_code(e)
    except BrokenPipeError:  # output piped into e.g. head: stop quietly
        sys.stderr = open(os.devnull, "w")
        return 0


def entry():
    """The ``tankmj`` program: :func:`main`, then exit with its code. The command's work is done when
    main returns, so a SIGTERM or Ctrl-C during the interpreter's shutdown (multiprocessing's clean-up can
    take a moment) is ignored rather than turning a finished command into a signal death; after an
    interrupt (130, 143) the program exits at once (``os._exit``, below). A numba
    compilation of more than ~2 s says so on stderr (:mod:`tankmj.compilenote`); an interrupt Python could
    only print and drop (inside a callback while numba compiles) is sent again
    (:func:`tankmj.interrupts.keep_swallowed`)."""
    from .compilenote import install_on_numba_import

    install_on_numba_import()
    interrupts.keep_swallowed()  # an interrupt raised inside a callback (numba compiling) is not dropped
    code = main()
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
        # After an interrupt the command's own clean-up is done (logs finalised, rows written, workers killed,
        # clusters closed): exit now. The interpreter's exit would first join threads still inside a compiled
        # call (the batch engine's stepping thread compiling its loop on a cold cache: 40 s measured), and
        # CPython turns exit 130 into a SIGINT death when a KeyboardInterrupt once left an exec() of a string,
        # even one the command caught (pythonrun.c, run_eval_code_obj).
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except Exception:
                pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
