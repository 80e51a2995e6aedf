"""The README's plugin example, as a user would take it: its code blocks made into a package in a
temporary folder, pip-installed, and run by entry point over Zenoh, by `frobot run` and by a
`frobot controller` process of its own. It must walk: forward a sensible distance, the legs
swinging between its limits."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from frobot.controllers.net import free_tcp_port

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
SCENARIO = ROOT / "scenarios" / "land" / "constant_swing.yaml"


def readme_blocks(language: str) -> list[str]:
    """The code blocks in `language` of the README's "Writing a controller" section."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Writing a controller", 1)[1].split("\n## ", 1)[0]
    return re.findall(rf"```{language}\n(.*?)```", section, flags=re.S)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory) -> dict[str, str]:
    """The README's example installed (pip, no build isolation) into a target folder: the
    environment for processes that should see it."""
    code, toml = readme_blocks("python")[0], readme_blocks("toml")[0]
    entry = re.search(r'"(\w+)\.(\w+)" = "(\w+)\.(\w+):(\w+)"', toml)
    assert entry, toml
    role, impl, package, module, _ = entry.groups()
    src = tmp_path_factory.mktemp("plugin_src")
    (src / package).mkdir()
    (src / package / "__init__.py").write_text("")
    (src / package / f"{module}.py").write_text(code)
    (src / "pyproject.toml").write_text(
        '[build-system]\nrequires = ["setuptools"]\nbuild-backend = "setuptools.build_meta"\n\n'
        f'[project]\nname = "frobot-plugin-example"\nversion = "0.1"\n\n'
        f'[tool.setuptools]\npackages = ["{package}"]\n\n{toml}'
    )
    target = tmp_path_factory.mktemp("plugin_site")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(target), os.environ.get("PYTHONPATH")]))}
    return {"role": role, "impl": impl, "env": env}


def walked(out: Path) -> np.ndarray:
    """The run's rows after the first 2 s, checked for a gait that walks."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["faults"] == [] and summary["timing"]["steps"] == 20000
    d = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    steady = d[d["time"] > 2.0]
    # 20 s at the paper's speeds (0.3-0.5 m/s): several metres forward, along the x axis
    assert 5.0 < d["x"][-1] < 12.0
    assert steady["v"].mean() > 0.3
    # the legs swing between the example's limits (0.47, 0.86 rad), reaching both, overshooting
    # by less than 0.01 rad: no chatter about one angle
    phi = steady["phi_l"]
    assert 0.46 < phi.min() < 0.48 and 0.85 < phi.max() < 0.87
    assert np.array_equal(steady["phi_l"], steady["phi_r"])
    strokes = np.flatnonzero(np.diff(np.sign(np.diff(phi))) != 0)
    assert 15 < len(strokes) < 60  # a reversal at each limit, ~0.6 s a stroke pair: no chatter
    return d


def test_readme_example_is_listed_by_entry_point(plugin):
    r = subprocess.run(
        FROBOT + ["list", plugin["role"]], capture_output=True, text=True, env=plugin["env"], cwd=ROOT, timeout=60
    )
    assert r.returncode == 0, r.stderr
    assert re.search(rf"^  {plugin['impl']}: Full push inward", r.stdout, flags=re.M)
    assert re.search(r"^      volts +6 +a number", r.stdout, flags=re.M)
    # without the package it is not there (the positive control is the line above)
    r = subprocess.run(FROBOT + ["list", plugin["role"]], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert f"  {plugin['impl']}" not in r.stdout


def test_readme_example_walks_in_frobot_run_and_as_its_own_controller(plugin, tmp_path):
    # frobot run over Zenoh (controllers in their own processes), the implementation by entry point
    run_out = tmp_path / "run"
    r = subprocess.run(
        FROBOT
        + [
            "run",
            str(SCENARIO),
            "--out",
            str(run_out),
            "--quiet",
            "--set",
            f"controllers.{plugin['role']}.impl={plugin['impl']}",
        ],
        capture_output=True,
        text=True,
        env=plugin["env"],
        cwd=ROOT,
        timeout=300,
    )
    assert r.returncode in (0, 1), r.stderr  # 1: a check of the scenario failed; walked() judges
    walked(run_out)

    # the bridge on its own, and `frobot controller motor --impl bang_bang` in another process
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "bridge"
    bridge = subprocess.Popen(
        FROBOT + ["bridge", str(SCENARIO), "--out", str(out), "--run-id", "plugin", "--listen", endpoint, "--quiet"],
        cwd=ROOT,
        env=plugin["env"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    controller = subprocess.run(
        FROBOT + ["controller", plugin["role"], "--impl", plugin["impl"], "--run-id", "plugin", "--connect", endpoint],
        cwd=ROOT,
        env=plugin["env"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    _, bridge_err = bridge.communicate(timeout=120)
    assert controller.returncode == 0, controller.stderr
    assert f"running {plugin['impl']!r} with its own parameters" in controller.stderr
    assert bridge.returncode in (0, 1), bridge_err
    walked(out)
    # lockstep: the same numbers as frobot run, bit for bit
    assert (out / "timeseries.csv").read_bytes() == (run_out / "timeseries.csv").read_bytes()
