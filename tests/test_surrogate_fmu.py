"""The surrogate FMU, run through fmpy: interface, equality with the Python free run, envelope,
state, reset and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       free)
from fmpy.validation import validate_fmu

from fmu_build.builder import build_surrogate_fmu
from surrogates.datasets import STATE_NAMES, make_dataset
from surrogates.dynamics import free_run
from surrogates.training import save, train_surrogate

from .fmu_driver import open_fmu, read

DEG = math.pi / 180


@pytest.fixture(scope="module")
def trained():
    return train_surrogate("mlp-lm", make_dataset("random", samples=2500, seed=4),
                           hyper_parameters={"max_epochs": 15})


@pytest.fixture(scope="module")
def surrogate_fmu(trained, tmp_path_factory):
    folder = tmp_path_factory.mktemp("surrogate")
    save(trained, folder / "model.onnx")
    return build_surrogate_fmu(folder / "model.onnx", folder / "tanker_lm.fmu")


def _variables(path):
    with zipfile.ZipFile(path) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    return {v.get("name"): (v.get("causality"), v.find("Real").get("unit"))
            for v in root.find("ModelVariables")}


def test_validates_and_has_the_plant_interface_plus_in_envelope(surrogate_fmu, tanker_fmu):
    assert validate_fmu(str(surrogate_fmu)) == []
    plant, surrogate = _variables(tanker_fmu), _variables(surrogate_fmu)
    assert {k: v for k, v in surrogate.items() if k != "in_envelope"} == plant
    assert surrogate["in_envelope"] == ("output", "1")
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
    settings = {"initial_surge_speed": start[0], "shaft_speed_command": start[7],
                "water_depth": commands[0, 2], "rudder_command": commands[0, 0]}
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
    assert first[0] == start[0] and first[7] == start[7]
    assert worst < 1e-9


def test_leaving_the_envelope_is_reported(surrogate_fmu, trained):
    messages = []
    description = read_model_description(str(surrogate_fmu))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(surrogate_fmu)),
                    modelIdentifier=description.coSimulation.modelIdentifier,
                    instanceName="envelope")
    refs = {v.name: v.valueReference for v in description.modelVariables}

    def logger(_env, _name, status, _category, message):
        messages.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([refs["initial_surge_speed"], refs["water_depth"]], [5.0, 300.0])
    fmu.exitInitializationMode()
    fmu.setReal([refs["water_depth"]], [19.0])  # z = 34: far shallower than any training data
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert fmu.getReal([refs["in_envelope"]]) == [0.0]
    fmu.terminate()
    fmu.freeInstance()
    warnings = [m for status, m in messages if status == 1]
    assert any("left its training envelope: depth_parameter" in m for m in warnings), messages
    assert not any("%" in m for _, m in messages)


def test_state_round_trip_and_reset(surrogate_fmu):
    start = {"initial_surge_speed": 6.0, "rudder_command": 15 * DEG, "water_depth": 80.0}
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
        fmu.setReal([refs[n] for n in start], list(start.values()))
        fmu.exitInitializationMode()
        assert read(fmu, refs, ["u", "psi"]) == {"u": 6.0, "psi": 0.0}


def test_bad_inputs_are_answered_with_discard(surrogate_fmu):
    with open_fmu(surrogate_fmu, {"initial_surge_speed": 6.0}) as (fmu, refs):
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
    done = subprocess.run([sys.executable, "-m", "validation.cli", "build-surrogate",
                           str(tmp_path / "bad.onnx"), "-o", str(tmp_path / "x.fmu")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2 and "cannot read ONNX model" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.onnx"]
