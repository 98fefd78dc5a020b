"""The tanker plant FMU, run through fmpy: modelDescription, trajectory equality, steps, state."""

from __future__ import annotations

import json
import math
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from fmpy.fmi1 import FMICallException

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.plants.integrators import advance
from vesselfmu.plants.tanker import straight_line_speed

from .fmu_driver import initialise, instantiate, open_fmu, read

TANKER = get_plant("tanker")
P = TANKER.default_parameters
STATES = TANKER.state_names
DEG = math.pi / 180


def test_fmpy_validate_reports_no_problem(tanker_fmu):
    assert validate_fmu(str(tanker_fmu)) == []


def test_model_description_has_units_starts_structure_and_default_experiment(tanker_fmu):
    with zipfile.ZipFile(tanker_fmu) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
        card = json.loads(archive.read("resources/model_card.json"))
        names = archive.namelist()
    units = {u.get("name"): u for u in root.find("UnitDefinitions")}
    variables = root.find("ModelVariables")
    by_name = {}
    for index, scalar in enumerate(variables, start=1):
        real = scalar.find("Real")
        assert real.get("unit") in units, scalar.get("name")
        assert scalar.get("description")
        if scalar.get("causality") in ("input", "parameter"):
            assert real.get("start") is not None, scalar.get("name")
        by_name[scalar.get("name")] = (index, scalar, real)
    assert {n: by_name[n][1].get("causality") for n in
            ("rudder_command", "shaft_speed_command", "water_depth")} == dict.fromkeys(
        ("rudder_command", "shaft_speed_command", "water_depth"), "input")
    for name, unit in (("u", "m/s"), ("v", "m/s"), ("r", "rad/s"), ("x", "m"), ("y", "m"),
                       ("psi", "rad"), ("rudder_angle", "rad"), ("shaft_speed", "rpm"),
                       ("speed", "m/s"), ("rudder_command", "rad"), ("water_depth", "m"),
                       ("initial_surge_speed", "m/s"), ("max_integration_step", "s")):
        assert by_name[name][2].get("unit") == unit
    assert by_name["psi"][2].get("displayUnit") == "deg"
    assert units["rad"].find("DisplayUnit").get("name") == "deg"
    assert float(units["rpm"].find("BaseUnit").get("factor")) == pytest.approx(2 * math.pi / 60)
    for name in ("rudder_limit", "rudder_rate_limit", "shaft_speed_limit"):
        assert by_name[name][1].get("causality") == "parameter"
    assert float(by_name["rudder_limit"][2].get("start")) == pytest.approx(35 * DEG)
    outputs = [by_name[n][0] for n in STATES + ("speed",)]
    structure = root.find("ModelStructure")
    assert [int(u.get("index")) for u in structure.find("Outputs")] == outputs
    assert [int(u.get("index")) for u in structure.find("InitialUnknowns")] == outputs
    assert root.find("DefaultExperiment").get("stepSize") == "0.1"
    assert root.find("CoSimulation").get("canHandleVariableCommunicationStepSize") == "true"
    assert card["plant"] == "tanker" and card["parameters"] and card["sources"]
    assert "resources/model_card.md" in names
    identifier = root.find("CoSimulation").get("modelIdentifier")
    assert f"resources/{identifier}.py" in names and f"binaries/linux64/{identifier}.so" in names


def test_outputs_equal_the_python_plant_under_the_same_inputs_and_steps(tanker_fmu):
    rng = np.random.default_rng(7)
    steps = rng.choice([0.05, 0.1, 0.25, 0.7, 2.0], size=400)
    rudder = np.repeat(rng.uniform(-40, 40, size=40) * DEG, 10)
    shaft = np.repeat(rng.uniform(40, 90, size=40), 10)
    depth = np.repeat(rng.uniform(22, 200, size=40), 10)
    start = {"rudder_command": 0.0, "shaft_speed_command": 70.0, "water_depth": 60.0}
    state = TANKER.initial_state(np.array([0.0, 70.0, 60.0]), P, {})
    worst = 0.0
    with open_fmu(tanker_fmu, start) as (fmu, refs):
        first = read(fmu, refs, STATES)
        np.testing.assert_allclose([first[n] for n in STATES], state, rtol=1e-12)
        t = 0.0
        for k, h in enumerate(steps):
            inputs = np.array([rudder[k], shaft[k], depth[k]])
            fmu.setReal([refs["rudder_command"], refs["shaft_speed_command"],
                         refs["water_depth"]], list(inputs))
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=float(h))
            t += h
            state = advance(TANKER, P, state, inputs, float(h), 0.1)
            values = read(fmu, refs, STATES)
            scale = np.maximum(np.abs(state), 1e-6)
            worst = max(worst, float(np.max(np.abs([values[n] for n in STATES] - state) / scale)))
    assert abs(state[5]) > 0.1  # the run manoeuvred
    assert worst < 1e-9


def test_results_do_not_depend_on_the_communication_step_beyond_the_integration_step(tanker_fmu):
    start = {"rudder_command": 20 * DEG, "max_integration_step": 0.1}
    samples = {}
    for step in (0.1, 0.5, 2.0):
        with open_fmu(tanker_fmu, start) as (fmu, refs):
            for k in range(int(round(200 / step))):
                fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
            samples[step] = np.array(list(read(fmu, refs, STATES).values()))
    np.testing.assert_allclose(samples[0.5], samples[0.1], rtol=1e-11)
    np.testing.assert_allclose(samples[2.0], samples[0.1], rtol=1e-11)
    assert samples[0.1][5] > 0.2  # turning by 200 s


@pytest.mark.parametrize("shaft, depth", [(80.0, 1000.0), (60.0, 22.152)])
def test_initial_surge_speed_zero_starts_on_the_straight_line_equilibrium(tanker_fmu, shaft,
                                                                          depth):
    start = {"shaft_speed_command": shaft, "water_depth": depth}
    with open_fmu(tanker_fmu, start) as (fmu, refs):
        values = read(fmu, refs, ("u", "v", "r", "shaft_speed", "speed"))
        assert values["u"] == pytest.approx(straight_line_speed(shaft, depth, P), rel=1e-12)
        assert values["shaft_speed"] == shaft and values["v"] == 0.0
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=100.0)
        after = read(fmu, refs, ("u",))
        # It stays there, but for the slow drift that the propeller's Y_T, N_T start.
        assert after["u"] == pytest.approx(values["u"], rel=2e-4)
    with open_fmu(tanker_fmu, {**start, "initial_surge_speed": 5.0}) as (fmu, refs):
        assert read(fmu, refs, ("u",))["u"] == 5.0


def test_psi_is_continuous_through_full_turns(tanker_fmu):
    with open_fmu(tanker_fmu, {"rudder_command": 35 * DEG}) as (fmu, refs):
        headings = []
        for k in range(1600):
            fmu.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)
            headings.append(read(fmu, refs, ("psi",))["psi"])
    assert headings[-1] > 2 * math.pi
    assert np.max(np.abs(np.diff(headings))) < 0.02


def test_actuator_limits_are_parameters_of_the_fmu(tanker_fmu):
    start = {"rudder_command": 30 * DEG, "rudder_limit": 10 * DEG, "rudder_rate_limit": 5 * DEG}
    with open_fmu(tanker_fmu, start) as (fmu, refs):
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.0)
        assert read(fmu, refs, ("rudder_angle",))["rudder_angle"] == pytest.approx(5 * DEG)
        fmu.doStep(currentCommunicationPoint=1.0, communicationStepSize=30.0)
        assert read(fmu, refs, ("rudder_angle",))["rudder_angle"] == pytest.approx(10 * DEG)


def test_bad_inputs_and_settings_get_a_discard_not_a_crash(tanker_fmu):
    with open_fmu(tanker_fmu) as (fmu, refs):
        fmu.setReal([refs["water_depth"]], [10.0])
        with pytest.raises(FMICallException, match="discard"):
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
        fmu.setReal([refs["water_depth"]], [100.0])
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)  # recovers
        fmu.setReal([refs["rudder_command"]], [math.nan])
        with pytest.raises(FMICallException, match="discard"):
            fmu.doStep(currentCommunicationPoint=0.1, communicationStepSize=0.1)
        with pytest.raises(FMICallException, match="discard"):
            fmu.doStep(currentCommunicationPoint=0.1, communicationStepSize=-1.0)
    for setting in ({"rudder_limit": 0.0}, {"max_integration_step": 0.0},
                    {"initial_surge_speed": -1.0}, {"water_depth": 18.0}):
        fmu, refs = instantiate(tanker_fmu)
        with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
            initialise(fmu, refs, setting)
        with pytest.raises(FMICallException, match="discard"):
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
        fmu.terminate()
        fmu.freeInstance()


def test_fmus_of_different_settings_run_side_by_side_in_one_process(tanker_fmu, tmp_path):
    slow_rudder = build_plant_fmu("tanker", tmp_path / "slow.fmu",
                                  {"rudder_rate_limit": 1.0 * DEG})
    with zipfile.ZipFile(slow_rudder) as a, zipfile.ZipFile(tanker_fmu) as b:
        ids = {ElementTree.fromstring(z.read("modelDescription.xml")).find("CoSimulation")
               .get("modelIdentifier") for z in (a, b)}
    assert len(ids) == 2  # unique module names
    start = {"rudder_command": 30 * DEG}
    with open_fmu(tanker_fmu, start, "a") as (fast, fast_refs), \
            open_fmu(slow_rudder, start, "b") as (slow, slow_refs):
        for k in range(10):
            fast.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)
            slow.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)
        fast_rudder = read(fast, fast_refs, ("rudder_angle",))["rudder_angle"]
        slow_rudder_angle = read(slow, slow_refs, ("rudder_angle",))["rudder_angle"]
    assert fast_rudder == pytest.approx(23.3 * DEG, rel=1e-9)
    assert slow_rudder_angle == pytest.approx(10.0 * DEG, rel=1e-9)


def test_rebuilding_gives_identical_bytes(tanker_fmu, tmp_path):
    again = build_plant_fmu("tanker", tmp_path / "again.fmu")
    assert again.read_bytes() == tanker_fmu.read_bytes()
