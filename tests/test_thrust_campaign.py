"""The campaigns of the vehicles steered by thrust, flown on their plant FMUs through fmpy: the
USV's differential-thrust turns and spiral, the AUV's vectored-thrust turns and vertical
zig-zags; and `vesselfmu run --plant usv|auv --quick`."""

from __future__ import annotations

import json
import math

import pytest

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import ConfigurationError, get_plant
from vesselfmu.validation.campaign import fly
from vesselfmu.validation.cosim import ScenarioRunner
from vesselfmu.validation.thrust_scenarios import (DifferentialTurn, Spiral, ThrustApproach,
                                                   VectoredTurn, VerticalZigZag, seed002_cases,
                                                   thrust_campaign)

from .command import vesselfmu


def _fly(fmu, scenarios, plant):
    return fly(fmu, [(None, s) for s in scenarios], get_plant(plant).default_parameters.length,
               progress=lambda text: None)


@pytest.fixture(scope="module")
def usv_fmu(tmp_path_factory):
    return build_plant_fmu("usv", tmp_path_factory.mktemp("usv") / "usv.fmu")


@pytest.fixture(scope="module")
def auv_fmu(tmp_path_factory):
    return build_plant_fmu("auv", tmp_path_factory.mktemp("auv") / "auv.fmu")


def _kinematic_radius_check(metrics, series):
    """In the steady turn, speed = yaw rate x radius of the fitted circle."""
    radius = metrics["steady_turning_diameter"] / 2.0
    speed = float(series["speed"][-1])
    return speed / (math.radians(metrics["steady_yaw_rate"]) * radius)


def test_usv_differential_turns_mirror_and_tighten_with_the_differential(usv_fmu):
    results = _fly(usv_fmu, [DifferentialTurn(differential=d, side=s)
                             for d in (50.0, 100.0) for s in ("starboard", "port")], "usv")
    half, full = results[0].metrics, results[2].metrics
    for starboard, port in ((results[0], results[1]), (results[2], results[3])):
        assert port.metrics["tactical_diameter"] == pytest.approx(
            starboard.metrics["tactical_diameter"], rel=1e-6)
        assert starboard.series["psi"][-1] > 0 > port.series["psi"][-1]
        assert _kinematic_radius_check(starboard.metrics, starboard.series) == pytest.approx(
            1.0, abs=0.02)
    assert full["tactical_diameter"] < half["tactical_diameter"]
    assert full["steady_yaw_rate"] > half["steady_yaw_rate"] > 0.0
    assert all(not r.criteria for r in results)  # IMO criteria are for ships


def test_usv_spiral_is_antisymmetric_monotonic_and_without_a_loop(usv_fmu):
    (result,) = _fly(usv_fmu, [Spiral(largest=60.0, step=30.0, hold=40.0)], "usv")
    metrics = result.metrics
    assert metrics["levels"] == [60.0, 30.0, 0.0, -30.0, -60.0, -30.0, 0.0, 30.0, 60.0]
    rates = metrics["steady_yaw_rates"]
    assert rates[0] > rates[1] > abs(rates[2]) and rates[2] == pytest.approx(0.0, abs=1e-6)
    assert rates[3] == pytest.approx(-rates[1], rel=1e-6)
    assert metrics["loop_width"] < 1e-3  # the Otter is directionally stable
    ports = result.series["port_thruster_command"]
    assert ports.max() == pytest.approx(800.0) and ports.min() == pytest.approx(200.0)


def test_auv_vectored_turns_and_vertical_zigzags(auv_fmu):
    results = _fly(auv_fmu, [VectoredTurn(deflection=15.0), VectoredTurn(deflection=30.0),
                             VerticalZigZag(first="dive"), VerticalZigZag(first="rise")], "auv")
    gentle, hard, dive, rise = (r.metrics for r in results)
    assert hard["tactical_diameter"] < gentle["tactical_diameter"]
    assert _kinematic_radius_check(hard, results[1].series) == pytest.approx(1.0, abs=0.03)
    assert results[0].series["z"][0] == pytest.approx(20.0)  # the approach depth
    for zigzag in (dive, rise):
        assert zigzag["first_overshoot"] > 0.0 and zigzag["second_overshoot"] > 0.0
        assert len(zigzag["execute_times"]) == 5
    assert dive["largest_depth_change"] > 0.3 and rise["largest_depth_change"] < -0.3
    assert dive["first_overshoot"] == pytest.approx(rise["first_overshoot"], rel=0.05)


def test_a_scenario_needs_its_variables(usv_fmu):
    with ScenarioRunner(usv_fmu) as runner:
        with pytest.raises(ConfigurationError, match="lacks the variables thrust_command"):
            runner.run(VectoredTurn(approach=ThrustApproach()))
    with pytest.raises(ConfigurationError, match="allowed: auv, usv"):
        thrust_campaign(get_plant("tanker"))
    with pytest.raises(ConfigurationError, match="differential must be in"):
        DifferentialTurn(differential=250.0)
    with pytest.raises(ConfigurationError, match="allowed: dive, rise"):
        VerticalZigZag(first="sink")


@pytest.mark.slow
@pytest.mark.parametrize("plant, tables", [("usv", ("## Turning circles", "## Spiral")),
                                           ("auv", ("## Turning circles", "## Vertical zig"))])
def test_main_job_of_a_thrust_steered_plant(plant, tables, tmp_path):
    output = tmp_path / "out"
    done = vesselfmu("run", "--plant", plant, "--quick", "-o", output, cwd=tmp_path,
                     timeout=2400)
    assert done.returncode == 0, done.stderr[-2000:]
    report = (output / "report.md").read_text()
    assert all(table in report for table in tables)
    document = json.loads((output / "report.json").read_text())
    assert [run["scenario"] for run in document["runs"]] == [
        s.name for _, s in thrust_campaign(get_plant(plant))]
    assert all((output / name).stat().st_size > 10_000 for name in document["plots"])
    assert (output / f"{plant}.fmu").exists()
    # Its surrogate, trained on the craft's random recipe and flown on the same campaign.
    name = f"{plant}_mlp_lbfgs"
    assert f"## Surrogate `{name}` against the plant" in report
    assert {f"{name}.onnx", f"{name}.fmu", f"{name}_tracks.png",
            f"{name}_error_boxplot.png"} <= {p.name for p in output.iterdir()}
    comparisons = document["surrogates"][name]["comparisons"]
    campaign = thrust_campaign(get_plant(plant))
    assert [c["scenario"] for c in comparisons] == [s.name for _, s in campaign]
    for c in comparisons:
        assert c["failures"] == {"closed_loop": None, "replay": None}
        tactical = c["index_errors"].get("tactical_diameter_per_length")
        if tactical:
            assert abs(tactical["relative_error_percent"]) < 5.0, c["scenario"]


def test_seed002_cases_start_from_rest_and_turn_the_right_way(usv_fmu):
    """Seed 002's named cases: 18 held-thruster runs of 30 s from rest (its Table 1)."""
    cases = dict((case.name, case) for _, case in seed002_cases(0.9715))
    assert len(cases) == 18 and cases["starboard -500"].starboard == pytest.approx(-485.75)
    with ScenarioRunner(usv_fmu) as runner:
        runs = {name: runner.run(cases[name]).series
                for name in ("port +1000", "starboard +1000", "both +1000", "both -1000")}
    for series in runs.values():
        assert series["time"][-1] == pytest.approx(30.0)
        assert series["u"][0] == 0.0 and series["port_thruster_speed"][0] == 0.0  # at rest
    assert runs["port +1000"]["psi"][-1] > 0.5 > -0.5 > runs["starboard +1000"]["psi"][-1]
    assert abs(runs["both +1000"]["psi"][-1]) < 1e-9 and runs["both +1000"]["u"][-1] > 2.5
    assert runs["both -1000"]["u"][-1] < -1.0
