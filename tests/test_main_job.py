"""End to end: `vesselfmu run` on the tanker, and the FMU on a Python without vesselfmu."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import venv

import numpy as np
import pytest
from fmpy import simulate_fmu

from plants import get_plant
from plants.integrators import simulate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    folder = tmp_path_factory.mktemp("job")
    done = subprocess.run([sys.executable, "-m", "validation.cli", "run", "-o", "out"],
                          cwd=folder, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    return folder / "out", done.stderr


def test_main_job_writes_fmu_report_json_and_plots(main_job):
    out, progress = main_job
    names = {p.name for p in out.iterdir()}
    assert {"report.json", "report.md", "tanker.fmu", "turning_tracks.png", "zigzag_10_10.png",
            "zigzag_20_20.png"} <= names
    for surrogate in ("tanker_mdrbfn", "tanker_mlp_lbfgs"):
        assert {f"{surrogate}.onnx", f"{surrogate}.fmu", f"{surrogate}_tracks.png",
                f"{surrogate}_zigzag_headings.png", f"{surrogate}_error_boxplot.png"} <= names
    assert "[18/18]" in progress
    assert [p for p in out.parent.iterdir() if p.name != "out"] == []  # no partial folders
    report = (out / "report.md").read_text()
    assert "## Turning circles" in report and "## IMO MSC.137(76) criteria" in report
    assert "## Surrogate `tanker_mlp_lbfgs` against the plant" in report
    document = json.loads((out / "report.json").read_text())
    comparisons = document["surrogates"]["tanker_mlp_lbfgs"]["comparisons"]
    assert len(comparisons) == 18
    assert all(set(c["series_errors"]) == {"u", "v", "r", "x", "y", "psi", "speed"}
               for c in comparisons)


def _runs(out):
    document = json.loads((out / "report.json").read_text())
    return {(r["kind"], r["rudder_deg"], r["side"], r["depth_ratio"]): r for r in document["runs"]}


def test_main_job_physics(main_job):
    runs = _runs(main_job[0])
    assert len(runs) == 18
    deep = runs[("turning_circle", 35.0, "starboard", None)]
    shallow = runs[("turning_circle", 35.0, "starboard", 1.2)]
    port = runs[("turning_circle", 35.0, "port", None)]
    assert deep["approach_speed_m_s"] == pytest.approx(8.2, rel=0.01)
    assert shallow["approach_speed_m_s"] < runs[("turning_circle", 35.0, "starboard", 2.0)][
        "approach_speed_m_s"] < deep["approach_speed_m_s"]
    assert shallow["metrics"]["tactical_diameter"] > deep["metrics"]["tactical_diameter"]
    assert 2.0 < deep["metrics"]["tactical_diameter_per_length"] < 5.0
    assert deep["metrics"]["advance"] > deep["metrics"]["transfer"] > 0
    assert port["metrics"]["tactical_diameter"] != pytest.approx(
        deep["metrics"]["tactical_diameter"], rel=1e-3)
    for key, run in runs.items():
        if key[0] == "zigzag":
            first, second = run["metrics"]["first_overshoot"], run["metrics"]["second_overshoot"]
            assert 0 < first < 30 and 0 < second < 30, key
        if key[3] is None:
            assert all(c["passed"] and c["applies"] for c in run["imo_criteria"]), key
    # A 20 deg rudder overshoots more than 10 deg in deep water.
    assert (runs[("zigzag", 20.0, "starboard", None)]["metrics"]["first_overshoot"]
            > runs[("zigzag", 10.0, "starboard", None)]["metrics"]["first_overshoot"])


def test_fmus_run_on_a_python_without_vesselfmu(main_job, tmp_path):
    """Plant FMU: numpy only; surrogate FMU: numpy and onnxruntime (fmpy is the host)."""
    environment = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(environment)
    python = environment / "bin" / "python"
    subprocess.run([python, "-m", "pip", "install", "-q", "numpy", "fmpy", "onnxruntime"],
                   check=True, timeout=600)
    script = textwrap.dedent(f"""
        import importlib.util, json, os, sys
        import fmpy, numpy as np
        assert importlib.util.find_spec("plants") is None, "vesselfmu must not be importable"
        assert importlib.util.find_spec("surrogates") is None
        inputs = np.array([(0.0, 0.3, 80.0, 50.0)], dtype=[("time", float),
            ("rudder_command", float), ("shaft_speed_command", float), ("water_depth", float)])
        result = fmpy.simulate_fmu(sys.argv[1], stop_time=100.0, output_interval=1.0,
                                   input=inputs, start_values={{"initial_surge_speed": 7.0}})
        print(json.dumps({{n: float(result[n][-1]) for n in result.dtype.names}}), flush=True)
        # pythonfmu 0.7.0 may abort at exit (README, Hosts): leave without library destructors.
        os._exit(0)
    """)
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}

    def run_isolated(fmu):
        done = subprocess.run([python, "-c", script, str(fmu)], cwd=tmp_path,
                              capture_output=True, text=True, env=clean, timeout=300)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.strip().splitlines()[-1])

    surrogate = main_job[0] / "tanker_mlp_lbfgs.fmu"
    isolated = run_isolated(surrogate)
    inputs = np.array([(0.0, 0.3, 80.0, 50.0)], dtype=[
        ("time", float), ("rudder_command", float), ("shaft_speed_command", float),
        ("water_depth", float)])
    here = simulate_fmu(str(surrogate), stop_time=100.0, output_interval=1.0, input=inputs,
                        start_values={"initial_surge_speed": 7.0})
    for name in ("u", "v", "r", "x", "y", "psi", "in_envelope"):
        assert isolated[name] == pytest.approx(float(here[name][-1]), rel=1e-12, abs=1e-15)
    final = run_isolated(main_job[0] / "tanker.fmu")
    tanker = get_plant("tanker")
    params = tanker.default_parameters
    start = tanker.initial_state(np.array([0.3, 80.0, 50.0]), params,
                                 {"initial_surge_speed": 7.0})
    expected = simulate(tanker, params, start, np.tile([0.3, 80.0, 50.0], (100, 1)), 1.0)[-1]
    for name, value in zip(tanker.state_names, expected):
        assert final[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
    assert final["psi"] > math.radians(5)
