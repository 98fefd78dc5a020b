"""The surrogate FMUs (pythonfmu with its compiled step or onnxruntime, and native C), run through
fmpy: interface, equality with the Python free run and with each other, envelope, state, reset
and bad input."""

from __future__ import annotations

import json
import math
import re
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from vesselfmu.fmu_build.builder import build_surrogate_fmu
from vesselfmu.plants import ConfigurationError
from vesselfmu.surrogates.datasets import STATE_NAMES
from vesselfmu.surrogates.dynamics import free_run
from vesselfmu.surrogates.model_metadata import CAPTIVE, SurrogateMetadata
from vesselfmu.validation.cosim import ScenarioRunner
from vesselfmu.validation.scenarios import Approach, ZigZag

from .command import vesselfmu
from .fmu_driver import initialise, instantiate, open_fmu, read

DEG = math.pi / 180


@pytest.fixture(params=["python", "onnxruntime", "native"])
def surrogate_fmu(request):
    return request.getfixturevalue(f"{request.param}_surrogate_fmu")


def _variables(path):
    """name -> (causality, unit of a Real or "Boolean", start)."""
    with zipfile.ZipFile(path) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    return {v.get("name"): (v.get("causality"), v[0].get("unit", v[0].tag), v[0].get("start"))
            for v in root.find("ModelVariables")}


def test_validates_and_has_the_plant_interface_plus_in_envelope(surrogate_fmu, tanker_fmu):
    assert validate_fmu(str(surrogate_fmu)) == []
    plant, surrogate = _variables(tanker_fmu), _variables(surrogate_fmu)
    assert {k: v[:2] for k, v in surrogate.items() if k != "in_envelope"} == {
        k: v[:2] for k, v in plant.items()}
    assert surrogate["in_envelope"] == ("output", "1", None)
    assert surrogate["start_on_equilibrium"] == ("parameter", "Boolean", "true")
    with zipfile.ZipFile(surrogate_fmu) as archive:
        card = json.loads(archive.read("resources/model_card.json"))
        assert "resources/model.onnx" in archive.namelist()
    assert card["kind"] == "surrogate" and card["identifier"]["name"] == "mlp-lm"
    assert card["envelope"]["u"][1] > card["envelope"]["u"][0]


def test_outputs_equal_the_python_free_run(surrogate_fmu, trained):
    segment = trained.parts["train"][0]
    start = segment.states[50]
    commands = segment.commands[50:250]
    steps = np.resize([0.1, 0.5, 1.0, 0.25], len(commands))
    # The recorded state at sample 50: its velocities, position and heading.
    settings = {"start_on_equilibrium": False, **dict(zip(
                    ("initial_surge_speed", "initial_sway_speed", "initial_yaw_rate",
                     "initial_x", "initial_y", "initial_heading"), start[:6])),
                "shaft_speed_command": start[7], "water_depth": commands[0, 2],
                "rudder_command": commands[0, 0]}
    with open_fmu(surrogate_fmu, settings) as (fmu, refs):
        first = np.array(list(read(fmu, refs, STATE_NAMES).values()))
        t, worst = 0.0, 0.0
        state = first
        for command, h in zip(commands, steps):
            fmu.setReal([refs["rudder_command"], refs["shaft_speed_command"],
                         refs["water_depth"]], list(command))
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=float(h))
            t += h
            state = free_run(trained.surrogate, state, command[None, :], float(h), 0.1)[-1]
            values = np.array(list(read(fmu, refs, STATE_NAMES).values()))
            worst = max(worst, float(np.max(np.abs(values - state) / (np.abs(state) + 1e-6))))
        assert read(fmu, refs, ["in_envelope"])["in_envelope"] == 1.0
    np.testing.assert_array_equal(first[[0, 1, 2, 3, 4, 5, 7]], start[[0, 1, 2, 3, 4, 5, 7]])
    assert first[6] == 0.0  # the rudder starts amidships, as the plant's
    assert worst < 1e-9


def test_leaving_the_envelope_is_reported(surrogate_fmu, trained):
    messages = []
    fmu, refs = instantiate(surrogate_fmu, "envelope", messages=messages)
    initialise(fmu, refs, {"start_on_equilibrium": False, "initial_surge_speed": 5.0,
                           "water_depth": 300.0})
    fmu.setReal([refs["water_depth"]], [19.0])  # z = 34: far shallower than any training data
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert fmu.getReal([refs["in_envelope"]]) == [0.0]
    fmu.terminate()
    fmu.freeInstance()
    warnings = [m for status, m in messages if status == 1]
    assert any("left its training envelope: depth_parameter" in m for m in warnings), messages
    assert not any("%" in m for _, m in messages)


def test_state_round_trip_and_reset(surrogate_fmu):
    start = {"start_on_equilibrium": False, "initial_surge_speed": 6.0,
             "rudder_command": 15 * DEG, "water_depth": 80.0}
    with open_fmu(surrogate_fmu, start) as (fmu, refs):
        for k in range(50):
            fmu.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)
        saved = fmu.getFMUState()
        serialised = fmu.serializeFMUState(saved)

        def continuation():
            for k in range(50, 120):
                fmu.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)
            return list(read(fmu, refs, STATE_NAMES + ("in_envelope",)).values())

        reference = continuation()
        fmu.setFMUState(saved)
        assert continuation() == reference
        fmu.setFMUState(fmu.deserializeFMUState(serialised))
        assert continuation() == reference
        fmu.freeFMUState(saved)
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setBoolean([refs["start_on_equilibrium"]], [False])
        fmu.setReal([refs[n] for n in start if n != "start_on_equilibrium"],
                    [v for n, v in start.items() if n != "start_on_equilibrium"])
        fmu.exitInitializationMode()
        assert read(fmu, refs, ["u", "psi"]) == {"u": 6.0, "psi": 0.0}


def test_bad_inputs_are_answered_with_discard(surrogate_fmu):
    with open_fmu(surrogate_fmu, {"start_on_equilibrium": False,
                                  "initial_surge_speed": 6.0}) as (fmu, refs):
        for name, value in (("rudder_command", math.nan), ("shaft_speed_command", math.inf),
                            ("water_depth", 10.0)):
            fmu.setReal([refs[name]], [value])
            with pytest.raises(FMICallException, match="discard"):
                fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
            fmu.setReal([refs[name]], [{"water_depth": 1000.0, "shaft_speed_command": 80.0}
                                       .get(name, 0.0)])
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)


def test_build_surrogate_refuses_a_file_that_is_not_a_surrogate(tmp_path):
    (tmp_path / "bad.onnx").write_bytes(b"not onnx")
    done = vesselfmu("build-surrogate", tmp_path / "bad.onnx", "-o", tmp_path / "x.fmu",
                     cwd=tmp_path)
    assert done.returncode == 2 and "cannot read ONNX model" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.onnx"]


def test_native_fmu_is_compiled_c_and_equals_the_python_fmu(model_file):
    python_fmu = build_surrogate_fmu(model_file, model_file.with_name("py.fmu"))
    native_fmu = build_surrogate_fmu(model_file, model_file.with_name("c.fmu"), native=True)
    with zipfile.ZipFile(native_fmu) as archive:
        names = archive.namelist()
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    assert not any(n.startswith("resources/pythonfmu") or n.endswith(".py") for n in names)
    assert {"sources/native_surrogate.c", "sources/model.h", "resources/model.onnx"} <= set(names)
    assert root.find("CoSimulation").get("needsExecutionTool") == "false"
    rng = np.random.default_rng(7)
    steps = rng.choice([0.05, 0.1, 0.35, 1.0, 2.5], size=300)
    commands = np.column_stack([rng.uniform(-0.5, 0.5, 300), rng.uniform(40, 80, 300),
                                rng.choice([1000.0, 60.0, 30.0], 300)])
    names = STATE_NAMES + ("speed", "in_envelope")
    runs = []
    for path in (python_fmu, native_fmu):
        rows = []
        with open_fmu(path, {"water_depth": 1000.0}) as (fmu, refs):  # equilibrium start
            t = 0.0
            for command, h in zip(commands, steps):
                fmu.setReal([refs["rudder_command"], refs["shaft_speed_command"],
                             refs["water_depth"]], list(command))
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=float(h))
                t += h
                rows.append(list(read(fmu, refs, names).values()))
        runs.append(np.array(rows))
    scale = np.max(np.abs(runs[0]), axis=0) + 1e-12
    assert np.max(np.abs(runs[0] - runs[1]) / scale) < 1e-12


def test_a_float32_native_fmu_tracks_the_float64_one_and_says_so(model_file, native_surrogate_fmu,
                                                                  tmp_path):
    """--precision float32 through the CLI: the network in single precision, so a 20/20
    zig-zag departs from the double-precision FMU by float rounding grown over the run (bounded
    at 1e-4 of each channel's largest magnitude, a hundredth of the 1 % error goal; a wrong
    weight layout is of order 1), yet is not the same FMU; without --native it is refused."""
    single = tmp_path / "single.fmu"
    done = vesselfmu("build-surrogate", str(model_file), "-o", str(single), "--native",
                     "--precision", "float32", "--platforms", "linux64", "--no-references",
                     cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(single) as archive:
        card = json.loads(archive.read("resources/model_card.json"))
        header = archive.read("sources/model.h").decode()
        identifier = ElementTree.fromstring(archive.read("modelDescription.xml")).find(
            "CoSimulation").get("modelIdentifier")
    assert "single precision" in json.dumps(card)
    assert "static const float ALIGNED" in header
    with zipfile.ZipFile(native_surrogate_fmu) as archive:
        assert identifier != ElementTree.fromstring(archive.read("modelDescription.xml")).find(
            "CoSimulation").get("modelIdentifier")
    scenario = ZigZag(rudder=20.0, heading=20.0, side="starboard",
                      approach=Approach(shaft_speed=70))
    runs = []
    for path in (native_surrogate_fmu, single):
        with ScenarioRunner(path) as runner:
            runs.append(runner.run(scenario).series)
    assert len(runs[0]) == len(runs[1]) > 1000 and np.ptp(runs[0]["psi"]) > 0.3
    for name in ("u", "v", "r", "x", "y", "psi"):
        scale = float(np.max(np.abs(runs[0][name])))
        difference = float(np.max(np.abs(runs[0][name] - runs[1][name])))
        assert 0.0 < difference <= 1e-4 * scale, (name, difference, scale)
    refused = vesselfmu("build-surrogate", str(model_file), "-o", str(tmp_path / "x.fmu"),
                        "--precision", "float32", "--no-references", cwd=tmp_path)
    assert refused.returncode == 2 and "needs --native" in refused.stderr
    assert "Traceback" not in refused.stderr and not (tmp_path / "x.fmu").exists()


def test_native_build_refuses_captive_models_and_missing_compilers(model_file, monkeypatch):
    from vesselfmu.fmu_build import native
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.raises(ConfigurationError, match="needs a C compiler: 'no-such-compiler'"):
        build_surrogate_fmu(model_file, model_file.with_name("x.fmu"), native=True)
    assert not model_file.with_name("x.fmu").exists()
    with pytest.raises(ConfigurationError, match="dynamic surrogates only"):
        native.build_native_surrogate_fmu(b"", SurrogateMetadata(
            kind=CAPTIVE, plant="tanker", identifier={}, recipe={}, dataset_sha256="",
            metrics={}, envelope={}, inputs={}, outputs={}, units={}, draft=18.46), "x.fmu")


def test_translator_refuses_operators_it_does_not_know():
    from onnx import TensorProto, helper

    from vesselfmu.fmu_build.onnx_to_c import translate

    graph = helper.make_graph([helper.make_node("Tan", ["x"], ["y"])], "g",
                              [helper.make_tensor_value_info("x", TensorProto.DOUBLE, [1, 2])],
                              [helper.make_tensor_value_info("y", TensorProto.DOUBLE, [1, 2])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 20)])
    with pytest.raises(ConfigurationError, match="operator Tan is not supported"):
        translate(model)


# --------------------------------------------------------------------- where a run starts
# Starts from given velocities (u [m/s], v [m/s], r [rad/s]): ahead and turning, at rest, astern.
# A surrogate's equations take any finite values (in_envelope says whether it was trained there).
GIVEN_VELOCITIES = [(6.0, 0.2, -0.003), (0.0, 0.0, 0.0), (-1.0, 0.1, 0.01)]
GIVEN_INPUTS = {"rudder_command": 10 * DEG, "shaft_speed_command": 70.0, "water_depth": 200.0}
GIVEN_POSITION = {"initial_x": 50.0, "initial_y": -20.0, "initial_heading": 1.2}


def _given(velocities) -> dict:
    return {"start_on_equilibrium": False, **dict(zip(
        ("initial_surge_speed", "initial_sway_speed", "initial_yaw_rate"), velocities)),
        **GIVEN_POSITION, **GIVEN_INPUTS}


@pytest.mark.parametrize("velocities", GIVEN_VELOCITIES)
def test_a_start_from_given_velocities_is_exactly_that_state(surrogate_fmu, trained, velocities):
    """start_on_equilibrium false: the outputs at t = 0 are the given state (the rudder
    amidships, the shaft at its command), and the first step is the numpy free run's from
    there."""
    state = np.array([*velocities, *GIVEN_POSITION.values(), 0.0,
                      GIVEN_INPUTS["shaft_speed_command"]])
    with open_fmu(surrogate_fmu, _given(velocities)) as (fmu, refs):
        assert fmu.getBoolean([refs["start_on_equilibrium"]]) == [False]
        np.testing.assert_array_equal(list(read(fmu, refs, STATE_NAMES).values()), state)
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.0)
        after = np.array(list(read(fmu, refs, STATE_NAMES).values()))
    command = np.array([list(GIVEN_INPUTS.values())])
    reference = free_run(trained.surrogate, state, command, 1.0, 0.1)[-1]
    assert np.all(np.isfinite(reference))
    np.testing.assert_allclose(after, reference, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("velocities", GIVEN_VELOCITIES)
def test_python_and_native_fmus_agree_from_a_given_start_in_simulate_fmu(
        python_surrogate_fmu, native_surrogate_fmu, velocities):
    """fmpy's simulate_fmu sets start_on_equilibrium from a Python bool (fmi2SetBoolean): both
    FMUs start at the given state and agree over 20 s."""
    names = list(STATE_NAMES) + ["speed", "in_envelope"]
    runs = [simulate_fmu(str(path), stop_time=20.0, step_size=0.5, output_interval=0.5,
                         start_values=_given(velocities), output=names)
            for path in (python_surrogate_fmu, native_surrogate_fmu)]
    python, native = (np.array([list(row)[1:] for row in run]) for run in runs)
    np.testing.assert_array_equal(python[0, :3], velocities)
    scale = np.max(np.abs(python), axis=0) + 1e-12
    assert np.max(np.abs(python - native) / scale) < 1e-12


@pytest.mark.parametrize("setting, reason", [
    ({"initial_yaw_rate": 0.01}, re.escape(
        "initialisation failed: start_on_equilibrium = true starts on the straight-line "
        "equilibrium (v = r = 0), which contradicts initial_yaw_rate = 0.01: set "
        "start_on_equilibrium = false to start from given velocities")),
    ({"start_on_equilibrium": False, "initial_sway_speed": math.nan},
     "initialisation failed: initial_sway_speed must be a finite number, got -?nan"),
])
def test_impossible_start_values_fail_the_initialisation(surrogate_fmu, setting, reason):
    messages = []
    fmu, refs = instantiate(surrogate_fmu, messages=messages)
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        initialise(fmu, refs, setting)
    errors = [text for status, text in messages if status >= 3]
    assert any(re.fullmatch(reason, text) for text in errors), errors
    with pytest.raises(FMICallException, match="discard"):
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    fmu.terminate()
    fmu.freeInstance()


def test_a_boolean_is_set_as_a_boolean_and_a_real_as_a_real(surrogate_fmu):
    """fmi2SetReal on the Boolean and fmi2SetBoolean on a Real are refused (native: fmi2Error;
    pythonfmu: fmi2Fatal, its only answer to an exception there), the values left as they were;
    the FMU initialises afterwards."""
    messages = []
    fmu, refs = instantiate(surrogate_fmu, messages=messages)
    with pytest.raises(FMICallException, match="fmi2SetReal"):
        fmu.setReal([refs["start_on_equilibrium"]], [0.0])
    with pytest.raises(FMICallException, match="fmi2SetBoolean"):
        fmu.setBoolean([refs["initial_surge_speed"]], [True])
    assert fmu.getBoolean([refs["start_on_equilibrium"]]) == [True]
    initialise(fmu, refs, {"water_depth": 1000.0})
    assert read(fmu, refs, ["v", "r"]) == {"v": 0.0, "r": 0.0}
    fmu.terminate()
    fmu.freeInstance()
