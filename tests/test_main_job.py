"""End to end: `vesselfmu run --quick` on the tanker through the installed executable, its
indices against an independent reference, and the FMUs on a Python without vesselfmu.

The quick job runs the main job's whole pipeline on a reduced configuration (turn35 and
zigzag10_10 to both sides, deep and h/T 1.2, a fifth of the training samples, a smaller PMM
matrix); the full job is timed by benchmarks/bench_main_job.py. The reference for the indices is
the plant's equations integrated by scipy's DOP853 (not the FMU's RK4), with the rudder orders
found by event location and the crossings and extrema taken from the dense output: another
integrator, another master, another reading of the IMO definitions.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import textwrap
import venv

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from vesselfmu.plants import get_plant
from vesselfmu.plants.integrators import simulate

from .command import vesselfmu

pytestmark = pytest.mark.slow
TANKER = get_plant("tanker")
P = TANKER.default_parameters
# The quick job takes about 100 s on the 2-core machine it was measured on; a machine four
# times slower still has a margin of more than 5x.
TIMEOUT = 2400
STEP = 0.1  # the job's communication step [s]


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    folder = tmp_path_factory.mktemp("job")
    done = vesselfmu("run", "--quick", "-o", "out", cwd=folder, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr[-3000:]
    return folder / "out", done.stderr


def test_quick_job_writes_fmus_report_json_and_plots(main_job):
    out, progress = main_job
    names = {p.name for p in out.iterdir()}
    assert {"report.json", "report.md", "tanker.fmu", "turning_tracks.png", "zigzag_10_10.png",
            ".vesselfmu-output.json", "pmm_forces.png"} <= names
    for surrogate in ("tanker_mdrbfn", "tanker_abkowitz"):
        assert {f"{surrogate}.onnx", f"{surrogate}.fmu", f"{surrogate}_tracks.png",
                f"{surrogate}_zigzag_headings.png", f"{surrogate}_error_boxplot.png"} <= names
    assert "[8/8]" in progress and "Traceback" not in progress
    assert [p for p in out.parent.iterdir() if p.name != "out"] == []  # no partial folders
    manifest = json.loads((out / ".vesselfmu-output.json").read_text())
    assert manifest["kind"] == "run"
    assert set(manifest["entries"]) == names - {".vesselfmu-output.json"}
    report = (out / "report.md").read_text()
    assert "## Turning circles" in report and "## IMO MSC.137(76) criteria" in report
    assert "Quick job" in report
    assert "## Surrogate `tanker_abkowitz` against the plant" in report
    assert "Chosen for this job: `abkowitz`, by the fastest training" in report
    # Seed 000's method in its own section, its free run beside its one-step-ahead figures.
    assert "## Reproduction of a seed paper: `tanker_mdrbfn` (mdrbfn on the seed000 recipe)" \
        in report
    assert "Free run against one-step-ahead prediction (from every state of the plant's run, " \
        "1 s ahead" in report
    document = json.loads((out / "report.json").read_text())
    reproduction = document["surrogates"]["tanker_mdrbfn"]
    assert reproduction["role"] == "reproduction"
    assert document["surrogates"]["tanker_abkowitz"]["role"] == "accurate"
    for c in reproduction["comparisons"]:
        ahead = c["one_step_ahead"]
        assert ahead["horizon_s"] == 1.0
        # In deep water, where seed 000's recipe runs, one sample time ahead from the plant's
        # own states stays close (in shallow water it may diverge, and says so).
        if c["depth_ratio"] is None:
            assert ahead["errors"]["r"]["max_relative_error"] < 50.0
    assert document["quick"] is True
    comparisons = document["surrogates"]["tanker_abkowitz"]["comparisons"]
    assert len(comparisons) == 8
    assert all(set(c["series_errors"]) == {"u", "v", "r", "x", "y", "psi", "speed"}
               for c in comparisons)
    # Each zig-zag (not the turns) rated by the tanker's linear yaw-sway coefficient.
    assert "Equivalent coefficient error: the change of the plant's Nuv + Nuvz" in report
    rated = [c for c in comparisons if c["equivalent_coefficient_error"]]
    assert sorted(c["scenario"] for c in rated) == sorted(
        c["scenario"] for c in comparisons if c["scenario"].startswith("zigzag"))
    assert all(c["equivalent_coefficient_error"]["percent"] > 0 for c in rated)
    assert document["pmm"]["pooled"]["test"]["X"]["correlation"] > 0.99


def _runs(out):
    document = json.loads((out / "report.json").read_text())
    return {(r["kind"], r["side"], r["depth_ratio"]): r for r in document["runs"]}


def _equilibrium(depth):
    """The straight-line surge speed at 80 rpm: where the plant's surge acceleration is 0."""
    def surge(u):
        return TANKER.derivatives(np.array([u, 0, 0, 0, 0, 0, 0, 80.0]),
                                  np.array([0.0, 80.0, depth]), P)[0]
    return brentq(surge, 1.0, 20.0, xtol=1e-13)


def _reference(kind, side, depth):
    """Advance, transfer and tactical diameter [m] of the 35 deg turn, or the first and second
    overshoots [deg] of the 10/10 zig-zag, from scipy's integration of the plant."""
    sign = 1.0 if side == "starboard" else -1.0
    state = np.array([_equilibrium(depth), 0, 0, 0, 0, 0, 0, 80.0])
    rudder, t = sign * math.radians(35.0 if kind == "turning_circle" else 10.0), 0.0
    pieces, orders = [], 1  # (direction of the heading change, solution) per rudder order
    while True:
        trigger = math.radians(180.0) if kind == "turning_circle" else math.radians(10.0)
        direction = 1.0 if rudder * sign > 0 else -1.0

        def event(_t, s, direction=direction, trigger=trigger):
            return sign * s[5] - direction * trigger
        event.terminal, event.direction = True, direction
        def rate(_t, s, command=rudder):
            return TANKER.derivatives(s, np.array([command, 80.0, depth]), P)
        solution = solve_ivp(rate, (t, t + 3000.0), state, method="DOP853", rtol=1e-11,
                             atol=1e-9, events=event, dense_output=True)
        pieces.append((direction, solution))
        t, state = solution.t[-1], solution.y[:, -1]
        if kind == "turning_circle" or orders == 4:
            break
        # A master acts at communication points: the order follows at the first 0.1 s point
        # at or after the crossing.
        switch = math.ceil(t / STEP - 1e-9) * STEP
        if switch > t:
            state = solve_ivp(rate, (t, switch), state, method="DOP853", rtol=1e-11,
                              atol=1e-9).y[:, -1]
            t = switch
        rudder, orders = -rudder, orders + 1
    if kind == "turning_circle":
        solution = pieces[0][1]
        at_90 = brentq(lambda s: sign * solution.sol(s)[5] - math.pi / 2, 0.0, solution.t[-1])
        x90, y90 = solution.sol(at_90)[3:5]
        return {"advance": x90, "transfer": sign * y90,
                "tactical_diameter": sign * solution.y[4, -1]}
    headings = []
    for _, solution in pieces[1:3]:  # after the second and after the third order
        times = np.linspace(solution.t[0], solution.t[-1], 20001)
        headings.append(sign * np.degrees(solution.sol(times)[5]))
    return {"first_overshoot": headings[0].max() - 10.0,
            "second_overshoot": -headings[1].min() - 10.0}


@pytest.mark.parametrize("kind", ["turning_circle", "zigzag"])
@pytest.mark.parametrize("side", ["starboard", "port"])
@pytest.mark.parametrize("ratio", [None, 1.2])
def test_quick_job_indices_equal_an_independent_integration(main_job, kind, side, ratio):
    """The report's indices (FMU, fmpy, 0.1 s steps, the harness's controllers and metrics)
    against scipy's: advance, transfer and tactical diameter to 1e-5, overshoots to 0.01 deg."""
    run = _runs(main_job[0])[(kind, side, ratio)]
    depth = 1000.0 if ratio is None else ratio * P.draft
    assert run["approach_speed_m_s"] == pytest.approx(_equilibrium(depth), rel=1e-9)
    reference = _reference(kind, side, depth)
    for name, value in reference.items():
        measured = run["metrics"][name]
        if kind == "turning_circle":
            assert measured == pytest.approx(value, rel=1e-5), (name, measured, value)
        else:
            assert measured == pytest.approx(value, abs=0.01), (name, measured, value)


def test_quick_job_physics(main_job):
    runs = _runs(main_job[0])
    deep = runs[("turning_circle", "starboard", None)]
    shallow = runs[("turning_circle", "starboard", 1.2)]
    port = runs[("turning_circle", "port", None)]
    assert deep["approach_speed_m_s"] == pytest.approx(8.23, abs=0.02)  # MSS tanker.m: 8.23
    assert shallow["approach_speed_m_s"] < deep["approach_speed_m_s"]
    assert shallow["metrics"]["tactical_diameter"] > 1.2 * deep["metrics"]["tactical_diameter"]
    assert port["metrics"]["tactical_diameter"] != pytest.approx(
        deep["metrics"]["tactical_diameter"], rel=1e-3)  # Y_T, N_T: not mirror images
    for key, run in runs.items():
        if key[2] is None:
            assert all(c["passed"] and c["applies"] for c in run["imo_criteria"]), key


def test_fmus_run_on_a_python_without_vesselfmu(main_job, tmp_path):
    """Plant FMU and surrogate FMU on numpy alone (fmpy is the host): the surrogate runs its
    compiled step, so the host needs no onnxruntime."""
    environment = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(environment)
    python = environment / "bin" / "python"
    subprocess.run([python, "-m", "pip", "install", "-q", "numpy", "fmpy"], check=True,
                   timeout=600)
    script = textwrap.dedent("""
        import importlib.util, json, os, sys
        import fmpy, numpy as np
        assert importlib.util.find_spec("vesselfmu") is None, "vesselfmu must not be importable"
        assert importlib.util.find_spec("plants") is None
        assert importlib.util.find_spec("onnxruntime") is None
        inputs = np.array([(0.0, 0.3, 80.0, 50.0)], dtype=[("time", float),
            ("rudder_command", float), ("shaft_speed_command", float), ("water_depth", float)])
        result = fmpy.simulate_fmu(sys.argv[1], stop_time=100.0, output_interval=1.0,
                                   input=inputs, start_values={"start_on_equilibrium": False,
                                                 "initial_surge_speed": 7.0})
        print(json.dumps({n: float(result[n][-1]) for n in result.dtype.names}), flush=True)
        # pythonfmu 0.7.0 may abort at exit (README, Hosts): leave without library destructors.
        os._exit(0)
    """)
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}

    def run_isolated(fmu):
        done = subprocess.run([python, "-c", script, str(fmu)], cwd=tmp_path,
                              capture_output=True, text=True, env=clean, timeout=300)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.strip().splitlines()[-1])

    surrogate = main_job[0] / "tanker_abkowitz.fmu"
    isolated = run_isolated(surrogate)
    inputs = np.array([(0.0, 0.3, 80.0, 50.0)], dtype=[
        ("time", float), ("rudder_command", float), ("shaft_speed_command", float),
        ("water_depth", float)])
    here = simulate_fmu(str(surrogate), stop_time=100.0, output_interval=1.0, input=inputs,
                        start_values={"start_on_equilibrium": False,
                                      "initial_surge_speed": 7.0})
    for name in ("u", "v", "r", "x", "y", "psi", "in_envelope"):
        assert isolated[name] == pytest.approx(float(here[name][-1]), rel=1e-12, abs=1e-15)
    final = run_isolated(main_job[0] / "tanker.fmu")
    start = TANKER.initial_state(np.array([0.3, 80.0, 50.0]), P, {"start_on_equilibrium": False,
                                                               "initial_surge_speed": 7.0})
    expected = simulate(TANKER, P, start, np.tile([0.3, 80.0, 50.0], (100, 1)), 1.0)[-1]
    for name, value in zip(TANKER.state_names, expected):
        assert final[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
    assert final["psi"] > math.radians(5)
