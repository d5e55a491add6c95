"""What a new user meets first (issue 20, items 4-6): run names that follow the overrides, the thesis's
numbers only for the thesis's cases, summaries that fit the manoeuvre, and the small ones of the CLI."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tankmj.cli import main
from tankmj.report.summary import summary_lines
from tankmj.sim.naming import run_name
from tankmj.io import read_toml
from tankmj.report import thesis_ref
from tankmj.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def cli(*args, env=None, timeout=300):
    p = subprocess.run([sys.executable, "-m", "tankmj.cli", *args], capture_output=True, text=True, timeout=timeout,
                       env=env)
    return p.returncode, p.stdout, p.stderr


# --- names that follow the overrides -------------------------------------------------------------------------


def _name(path, *overrides):
    data = read_toml(path, "scenario")
    return run_name(str(data.get("name") or Path(path).stem), data, list(overrides))


def test_run_names_follow_the_overrides():
    c4, c2 = SCEN / "thesis" / "case4_T3.toml", SCEN / "thesis" / "case2_T5_brake10.toml"
    assert _name(c4) == "case4_T3"
    assert _name(c4, "tank=T1") == _name(c4, "tank=t1") == "case4_T1"
    assert _name(c4, "tank=T3") == "case4_T3"  # the file's own value: the same run
    assert _name(c4, "fill=0.7") == "case4_T3+fill=0.7"
    assert _name(c4, "tank=docs/examples/T3_two_baffles.toml") == "case4_T3_two_baffles"
    assert _name(c4, "vehicle=tri_axle_tank_semitrailer", "fill=0.3") == "case4_T3+vehicle=tri_axle_tank_semitrailer+fill=0.3"
    assert _name(c2, "brake.pressure_psi=30", "tank=T3") == "case2_T3_brake30"
    assert _name(c4, 'name="mine"', "tank=T1") == "mine"
    # the scenario itself carries the name, from the file and from Python alike
    from tankmj.api import scenario_with

    assert load_scenario(c4, ["tank=T1"]).name == scenario_with(c4, tank="T1").name == "case4_T1"
    assert load_scenario(c4).name == scenario_with(c4).name == "case4_T3"
    assert scenario_with(c2, set={"brake.pressure_psi": 30}).name == "case2_T5_brake30"


# --- the thesis's values only for the thesis's cases ----------------------------------------------------------


def test_every_thesis_scenario_is_its_case_by_its_conditions():
    """The [cases] conditions of thesis_results.toml against the shipped thesis scenarios: each file is the
    case its name says (caseN_<tank>...), found from its values, not its name."""
    for f in sorted((SCEN / "thesis").glob("case*.toml")):
        scn = load_scenario(f).as_dict()
        n, tank = int(f.stem[4]), f.stem.split("_")[1]
        assert n in thesis_ref.case_of(scn), f.name
        assert scn["tank"] == tank


@pytest.mark.parametrize("overrides, case4", [
    ([], True),
    (["tank=T1"], True),
    (["steer.amplitude_deg=1.51"], True),  # the calibrated steer of docs/validation.md
    (["duration_s=3", "timestep_s=1e-3"], True),
    (["vehicle=tri_axle_tank_semitrailer"], False),  # another vehicle
    (["tank=" + str(ROOT / "docs/examples/T3_two_baffles.toml")], False),  # a user's tank (T3's shape, baffles)
    (["fill=0.7"], False),
    (["tire_file=truck_335_65R22.5_G275MSA_95psi_MF5.tir"], False),
    (["liquid_model=slosh"], False),
    (["brake.pressure_psi=30"], False),
    (["speed_kmh=60"], False),
])
def test_case_4_only_for_its_vehicle_tanks_and_conditions(overrides, case4):
    scn = load_scenario(SCEN / "thesis" / "case4_T3.toml", overrides).as_dict()
    assert (4 in thesis_ref.case_of(scn)) == case4
    res = {"scenario": "x", "metrics": {}, "layout": None}
    th = thesis_ref.for_run(res, scn)
    if not case4:
        assert th is None or th["printed"] is None
    else:
        tank = scn["tank"]
        assert th["tank"] == tank and th["printed"]["ltr_peak"] == thesis_ref.reference()["ltr_peak"][tank]


def test_a_user_vehicle_file_prints_no_thesis_numbers(tmp_path):
    """A copy of the thesis vehicle under another file name is a user's vehicle: no thesis DLFs."""
    v = tmp_path / "my_truck.toml"
    v.write_text((ROOT / "tankmj/data/vehicles/thesis_tractor_semitrailer.toml").read_text())
    scn = load_scenario(SCEN / "thesis" / "case4_T3.toml", [f"vehicle={v}"]).as_dict()
    assert thesis_ref.case_of(scn) == [] and thesis_ref.for_run({"metrics": {}}, scn) is None


# --- summaries that fit the manoeuvre -------------------------------------------------------------------------


def _res(metrics):
    return {"scenario": "s", "status": "stopped", "message": "", "simulated_s": 10.0, "wall_s": 1.0,
            "layout": {"axle_names": ["axle1", "axle2"], "axle_unit": ["tractor", "trailer"]}, "metrics": metrics}


BRAKING = {"ltr_peak": 0.0, "ltr_trailer_peak": 0.0, "ay_tractor_peak_g": 0.0, "ay_trailer_peak_g": 0.0,
           "dlf_peak": {"axle2_left": 1.0, "axle2_right": 1.0}, "dlf_min": {"axle2_left": 1.0, "axle2_right": 1.0},
           "articulation_peak_deg": 0.0, "roll_tractor_peak_deg": 0.0, "roll_trailer_peak_deg": 0.0,
           "speed_end_kmh": 0.96, "brake_start_s": 1.19, "decel_mean_g": 0.165, "ax_trailer_min_g": -0.171,
           "braking_distance_m": 155.2, "braking_start_speed_kmh": 80.0, "braking_end_speed_kmh": 3.5, "braking_time_s": 13.1,
           "axle_load_ratio_min": {"axle1": 1.0, "axle2": 0.17}, "axle_load_ratio_max": {"axle1": 1.23, "axle2": 1.0},
           "wheels_locked": [], "liquid_shift_peak_m": [3.3, 0.0, 0.27], "liquid_pitch_moment_peak_kNm": 1177.0}


def test_a_braking_summary_says_how_it_braked():
    scn = load_scenario(SCEN / "standard" / "straight_braking.toml").as_dict()
    text = "\n".join(summary_lines(_res(BRAKING), scn))
    assert "LTR" not in text and "DLF" not in text  # a straight stop has no lateral response to report
    assert "mean deceleration 0.165 g, peak 0.171 g" in text and "braking from 80.0 km/h" in text
    assert "braking distance 155.2 m in 13.10 s, to a stop" in text
    assert "axle1 1.00/1.23, axle2 0.17/1.00" in text and "no wheel lifted off" in text
    lifted = {**BRAKING, "lift_off_wheel": "axle2_left", "lift_off_unit": "trailer", "lift_off_t_s": 2.5,
              "braking_end_speed_kmh": 40.0}
    text = "\n".join(summary_lines(_res(lifted), scn))
    assert "wheel lift-off: axle2_left (trailer) at 2.50 s" in text and "to 40.0 km/h at the run's end" in text


def test_a_steering_summary_keeps_its_lines_and_both_inputs_print_both():
    steer = load_scenario(SCEN / "standard" / "lane_change.toml").as_dict()
    text = "\n".join(summary_lines(_res(BRAKING), steer))
    assert "LTR peak" in text and "DLF peak / min (trailer)" in text and "braking" not in text
    both = load_scenario(SCEN / "thesis" / "case4_T3.toml").as_dict()
    text = "\n".join(summary_lines(_res(BRAKING), both))
    assert "LTR peak" in text and "mean deceleration" in text


# --- optimize: a readable optimum, the perimeter it reports ---------------------------------------------------


def test_pitch_optimum_reports_the_cross_section_perimeter_and_reads():
    """The 2D model's cross-section is the 2.44 m x H rectangle: its perimeter 2 (2.44 + H) (not 0; the
    DOT 406 limit is not applied to it), the longitudinal section's own beside it (the figure's number)."""
    from tankmj.report.summary import optimum_lines
    from tankmj.optimize.pitch import PitchProblem

    prob = PitchProblem("dx", 0.8, 0.6)
    chi = prob.starts(1, seed=0)[0]
    rec = prob.record(chi)
    assert rec["perimeter_m"] == pytest.approx(2 * (2.44 + chi[0]), rel=1e-12)
    assert rec["long_perimeter_m"] == pytest.approx(prob.build(chi).long.perimeter, rel=1e-12)
    assert rec["long_perimeter_m"] > 2 * chi[1]  # round a section of length L
    text = "\n".join(optimum_lines("pitch", "dx", rec))
    assert text.startswith("pitch optimum, objective dx:") and "{" not in text
    assert f"cross-section perimeter at full height (m; the DOT 406 limit 6.63 m, 3D tanks only): {rec['perimeter_m']:.4g}" in text


# --- the README's Python block runs and means what it says ---------------------------------------------------


def test_the_readmes_python_block_runs():
    import numpy as np

    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert "LiquidTable(solver, 0.5)" in blocks[0]  # the first block; "Results as tables" has its own (test_api.py)
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    state, table, got = ns["state"], ns["table"], ns["cg_and_inertia"]
    assert (ns["fx"], ns["fy"], ns["fz"]) == pytest.approx((0.4, -0.2, -1.0))  # the sign convention stated
    tol = table.summary()["max_cg_error_m"] + 1e-6
    np.testing.assert_allclose(got[:3], state.cg_m, atol=max(tol, 1e-3))  # the table agrees with the exact solve
    np.testing.assert_array_equal(ns["same"], got)
    I = state.inertia_cg_kgm2
    # the table is built to 2e-3 relative on its 200 check directions; this one may sit between them
    np.testing.assert_allclose(got[3:], [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]], rtol=5e-3, atol=5e-3 * I[1, 1])


def test_a_huge_acceleration_gives_the_limit_state_not_an_overflow():
    """solve(ax_g=1e300, ...) once overflowed |f| and returned a cg at height 0; only the direction matters."""
    import warnings

    import numpy as np

    from tankmj.liquid.solve import LiquidSolver
    from tankmj.tank.configs import config

    s = LiquidSolver(config("T3"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        big = s.solve(0.5, ax_g=1e300, ay_g=1e300)
    ref = s.solve(0.5, ax_g=1e6, ay_g=1e6)
    np.testing.assert_allclose(big.cg_m, ref.cg_m, atol=1e-6)
    assert big.volume_m3 == pytest.approx(0.5 * config("T3").volume, rel=1e-9)
    assert big.cg_m[2] == pytest.approx(1.02, abs=1e-6)  # a vertical free surface: the liquid spans the height


# --- slosh: bulkheads and baffles honoured; extreme fills refused in one line ---------------------------------

BOX = """
name = "box3"
source = "test: a 10 x 2.5 x 2 m box tank with two baffles (three equal bays)"
baffles_m = [-1.6666666666666667, 1.6666666666666667]
[longitudinal]
H_m = 2.0
L_m = 10.0
R1_m = "inf"
R2_m = 0
R3_m = "inf"
R4_m = 0
R5_m = "inf"
[roll]
kind = "rectangular"
width_m = 2.5
"""


class _ExactTable:
    """What vehicle_slosh asks of a table (mass, lookup), from exact solves: no table build."""

    def __init__(self, solver, fill):
        import numpy as np

        self.s, self.fill, self.np = solver, fill, np
        self.mass_kg = solver.solve_direction(np.array([0.0, 0.0, -1.0]), fill, with_static=False).mass_kg

    def lookup(self, fx, fy, fz):
        return self.s.solve_direction(self.np.array([fx, fy, fz]), self.fill, with_static=False).cg_m


def test_baffled_bays_carry_their_share_of_the_shift_not_the_tanks(tmp_path):
    """A box tank with three equal bays: the one longitudinal record's equivalent mass phi J omega^2 / g is
    the rectangle bay's first modal mass fraction 8 tanh(k h) / (pi^3 h / L_b), k = pi / L_b (closed form;
    with the whole tank's share, ~9x that, the coupled vehicle run diverged)."""
    import math

    from tankmj.liquid.slosh import vehicle_slosh
    from tankmj.liquid.solve import LiquidSolver
    from tankmj.tank.configs import load_design

    p = tmp_path / "box3.toml"
    p.write_text(BOX)
    tank = load_design(p)
    v = vehicle_slosh(tank, 0.5, _ExactTable(LiquidSolver(tank, 1000.0), 0.5), 1000.0)
    h, Lb = 1.0, 10.0 / 3
    k = math.pi / Lb
    assert v.omega_rad_s[0] == pytest.approx(math.sqrt(9.80665 * k * math.tanh(k * h)), rel=1e-5)
    assert abs(v.dcg_dslope_m[0]) == pytest.approx(10.0**2 / (12 * h), rel=1e-6)  # a box: J = L^2 / (12 h)
    mu = v.share[0] * abs(v.dcg_dslope_m[0]) * v.omega_rad_s[0] ** 2 / 9.80665
    assert mu == pytest.approx(8 * math.tanh(k * h) / (math.pi**3 * h / Lb), rel=1e-4)
    assert v.share[0] == pytest.approx(96 / math.pi**4 / 9, rel=1e-4)  # three equal bays: (1/3)^2 of one's


def test_tankmj_slosh_honours_baffles_and_bulkheads():
    import math

    from tankmj.liquid.slosh import partitioned_modes
    from tankmj.tank.configs import resolve

    d = partitioned_modes(resolve(str(ROOT / "docs/examples/T3_two_baffles.toml")), [0.5], n_modes=3)
    (c,) = d["compartments"]
    assert [b["x_range_m"] for b in c["bays"]] == [[-7.315, -2.44], [-2.44, 2.44], [2.44, 7.315]]
    k = math.pi / 4.88
    assert c["bays"][1]["longitudinal_hz"][0] == pytest.approx(math.sqrt(9.80665 * k * math.tanh(k * 1.02)) / (2 * math.pi), rel=1e-4)
    k = math.pi / 14.63  # the unbaffled T3's first longitudinal mode: the rectangle of its length, 0.107 Hz
    assert d["longitudinal_hz"][0] > 2.5 * math.sqrt(9.80665 * k * math.tanh(k * 1.02)) / (2 * math.pi)
    rc, _, err = cli("slosh", str(ROOT / "docs/examples/T3_three_compartments.toml"), "--fill", "0.3", "0.8")
    assert rc == 2 and "3 compartment(s)" in err and len(err.strip().splitlines()) == 1


def test_tankmj_slosh_prints_each_compartment():
    rc, out, err = cli("slosh", str(ROOT / "docs/examples/T3_three_compartments.toml"), "--fill", "0.3", "0.8", "0.5", "--modes", "3")
    assert rc == 0, err
    assert len(re.findall(r"(?m)^compartment \d", out)) == 3 and "bulkheads at -2.44, 2.44 m" in out


@pytest.mark.parametrize("args", [("T3", "1e-6"), ("T1", "1e-12"), ("T5", "0.9999999999"), ("T3", "1.0000001")])
def test_extreme_slosh_fills_are_one_line_errors(args, capsys):
    rc = main(["slosh", args[0], "--fill", args[1]])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1 and err.startswith("tankmj: error: "), err
    if args[1] == "1.0000001":
        assert "got 1.0000001" in err  # enough digits to see why


# --- the small ones of the CLI ---------------------------------------------------------------------------------


def test_version_negative_scientific_option_values_and_digits(capsys):
    from tankmj import __version__

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"tankmj {__version__}"
    assert main(["tank", "T3", "--ax", "-1e-3", "--json"]) == 0  # was "expected one argument"
    assert json.loads(capsys.readouterr().out)["ax_g"] == -1e-3
    assert main(["tank", "T3", "--fill", "1.0000001"]) == 2
    assert "got 1.0000001" in capsys.readouterr().err
    assert main(["tank", "T3", "--ay", "-inf"]) == 2  # parsed as a value, refused by its own check
    assert "--ay" in capsys.readouterr().err


def test_mesh_help_names_every_format_it_writes(capsys):
    with pytest.raises(SystemExit):
        main(["tank", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for ext in (".stl", ".obj", ".ply", ".off"):
        assert ext in text


def test_tank_plot_says_what_it_wrote(tmp_path, capsys):
    png = tmp_path / "t.png"
    assert main(["tank", "T1", "--fill", "0.4", "--plot", str(png)]) == 0
    out, err = capsys.readouterr()
    assert png.read_bytes()[:4] == b"\x89PNG" and f"wrote {png}" in err and "wrote" not in out


def test_run_out_makes_its_folder_and_log_lists_the_fields(tmp_path, capsys):
    log = tmp_path / "runs" / "static.mcap"
    assert main(["run", str(SCEN / "static.toml"), "--set", "duration_s=0.05", "--out", str(log)]) == 0
    assert log.is_file()
    capsys.readouterr()
    assert main(["log", str(log)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"(?m)^  /vehicle .* fields$", out) and re.search(r"(?m)^    timestamp, t_s, speed_kmh, ", out)
    assert "ltr" in out and "fz_axle1_left_kN" in out


def test_cache_info_sizes_the_kernels_and_flags_a_damaged_table(tmp_path, monkeypatch, capsys):
    from tankmj.liquid import cache

    monkeypatch.setenv("TANKMJ_CACHE_DIR", str(tmp_path / "c"))
    numba = tmp_path / "c" / "numba" / "abc123"
    (numba / "sub").mkdir(parents=True)
    (numba / "sub" / "k.nbi").write_bytes(b"x" * 1000)
    (numba / "k.nbc").write_bytes(b"y" * 3000)
    old = tmp_path / "c" / "numba" / "old999"
    old.mkdir()
    (old / "k.nbc").write_bytes(b"z" * 500)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(numba))
    tables = cache.tables_dir()
    tables.mkdir(parents=True)
    key = "0" * 32
    (tables / f"{key}.json").write_text(json.dumps({"tank": "T3", "created": "now", "summary": {"nodes_p": 2, "nodes_q": 2, "build_s": 1.0},
                                                    "inputs": {"fill": 0.5, "density_kg_m3": 1000.0, "code": {"source_hash": "x"}}}))
    (tables / f"{key}.npz").write_bytes(b"")
    ents = cache.entries()
    assert len(ents) == 1 and "damaged" in ents[0]["problem"] and "0 bytes" in ents[0]["problem"]
    assert main(["cache", "info", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["numba_files"] == 2 and d["numba_bytes"] == 4000 and d["numba_other_versions"] == 1
    assert d["numba_other_versions_bytes"] == 500 and d["damaged"] == 1
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert "2 files, 3.9 KB" in out and "1 damaged" in out


def test_report_on_a_log_without_records_says_why(tmp_path, capsys):
    """A run that diverged while settling leaves a finalised log with its status but no records; report
    and compare say what it is, not "not a tankmj vehicle run log"."""
    log = tmp_path / "div.mcap"
    assert main(["run", str(SCEN / "thesis" / "case4_T3.toml"), "--set", "timestep_s=1e-2", "--out", str(log)]) == 1
    out, _ = capsys.readouterr()
    assert "diverged" in out and "thesis (case 4" not in out  # no numbers to put beside the thesis's
    for cmd in (["report", str(log), "--out", str(tmp_path / "r")], ["compare", str(log), str(log), "--out", str(tmp_path / "c")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "ended before its first record (simulation diverged: diverged while settling" in err, err
        assert len(err.strip().splitlines()) == 1
