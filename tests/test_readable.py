"""What a person reads: the plots (read from the matplotlib figure objects, not from pixels),
the units in summary.json, `frobot plant params` and the errors, the console's check table and
verdict line, and the command line's options. The runs are real: the FMU built from our C
source, stepped by fmpy, by `frobot run` in its own process."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from frobot.bridge.checks import evaluate
from frobot.bridge.cli import check_row, number_text, view_address
from frobot.bridge.plots import figure
from frobot.bridge.scenario import Check, Plot, ScenarioError, load
from frobot.bridge.units import unit
from frobot.plant.paper import SWING_RANGE
from frobot.plant.variables import VARIABLES

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
CONSTANT_SWING = ROOT / "scenarios" / "land" / "constant_swing.yaml"
FIGURE8 = ROOT / "scenarios" / "land" / "figure8.yaml"
LONG_NUMBER = re.compile(r"\d\.\d{8,}")  # 0.42710997428373376: more digits than anyone reads


def frobot(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(FROBOT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def constant_swing(tmp_path_factory, fmus):
    """Fig. 13 run by `frobot run` (in process, the same numbers as over Zenoh), with one plant
    parameter set by --set: (result folder, the command's output)."""
    out = tmp_path_factory.mktemp("constant_swing")
    r = frobot("run", CONSTANT_SWING, "--transport", "inproc", "--set", "plant.mu_roll=0.02", "--out", out)
    assert r.returncode == 0, r.stderr
    return out, r


def _columns(out: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    return {name: data[name] for name in data.dtype.names}


def _figure(out: Path, scenario_path: Path, index: int):
    sc = load(scenario_path)
    cols = _columns(out)
    summary = json.loads((out / "summary.json").read_text())
    return figure(
        sc.plots[index],
        cols["time"],
        cols,
        scenario=sc.name,
        plant=sc.plant,
        checks=sc.checks,
        results=summary["checks"],
        setpoints=sc.setpoints,
    )


def _by_label(ax, text: str) -> list:
    found = [a for a in [*ax.lines, *ax.collections, *ax.patches] if text in str(a.get_label())]
    assert found, f"nothing labelled {text!r}: {[a.get_label() for a in [*ax.lines, *ax.collections]]}"
    return found


def _legend_outside(fig, ax) -> bool:
    fig.canvas.draw()
    legend, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    return legend.x0 >= box.x1 or legend.y1 <= box.y0 or legend.x1 <= box.x0 or legend.y0 >= box.y1


# --- plots ---------------------------------------------------------------------------------------


def test_speed_plot_shows_eq12_the_settling_band_and_the_limits(constant_swing):
    out, _ = constant_swing
    summary = json.loads((out / "summary.json").read_text())
    settling, mean = summary["checks"][0], next(c for c in summary["checks"] if c["kind"] == "mean")
    fig, (ax,) = _figure(out, CONSTANT_SWING, 0)
    assert ax.get_ylabel() == "v (m/s)" and fig.axes[-1].get_xlabel() == "time (s)"
    # eq. (12), the paper's simulation fit at omega_in 1.17, omega_out 0.975 rad/s: 0.466 m/s as printed
    (sim,) = _by_label(ax, "simulation fit: 0.466 m/s")
    assert np.allclose(sim.get_ydata(), 0.4657, atol=1e-4)
    # the settling band: the check's own final value +- 5 %, and its deadline at 1.778 s
    (band,) = _by_label(ax, "settling band")
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(settling["final"] * 0.95) and ys.max() == pytest.approx(settling["final"] * 1.05)
    (deadline,) = _by_label(ax, "by 1.778 s")
    assert deadline.get_xdata()[0] == pytest.approx(1.778)
    (settled,) = _by_label(ax, "settled at")
    assert settled.get_xdata()[0] == pytest.approx(settling["value"])
    # the mean's limits over its window [end-10, end] and the measured mean
    (limits,) = _by_label(ax, "mean in [0.35, 0.52] m/s")
    segments = limits.get_segments()
    assert sorted(s[0, 1] for s in segments) == [0.35, 0.52]
    assert all(s[0, 0] == pytest.approx(10.0) and s[1, 0] == pytest.approx(20.0) for s in segments)
    (measured,) = _by_label(ax, "measured mean")
    assert measured.get_segments()[0][0, 1] == pytest.approx(mean["value"])
    (window,) = _by_label(ax, "_window")  # shaded, left out of the legend (the limit lines name it)
    assert window.get_x() == pytest.approx(10.0) and window.get_width() == pytest.approx(10.0)
    assert _legend_outside(fig, ax)


def test_leg_angle_plot_shows_both_legs_and_the_swing_limits(constant_swing):
    out, _ = constant_swing
    fig, (ax,) = _figure(out, CONSTANT_SWING, 1)
    assert ax.get_ylabel() == "phi_l, phi_r (rad)"
    (left,) = _by_label(ax, "phi_l")
    (right,) = _by_label(ax, "phi_r")
    # the symmetric gait puts one leg on the other: the right one dashed and thinner over the left
    assert np.allclose(left.get_ydata(), right.get_ydata(), atol=1e-3)
    assert left.get_linestyle() == "-" and right.get_linestyle() == "--"
    assert right.get_linewidth() < left.get_linewidth() and ax.lines.index(right) > ax.lines.index(left)
    limits = _by_label(ax, "swing limits")
    assert [ln.get_ydata()[0] for ln in ax.lines if ln.get_color() == limits[0].get_color()] == list(SWING_RANGE)
    assert _legend_outside(fig, ax)


def test_every_plot_of_every_scenario_labels_its_axes_with_units():
    """Every scenario's plots on stand-in data (no run): an axis per unit, each label naming its
    signals and their unit; checks without a value still draw."""
    scenarios = sorted((ROOT / "scenarios").rglob("*.yaml"))
    assert len(scenarios) > 20
    drawn = 0
    for path in scenarios:
        sc = load(path)
        t = np.arange(0.0, sc.duration, 0.05)
        cols = {s: np.sin(t + i) for i, s in enumerate(sc.log)}
        cols["time"] = t
        results = [evaluate(c, t, cols[c.signal], sc.setpoints, cols) for c in sc.checks]
        for spec in sc.plots:
            fig, axes = figure(
                spec,
                t,
                cols,
                scenario=sc.name,
                plant=sc.plant,
                checks=sc.checks,
                results=results,
                setpoints=sc.setpoints,
            )
            for ax in axes:
                label = ax.get_ylabel()
                names, shown = re.fullmatch(r"(.+) \((.+)\)", label).groups()
                units = {unit(n) for n in names.split(", ")}
                assert len(units) == 1 and units != {""}, (path, label)
                assert shown == {"1": "dimensionless"}.get(units.pop(), shown), (path, label)
                assert _legend_outside(fig, ax), (path, spec.title)
            drawn += 1
            import matplotlib.pyplot as plt

            plt.close(fig)
    assert drawn >= 30


def test_mixed_units_get_an_axis_each():
    t = np.linspace(0, 1, 11)
    cols = {"rudder": np.zeros(11), "track_error": np.ones(11), "line_lost": np.zeros(11), "time": t}
    _, axes = figure(Plot("mixed", ["rudder", "track_error", "line_lost"]), t, cols, scenario="s")
    assert [ax.get_ylabel() for ax in axes] == ["rudder (rad)", "track_error (m)", "line_lost (dimensionless)"]


def _straight_path():
    t = np.linspace(0, 16, 1601)
    return t, {"x": 0.5 * t, "y": 0.01 * np.sin(t), "time": t}


def test_xy_path_on_a_straight_track_has_equal_aspect_and_a_sane_scale():
    t, cols = _straight_path()
    fig, (ax,) = figure(Plot("path", ["x", "y"], kind="xy"), t, cols, scenario="s", plant={"track": 1})
    assert ax.get_aspect() == 1.0  # equal
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert -1.0 < x0 < 0 and 8.0 < x1 < 9.5  # the path (0 .. 8 m) and a margin, not the line's 20 km
    assert (y1 - y0) >= (x1 - x0) / 2 and y0 < -0.01 and y1 > 0.01  # a box, not a strip
    (line,) = _by_label(ax, "line on the floor")
    assert line.get_xdata()[0] == pytest.approx(-1.0) and line.get_xdata()[-1] == pytest.approx(9.0)
    assert _legend_outside(fig, ax)
    # positive control: a figure-8 track is shown whole, however short the path
    fig, (ax,) = figure(
        Plot("path", ["x", "y"], kind="xy"), t[:5], {k: v[:5] for k, v in cols.items()}, scenario="s",
        plant={"track": 3, "track_size": 3.0},
    )  # fmt: skip
    assert ax.get_xlim()[0] < -3.0 and ax.get_xlim()[1] > 3.0


def test_xy_plot_draws_the_fitted_circle_and_the_radius_limits():
    t = np.linspace(0, 10, 1001)
    cols = {"x": 0.5 * np.sin(t), "y": 0.5 - 0.5 * np.cos(t), "time": t}
    check = Check("radius", "turn_radius", "x", (2.0, 10.0), min=0.45, max=0.55)
    result = evaluate(check, t, cols["x"], {}, cols)
    assert result["passed"] and result["center"] == pytest.approx([0.0, 0.5], abs=1e-9)
    _, (ax,) = figure(Plot("path", ["x", "y"], kind="xy"), t, cols, scenario="s", checks=[check], results=[result])
    radii = sorted(p.get_radius() for p in ax.patches)
    assert radii == pytest.approx([0.45, 0.5, 0.55])


# --- units --------------------------------------------------------------------------------------


def test_summary_names_every_signal_and_fmu_variable_with_its_unit(constant_swing):
    out, _ = constant_swing
    s = json.loads((out / "summary.json").read_text())
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert list(s["signals"]) == header  # constant_swing logs no array
    table = {v.name: v for v in VARIABLES}
    for name, entry in s["signals"].items():
        assert entry["unit"] == table[name].unit and entry["description"] == table[name].description
    assert s["signals"]["u_motor_l"]["source"] == "motor output, fmu input"
    assert set(s["fmu_variables"]) == set(table)
    for name, v in table.items():
        entry = s["fmu_variables"][name]
        assert (entry["causality"], entry["unit"], entry["description"]) == (v.causality, v.unit, v.description)
    assert s["fmu_variables"]["mu_roll"]["value"] == 0.02 and s["fmu_variables"]["G_p"]["value"] == 44.1
    assert s["fmu_variables"]["track"]["value"] == 0 and s["fmu_variables"]["ccd"]["size"] == 128
    units = ["s", "1", "1", "s", "rad", "rad", "s", "m/s", "A", "A"]  # (swing rates against their setpoints: 1)
    assert [c["unit"] for c in s["checks"]] == units


def test_plant_params_lists_every_parameter_with_unit_default_and_range():
    r = frobot("plant", "params")
    assert r.returncode == 0, r.stderr
    rows = {line.split()[0]: line for line in r.stdout.splitlines()[1:-1]}
    params = [v for v in VARIABLES if v.causality == "parameter"]
    assert sorted(rows) == sorted(v.name for v in params)
    assert re.search(r"^slope +0 +rad +\[-0\.6, 0\.6\] +Ground slope", rows["slope"])
    assert re.search(r"^G_p +44\.1 +N +>= 0\.1 +Gravity", rows["G_p"])
    assert re.search(r"^track +0 +\[0, 3\], whole +Line on the floor", rows["track"])
    r = frobot("plant", "params", "slope", "nope")
    assert r.returncode == 2 and "nope: not a parameter of the FroBot FMU" in r.stderr


def test_an_error_names_the_unit_and_the_set_option():
    r = frobot("run", CONSTANT_SWING, "--set", "plant.slope=5", timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert (
        f"frobot: --set plant.slope=5: plant.slope: radians in [-0.6, 0.6], got 5 (overriding {CONSTANT_SWING})"
        in r.stderr
    )
    with pytest.raises(ScenarioError, match=r"^--set duration=0: duration: seconds in \(0, 86400\], got 0"):
        load(CONSTANT_SWING, ["duration=0"])
    # a field the --set did not write is the file's, with the overrides given
    steps = ROOT / "scenarios" / "land" / "speed_steps.yaml"
    with pytest.raises(ScenarioError, match=r"speed_steps.yaml: checks.\d.window: .* \(with --set duration=5\)$"):
        load(steps, ["duration=5"])
    # its setpoint changes after 5 s are left out of the shortened run, as intended, not refused
    assert load(steps, ["duration=5", "checks=[]"]).duration == 5.0
    assert load(CONSTANT_SWING, ["plant.slope=0.05"]).plant["slope"] == 0.05  # positive control


# --- the console --------------------------------------------------------------------------------------


def test_values_at_sensible_precision():
    assert number_text(0.42710997428373376, [0.35, 0.52]) == "0.4271"
    assert number_text(0.52004, [None, 0.52]) == "0.52004"  # not shown as its limit
    assert number_text(0.51999999, [None, 0.52]) == "0.51999999"  # below its limit, so not "0.52"
    assert number_text(1.28, [None, 1.778]) == "1.28"
    row = check_row(
        {"name": "n", "passed": False, "value": None, "limit": [None, 1.778], "unit": "s", "kind": "settling"}
    )
    assert row == ("FAIL", "n", "no value", "<= 1.778 s")
    row = check_row(
        {"name": "n", "passed": True, "value": -0.0412345, "limit": [-0.1, 0.1], "unit": "1", "kind": "paper_fit"}
    )
    assert row == ("PASS", "n", "-4.123 %", "[-10, 10] %")
    row = check_row(  # (relative to its setpoint; no value, as in a run stopped early: the limits in % all the same)
        {"name": "n", "passed": False, "value": None, "limit": [-0.1, 0.1], "unit": "1", "kind": "swing"}
    )
    assert row == ("FAIL", "n", "no value", "[-10, 10] %")
    row = check_row({"name": "n", "passed": True, "value": [-0.0612, 0.05981234], "limit": [-0.08, 0.08], "unit": "m"})
    assert row == ("PASS", "n", "[-0.0612, 0.05981] m", "[-0.08, 0.08] m")


def test_console_table_and_verdict_line(constant_swing):
    _, r = constant_swing
    lines = r.stdout.splitlines()
    assert re.fullmatch(r"  PASS  speed settles within two swing periods +\d\.\d+ s +<= 1\.778 s", lines[1])
    assert re.fullmatch(r"  PASS  kick at omega_in \(each stroke -3\.\.\+10 %\) +\d\.\d{3} % +\[-3, 10\] %", lines[2])
    assert re.fullmatch(r"  PASS  swing period .* +0\.8\d+ s +\[0\.862, 0\.916\] s", lines[4])
    assert re.fullmatch(r"  PASS  steady speed plausible .* +0\.\d{4} m/s +\[0\.35, 0\.52\] m/s", lines[8])
    assert "None" not in r.stdout and not LONG_NUMBER.search(r.stdout)
    assert lines[-1].startswith("PASS  constant_swing: 10 of 10 checks passed, no faults; results in ")


def test_quiet_prints_the_verdict_line_alone(tmp_path, fmus):
    r = frobot(
        "run", CONSTANT_SWING, "--transport", "inproc", "--quiet", "--set", "setpoints.omega_in=2.0",
        "--set", "duration=5", "--out", tmp_path,
    )  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert r.stdout == f"FAIL  constant_swing: 7 of 10 checks passed, no faults; results in {tmp_path}\n"
    assert r.stderr == ""


# --- options ------------------------------------------------------------------------------------------


def test_no_mcap_and_view_are_parameters_not_environment(tmp_path, fmus):
    from frobot.bridge.run import run_inproc

    sc = load(FIGURE8, ["duration=0.2", "checks=[]"])
    os.environ["FROBOT_MCAP"] = "0"  # what --no-mcap used to set: read by nobody now
    try:
        run_inproc(sc, tmp_path / "with", quiet=True)
    finally:
        del os.environ["FROBOT_MCAP"]
    run_inproc(sc, tmp_path / "without", quiet=True, mcap=False)
    assert (tmp_path / "with" / "run.mcap").exists() and not (tmp_path / "without" / "run.mcap").exists()
    assert "FROBOT_VIEW" not in (ROOT / "bridge" / "mcap_log.py").read_text()


def test_view_port_out_of_range_is_bad_input():
    assert view_address("8765") == "127.0.0.1:8765" and view_address("127.0.0.1:0") == "127.0.0.1:0"
    with pytest.raises(ValueError, match=r"--view '99999': expected a port in 0\.\.65535"):
        view_address("99999")
    r = frobot("run", FIGURE8, "--view", "99999", timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "expected a port in 0..65535" in r.stderr


def test_wait_must_be_positive_seconds():
    r = frobot("controller", "motor", "--impl", "pid", "--wait", "-1", timeout=60)
    assert r.returncode == 2 and "argument --wait: expected a positive number of seconds, got '-1'" in r.stderr
    # positive control: a valid --wait is taken; with no bridge there the controller gives up (exit 1)
    r = frobot("controller", "motor", "--impl", "pid", "--wait", "0.5", "--quiet", timeout=60)
    assert r.returncode == 1 and "argument --wait" not in r.stderr


def test_numbers_are_finite_in_every_row():
    assert all(math.isfinite(float(number_text(x))) for x in (1e-300, 1e300, -0.0, 123456789.0))


def test_the_verdict_line_counts_recovered_faults_and_names_the_first_that_was_not():
    from pathlib import Path

    from frobot.bridge.cli import verdict_line

    def line(*faults, passed=False):
        return verdict_line({"scenario": "s", "checks": [], "faults": list(faults), "passed": passed}, Path("out"))

    left = {"role": "motor", "kind": "left", "time": 1.398, "recovered": True}
    stuck = {"role": "speed", "kind": "deadline", "time": 2.0, "recovered": False}
    assert line(passed=True) == "PASS  s: no checks, no faults; results in out"
    assert line(left, passed=True) == "PASS  s: no checks, 1 recovered fault; results in out"
    assert (
        line(left, stuck)
        == "FAIL  s: no checks, 1 fault (speed deadline at t = 2.000 s), 1 recovered fault; results in out"
    )


def test_timeseries_csv_rows_are_savetxt_17_digits_and_read_back_bit_for_bit(tmp_path):
    """TimeseriesWriter formats its rows itself: the bytes np.savetxt(fmt="%.17g") writes, for
    NaN, infinities, -0.0 and subnormals too, and the numbers read back exactly."""
    import io

    from frobot.bridge.results import TimeseriesWriter

    rows = np.random.default_rng(3).normal(size=(50, 6)) * 1e3
    rows[0, 1], rows[1, 2], rows[2, 3], rows[3, 4], rows[4, 5] = np.nan, np.inf, -np.inf, -0.0, 5e-324
    w = TimeseriesWriter(tmp_path / "t.csv", list("abcdef"), flush_rows=16)  # three blocks and a part
    for r in rows:
        w.add(r)
    w.close()
    expected = io.StringIO()
    np.savetxt(expected, rows, fmt="%.17g", delimiter=",")
    text = (tmp_path / "t.csv").read_text()
    assert text == "a,b,c,d,e,f\n" + expected.getvalue()
    back = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    assert np.array_equal(back, rows, equal_nan=True) and np.signbit(back[3, 4])


def test_a_plot_with_more_checks_than_colours_is_drawn(tmp_path):
    """30 checks on the speed plot: the check colours go round again (the plot was not drawn
    from the 25th on: StopIteration). The run's checks stay its verdict either way."""
    checks = ", ".join(f"{{name: mean {i}, kind: mean, signal: v, min: -1, max: 2}}" for i in range(30))
    r = frobot("run", CONSTANT_SWING, "--transport", "inproc", "--no-mcap", "--out", tmp_path, "--set", "duration=0.5",
            "--set", f"checks=[{checks}]", "--set", "plots=[{title: speed, signals: [v]}]")  # fmt: skip
    assert r.returncode == 0 and "not drawn" not in r.stderr, r.stderr
    assert (tmp_path / "plots" / "speed.png").read_bytes()[:4] == b"\x89PNG"
