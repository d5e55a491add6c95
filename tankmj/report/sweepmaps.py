"""PNG maps of a sweep's results (``tankmj sweep-report``): LTR, DLF, rollover threshold and RWA against
the swept axes, read from ``OUT/results.csv`` and ``OUT/sweep.json``."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

from ..errors import TankmjError
from ..io import atomic_write
from ..sweep.spec import label
from ..sweep.store import MANIFEST, RAN_STATUSES, REPORT, RESULTS, read_results


_LABELS = {
    "fill": "fill (fraction of the tank volume)",
    "speed_kmh": "speed (km/h)",
    "density_kg_m3": "liquid density (kg/m³)",
    "duration_s": "duration (s)",
    "settle_s": "settling time (s)",
    "timestep_s": "time step (s)",
    "steer.amplitude_deg": "steer amplitude (deg, front wheel)",
    "steer.ramp_s": "steer ramp time (s)",
    "steer.start_s": "steer start (s)",
    "steer.frequency_hz": "steer frequency (Hz)",
    "brake.pressure_psi": "brake treadle pressure (psi)",
    "brake.pressure_kpa": "brake treadle pressure (kPa)",
    "brake.start_s": "brake start (s)",
    "ltr_peak": "LTR peak (-)",
    "dlf_trailer_peak": "max trailer DLF (-)",
    "rwa": "rearward amplification (-)",
    "rollover_threshold_g": "rollover threshold (g)",
    "critical_speed_kmh": "critical entry speed (km/h)",
}
_UNITS = (("_kg_m3", "kg/m³"), ("_kmh", "km/h"), ("_deg", "deg"), ("_psi", "psi"), ("_kpa", "kPa"),
          ("_hz", "Hz"), ("_g", "g"), ("_m", "m"), ("_s", "s"))


def _axislabel(key: str) -> str:
    if key in _LABELS:
        return _LABELS[key]
    for suf, unit in _UNITS:
        if key.endswith(suf):
            return f"{key[: -len(suf)].replace('_', ' ')} ({unit})"
    return key


def _save_png(fig, path: Path) -> Path:
    """``fig`` written to ``path`` (atomically: a PNG is whole or absent) and closed."""
    import matplotlib.pyplot as plt

    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), what="out")
    finally:
        plt.close(fig)
    return path


def _num(s):
    try:
        v = float(s)
    except (TypeError, ValueError):
        return math.nan
    return v


def _is_numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) and len(values) > 1


def _series(rows, x, y, color, axes):
    """Lines of ``y`` against the numeric axis ``x``, one per value of the axis ``color`` (or one line);
    the other axes are split into separate line styles when they give <= 3 combinations, else averaged.
    Returns ([(label, color_index, style_index, xs, ys, ended_early)], note)."""
    others = [k for k in axes if k not in (x, color)]
    combos = list(itertools.product(*[[label(v) for v in axes[k]] for k in others]))
    split = 1 < len(combos) <= 3
    cvals = [label(v) for v in axes[color]] if color else [None]
    xs = axes[x]
    lines = []
    for ci, cv in enumerate(cvals):
        for si, combo in enumerate(combos if split else [None]):
            ys, early = [], []
            for xv in xs:
                sel = [r for r in rows if r[x] == label(xv) and (cv is None or r[color] == cv)
                       and (combo is None or all(r[k] == c for k, c in zip(others, combo)))]
                vals = [r["_y"] for r in sel if math.isfinite(r["_y"])]
                ys.append(sum(vals) / len(vals) if vals else math.nan)
                early.append(any(r["status"] != "completed" for r in sel if math.isfinite(r["_y"])))
            parts = ([f"{color} {cv}"] if color else []) + ([", ".join(f"{k} {c}" for k, c in zip(others, combo))] if combo else [])
            lines.append((", ".join(parts), ci if color else si, si, [float(v) for v in xs], ys, early))
    note = ""
    if others and not split and len(combos) > 1:
        note = f"mean over {', '.join(others)}"
    return lines, note


def _plot(ax, lines, ylabel, xlabel):
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    styles = ["-", "--", ":"]
    marked = False
    for label, ci, si, xs, ys, early in lines:
        ax.plot(xs, ys, styles[si % 3], marker="o", color=cmap(ci % 10), label=label or None)
    for label, ci, si, xs, ys, early in lines:  # after the lines: the legend lists this entry last
        ex = [(a, b) for a, b, e in zip(xs, ys, early) if e and math.isfinite(b)]
        if ex:
            ax.plot(*zip(*ex), "kx", markersize=9,
                    label=None if marked else "a run ended early (wheel lift-off, roll-over or stop)")
            marked = True
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if any(l[0] for l in lines) or marked:
        ax.legend(fontsize=8)


def _pick_color(axes, x, prefer=("tank", "cargo")):
    cands = [k for k in axes if k != x and len(axes[k]) > 1]
    for p in prefer:
        if p in cands:
            return p
    cands.sort(key=lambda k: (_is_numeric(axes[k]), len(axes[k])))
    return cands[0] if cands else None


def sweep_report(out_dir) -> list[Path]:
    """PNG maps of a sweep's results in ``out_dir/report/``; returns their paths.

    - ``ltr_peak_vs_fill.png``: LTR peak against fill, one line per tank;
    - ``ltr_dlf_vs_AXIS.png`` for each numeric axis: LTR peak and the largest trailer DLF against
      it, coloured by a second axis;
    - ``rollover_threshold_g_vs_fill.png`` / ``rwa_vs_speed_kmh.png`` when those columns exist, and
      ``critical_speed_kmh_vs_AXIS.png`` for each numeric axis of a ``[critical_speed]`` sweep.

    - ``map_METRIC_X_by_Y.png``: heat maps (:func:`heat_maps`) of the LTR peak, the rollover margin and the
      largest trailer DLF over two axes, faceted over a third; ``summary.md``: the worst cases (:func:`worst_cases`).

    Other axes give separate line styles when they make <= 3 combinations, else are averaged (the
    title says so). Runs that did not run (invalid, failed, diverged, error) are left out; runs that
    ended early (a wheel lift-off ...) are marked with a cross.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    mp = out / MANIFEST
    if not mp.is_file():
        raise TankmjError("out", f"{mp} does not exist (not a sweep output folder?)")
    try:
        man = json.loads(mp.read_bytes().decode("utf-8"))
        axes = {k: v for k, v in man["axes"]}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise TankmjError("out", f"{mp} cannot be read as a sweep manifest ({type(e).__name__}: {e})") from None
    rows = [r for r in read_results(out) if r["status"] in RAN_STATUSES]
    if not rows:
        raise TankmjError("out", f"{out / RESULTS} has no finished runs to plot")
    cols = set(rows[0])
    # the runs' own trailer rule (tankmj.metrics.peaks, from the layout); results files from before it: axles 4-5
    trailer = (["dlf_trailer_peak"] if "dlf_trailer_peak" in cols
               else [c for c in cols if c.startswith(("dlf_peak.axle4", "dlf_peak.axle5"))])
    for r in rows:
        r["dlf_trailer_peak"] = max((_num(r[c]) for c in trailer), default=math.nan)
    try:
        (out / REPORT).mkdir(exist_ok=True)
    except OSError as e:
        raise TankmjError("out", f"cannot create {out / REPORT}: {e.strerror or e}") from None
    made = []
    title = man.get("sweep", out.name)

    def figure(name, x, metrics_, color, suptitle):
        fig, axs = plt.subplots(1, len(metrics_), figsize=(6.2 * len(metrics_), 4.6), squeeze=False)
        notes = set()
        for ax, m in zip(axs[0], metrics_):
            for r in rows:
                r["_y"] = _num(r.get(m))
            lines, note = _series(rows, x, m, color, axes)
            notes.add(note)
            _plot(ax, lines, _axislabel(m), _axislabel(x))
        note = "; ".join(n for n in notes if n)
        fig.suptitle(suptitle + (f"\n({note})" if note else ""), fontsize=10)
        fig.tight_layout()
        made.append(_save_png(fig, out / REPORT / name))

    def has(m):  # a column with numbers (a [critical_speed] sweep's rows leave the run metrics empty)
        return m in cols and any(math.isfinite(_num(r.get(m))) for r in rows)

    if "fill" in axes and _is_numeric(axes["fill"]) and has("ltr_peak"):
        color = "tank" if "tank" in axes and len(axes["tank"]) > 1 else None
        tank = "" if color else f", tank {axes['tank'][0] if 'tank' in axes else man.get('base_tank')}"
        figure("ltr_peak_vs_fill.png", "fill", ["ltr_peak"], color, f"{title}: LTR peak against fill{tank}")
    for x, vals in axes.items():
        if not _is_numeric(vals) or not has("ltr_peak"):
            continue
        color = _pick_color(axes, x)
        figure(f"ltr_dlf_vs_{x.replace('.', '_')}.png", x, ["ltr_peak", "dlf_trailer_peak"], color,
               f"{title}: LTR peak and max trailer DLF against {x}" + (f", by {color}" if color else ""))
    made += heat_maps(rows, axes, out / REPORT, title)
    made += threshold_maps(rows, axes, out / REPORT, title)
    if has("critical_runs"):  # a [critical_speed] sweep (its rows may all be without a bracket)
        made.append(critical_speeds(rows, axes, out / REPORT / "summary.md", title))
    else:
        made.append(worst_cases(rows, axes, out / REPORT / "summary.md", title))
    searched = [("critical_speed_kmh", x) for x in axes]  # a [critical_speed] sweep: against each numeric axis
    for m, x in (("rollover_threshold_g", "fill"), ("rwa", "speed_kmh"), *searched):
        if x in axes and _is_numeric(axes[x]) and has(m):
            color = _pick_color(axes, x)
            figure(f"{m}_vs_{x}.png", x, [m], color, f"{title}: {_axislabel(m)} against {x}"
                   + (f", by {color}" if color else ""))
    return made


# --- heat maps and the worst cases -------------------------------------------------------------------------

_ENDED = {"wheel_lift_off": "L", "rolled_over": "R", "stopped": "S"}
MARKS_NOTE = "L: a wheel lifted off (r: by roll, p: by pitch load transfer), R: rolled over, S: stopped"


def _ended_mark(r) -> str:
    """A cell's mark of a run that ended early: L / R / S, a lift-off with its cause's letter (``Lr``, ``Lp``:
    the results' ``lift_off_cause``)."""
    c = _ENDED.get(r["status"], "")
    cause = r.get("lift_off_cause") or ""
    return c + cause[:1] if c == "L" and cause else c
# metric, label, colour map, worst = max (True) or min (False)
_MAP_METRICS = (("ltr_peak", "LTR peak (-)", "magma_r", True),
                ("rollover_margin", "rollover margin 1 - LTR peak (-; 0: a wheel lifted)", "RdYlGn", False),
                ("dlf_trailer_peak", "max trailer DLF (-)", "viridis_r", True))


def _map_axes(axes) -> list[tuple[str, str, str | None]]:
    """The (x, y, facet) triples to draw: x the axis with most values, y the fill (else the next with most
    values), faceted over the tank (else the next); and brake pressure x fill when both are swept."""
    var = sorted((k for k in axes if len(axes[k]) > 1), key=lambda k: -len(axes[k]))
    num = [k for k in var if _is_numeric(axes[k])]
    if len(num) < 2 and not (len(num) == 1 and len(var) >= 2):
        return []
    out = []
    x = num[0]
    y = "fill" if "fill" in num and x != "fill" else next(k for k in var if k != x)
    rest = [k for k in var if k not in (x, y)]
    facet = "tank" if "tank" in rest else (rest[0] if rest else None)
    out.append((x, y, facet))
    pk = next((k for k in num if k.startswith("brake.pressure")), None)
    if pk and "fill" in num and pk not in (x, y):
        rest = [k for k in var if k not in (pk, "fill")]
        out.append((pk, "fill", "tank" if "tank" in rest else (rest[0] if rest else None)))
    return out


def heat_maps(rows, axes, folder: Path, title: str) -> list[Path]:
    """Heat maps of the LTR peak, the rollover margin (1 - LTR peak: 0 when a wheel lifted) and the largest
    trailer DLF over the axis pairs of :func:`_map_axes`, one panel per value of the facet axis; each cell is
    the worst case over the other axes (the largest LTR and DLF, the smallest margin), and is marked L / R /
    S when a run in it ended at a wheel lift-off, a roll-over or a stop."""
    import matplotlib.pyplot as plt
    import numpy as np

    for r in rows:
        ltr = _num(r.get("ltr_peak"))
        r["rollover_margin"] = 0.0 if r["status"] in ("wheel_lift_off", "rolled_over") else 1.0 - ltr
    made = []
    for x, y, facet in _map_axes(axes):
        xs, ys = [label(v) for v in axes[x]], [label(v) for v in axes[y]]
        fs = [label(v) for v in axes[facet]] if facet else [None]
        others = [k for k in axes if k not in (x, y, facet) and len(axes[k]) > 1]
        for m, mlabel, cmap, worst_max in _MAP_METRICS:
            grids, marks = [], []
            for f in fs:
                Z = np.full((len(ys), len(xs)), np.nan)
                M = [["" for _ in xs] for _ in ys]
                for r in rows:
                    if facet and r[facet] != f:
                        continue
                    try:
                        i, j = ys.index(r[y]), xs.index(r[x])
                    except ValueError:
                        continue
                    v = _num(r.get(m))
                    if math.isfinite(v):
                        Z[i, j] = v if not math.isfinite(Z[i, j]) else (max if worst_max else min)(Z[i, j], v)
                    c = _ended_mark(r)
                    if c and c not in M[i][j]:
                        M[i][j] += c
                grids.append(Z)
                marks.append(M)
            allz = np.concatenate([g.ravel() for g in grids])
            if not np.isfinite(allz).any():
                continue
            lo, hi = float(np.nanmin(allz)), float(np.nanmax(allz))
            if m == "rollover_margin":
                lo, hi = 0.0, max(hi, 1e-3)
            nf = len(fs)
            ncol = min(nf, max(1, math.ceil(math.sqrt(nf))), 3)
            nrow = (nf + ncol - 1) // ncol
            fig, axs = plt.subplots(nrow, ncol, figsize=(max(6.5, 0.55 * len(xs) * ncol + 2.8), max(4.0, 0.5 * len(ys) * nrow + 2.2)),
                                    squeeze=False, constrained_layout=True)
            im = None
            for k, (f, Z, M) in enumerate(zip(fs, grids, marks)):
                ax = axs[k // ncol][k % ncol]
                im = ax.imshow(Z, origin="lower", aspect="auto", cmap=cmap, vmin=lo, vmax=hi)
                ax.set_xticks(range(len(xs)), [_short(v) for v in xs], fontsize=7)
                ax.set_yticks(range(len(ys)), [_short(v) for v in ys], fontsize=7)
                ax.set_xlabel(_axislabel(x), fontsize=8)
                ax.set_ylabel(_axislabel(y), fontsize=8)
                if facet:
                    ax.set_title(f"{facet} = {f}", fontsize=9)
                if len(xs) * len(ys) <= 200:
                    for i in range(len(ys)):
                        for j in range(len(xs)):
                            if math.isfinite(Z[i, j]):
                                txt = f"{Z[i, j]:.2f}" + (f"\n{M[i][j]}" if M[i][j] else "")
                                light = (Z[i, j] - lo) / (hi - lo or 1.0)
                                dark = light > 0.6 if cmap.endswith("_r") else light < 0.4
                                if cmap == "RdYlGn":
                                    dark = False
                                ax.text(j, i, txt, ha="center", va="center", fontsize=6,
                                        color="white" if dark else "black")
            for k in range(nf, nrow * ncol):
                axs[k // ncol][k % ncol].axis("off")
            fig.colorbar(im, ax=axs, shrink=0.9, label=mlabel.split(" (")[0])
            note = (f"worst case over {', '.join(others)}; " if others else "") + MARKS_NOTE
            fig.suptitle(f"{title}: {mlabel}\n({note})", fontsize=9)
            made.append(_save_png(fig, folder / f"map_{m}_{_fname(x)}_by_{_fname(y)}.png"))
    return made


def _short(v: str) -> str:
    try:
        f = float(v)
    except ValueError:
        return v
    return f"{f:g}"


def _fname(k: str) -> str:
    return k.replace(".", "_")


def worst_cases(rows, axes, path: Path, title: str, n: int = 15) -> Path:
    """``summary.md``: the sweep's runs by status, and the ``n`` worst as a markdown table with their axis
    values: the runs that lifted a wheel or rolled over first (the earliest first), then the largest LTR
    peak and trailer DLF."""
    keys = [k for k in axes if len(axes[k]) > 1] or list(axes)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1

    def key(r):  # ended early first (the earliest lift-off first), then the largest LTR peak and DLF
        a, b, t = _num(r.get("ltr_peak")), _num(r.get("dlf_trailer_peak")), _num(r.get("lift_off_t_s"))
        early = r["status"] in ("wheel_lift_off", "rolled_over")
        return (not early, t if early and math.isfinite(t) else math.inf,
                -(a if math.isfinite(a) else -1), -(b if math.isfinite(b) else -1))

    worst = sorted(rows, key=key)[:n]
    cols = ["run"] + keys + ["status", "LTR peak", "margin", "trailer DLF", "lift-off wheel", "cause", "lift-off t (s)"]
    lines = [f"# {title}: worst cases", "",
             f"{len(rows)} runs: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) + ".", "",
             f"The {len(worst)} worst runs: those that lifted a wheel or rolled over first (earliest first), then "
             "the largest LTR peak and trailer DLF; margin = 1 - LTR peak (0 at a wheel lift-off).", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in worst:
        ltr, dlf, t = _num(r.get("ltr_peak")), _num(r.get("dlf_trailer_peak")), _num(r.get("lift_off_t_s"))
        cells = [r["run_id"]] + [_short(r[k]) for k in keys] + [r["status"], f"{ltr:.3f}", f"{r['rollover_margin']:.3f}",
                                                                 f"{dlf:.3f}", r.get("lift_off_wheel") or "",
                                                                 r.get("lift_off_cause") or "",
                                                                 f"{t:.2f}" if math.isfinite(t) else ""]
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text), what="out")
    return path


def critical_speeds(rows, axes, path: Path, title: str) -> Path:
    """``summary.md`` of a ``[critical_speed]`` sweep: every search, the lowest critical speed first, with
    its bracket, its runs and the wheel that lifted at the critical speed (and why); a search without a
    bracket last, with its note."""
    keys = [k for k in axes if len(axes[k]) > 1] or list(axes)

    def key(r):
        v = _num(r.get("critical_speed_kmh"))
        return v if math.isfinite(v) else math.inf

    cols = ["run"] + keys + ["critical speed (km/h)", "bracket (km/h)", "runs", "lift-off wheel", "cause", "note"]
    lines = [f"# {title}: critical speeds", "",
             f"{len(rows)} searches, the lowest critical entry speed first (the lowest speed tried at which a wheel "
             "lifted or a cone was hit; the bracket's low end passed).", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in sorted(rows, key=key):
        v, lo = _num(r.get("critical_speed_kmh")), _num(r.get("critical_bracket_lo_kmh"))
        cells = [r["run_id"]] + [_short(r[k]) for k in keys] + [
            f"{v:.2f}" if math.isfinite(v) else "none", f"{lo:.2f}-{v:.2f}" if math.isfinite(v) else "",
            str(r.get("critical_runs") or ""), r.get("critical_lift_off_wheel") or "", r.get("critical_lift_off_cause") or "",
            r.get("message") or ""]
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text), what="out")
    return path


# --- the lift-off threshold ---------------------------------------------------------------------------------

STEER_AXES = ("steer.amplitude_deg",)


def lift_thresholds(rows, axes, steer: str, cell_keys) -> dict:
    """Per cell (the values of ``cell_keys``, a tuple) the least ``steer`` at which a run lifted a wheel or
    rolled over, and that run's ``lift_off_cause``: ``{cell: (steer, cause)}``; a cell none of whose runs lifted
    maps to ``(None, None)``. The runs of a cell at one steer may differ in the other axes: the least steer of
    any of them (the worst case), its earliest lift-off's cause."""
    out: dict = {}
    for r in rows:
        cell = tuple(r[k] for k in cell_keys)
        out.setdefault(cell, (None, None, None))
        if r["status"] not in ("wheel_lift_off", "rolled_over"):
            continue
        a, t = _num(r[steer]), _num(r.get("lift_off_t_s"))
        best = out[cell]
        if best[0] is None or a < best[0] or (a == best[0] and math.isfinite(t) and (best[2] is None or t < best[2])):
            out[cell] = (a, r.get("lift_off_cause") or None, t if math.isfinite(t) else None)
    return {k: (v[0], v[1]) for k, v in out.items()}


def threshold_maps(rows, axes, folder: Path, title: str) -> list[Path]:
    """``threshold_STEER_by_fill.png``: the first steer that lifts a wheel (the least swept steer amplitude at
    which a run lifted a wheel or rolled over), per fill (y) and the remaining numeric axis with most values (x,
    e.g. the brake pressure; none: one column), one panel per tank (and per liquid model when it is swept); each
    cell says the cause (r: roll, p: pitch load transfer), ">max" when no run lifted. With both liquid models
    swept, a cell whose threshold or cause differs between them is marked "*". Needs a swept steer axis and fill."""
    import matplotlib.pyplot as plt
    import numpy as np

    steer = next((k for k in STEER_AXES if k in axes and len(axes[k]) > 1 and _is_numeric(axes[k])), None)
    if steer is None or "fill" not in axes:
        return []
    ys = [label(v) for v in axes["fill"]]
    rest = [k for k in axes if k not in (steer, "fill", "tank", "liquid_model") and len(axes[k]) > 1 and _is_numeric(axes[k])]
    xk = max(rest, key=lambda k: len(axes[k])) if rest else None
    xs = [label(v) for v in axes[xk]] if xk else [""]
    tanks = [label(v) for v in axes["tank"]] if "tank" in axes else [None]
    models = [label(v) for v in axes["liquid_model"]] if "liquid_model" in axes else [None]
    keys = tuple(k for k in ("tank", "liquid_model") if k in axes) + ("fill",) + ((xk,) if xk else ())
    th = lift_thresholds(rows, axes, steer, keys)

    def cell(t, mdl, y, x):
        k = tuple(v for v, on in ((t, "tank" in axes), (mdl, "liquid_model" in axes)) if on) + (y,) + ((x,) if xk else ())
        return th.get(k, (None, None)), k in th

    smax = max(_num(v) for v in axes[steer])
    panels = [(t, mdl) for t in tanks for mdl in models]
    ncol = min(len(panels), len(models) if len(models) > 1 else 3)
    nrow = (len(panels) + ncol - 1) // ncol
    fig, axs = plt.subplots(nrow, ncol, figsize=(max(6.0, (0.9 * len(xs) + 2.5) * ncol), max(3.5, (0.6 * len(ys) + 1.8) * nrow)),
                            squeeze=False, constrained_layout=True)
    im = None
    for n, (t, mdl) in enumerate(panels):
        ax = axs[n // ncol][n % ncol]
        Z = np.full((len(ys), len(xs)), np.nan)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                (a, cause), ran = cell(t, mdl, y, x)
                if not ran:
                    continue
                Z[i, j] = a if a is not None else smax * 1.05
                txt = (f"{a:g}" + (f"\n{cause[:1]}" if cause else "")) if a is not None else f">{smax:g}"
                if len(models) > 1:
                    others = {cell(t, o, y, x)[0] for o in models}
                    if len(others) > 1:
                        txt += " *"
                ax.text(j, i, txt, ha="center", va="center", fontsize=7)
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap="RdYlGn", vmin=min(_num(v) for v in axes[steer]), vmax=smax * 1.05)
        ax.set_xticks(range(len(xs)), [_short(v) for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [_short(v) for v in ys], fontsize=7)
        ax.set_xlabel(_axislabel(xk) if xk else "", fontsize=8)
        ax.set_ylabel(_axislabel("fill"), fontsize=8)
        ax.set_title(", ".join(f"{k} = {v}" for k, v in (("tank", t), ("liquid_model", mdl)) if v is not None), fontsize=9)
    for n in range(len(panels), nrow * ncol):
        axs[n // ncol][n % ncol].axis("off")
    fig.colorbar(im, ax=axs, shrink=0.9, label=f"first {_axislabel(steer)} that lifts")
    note = "r: lifted by roll, p: by pitch load transfer; >max: no run lifted" + (
        "; *: the liquid models disagree" if len(models) > 1 else "")
    fig.suptitle(f"{title}: the first steer that lifts a wheel\n({note})", fontsize=9)
    return [_save_png(fig, folder / f"threshold_{_fname(steer)}_by_fill.png")]
