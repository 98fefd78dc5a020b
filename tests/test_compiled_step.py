"""The pythonfmu surrogate FMU's compiled step graph (C through ctypes) against onnxruntime on the
same ONNX file: step by step, over a flown manoeuvre, and the fall-back to onnxruntime where the
library does not fit; the vectorisable tanh of the C translation (double and single precision)
against numpy's."""

from __future__ import annotations

import ctypes
import hashlib
import json
import subprocess
import zipfile

import numpy as np
import onnx
import pytest
from onnx.inliner import inline_local_functions

from vesselfmu.fmu_build import native, toolchains
from vesselfmu.fmu_build.builder import build_surrogate_fmu
from vesselfmu.fmu_build.onnx_to_c import CLONES, SINGLE_TANH, TANH, translate
from vesselfmu.fmu_build.runtime.step_graph import CompiledStepGraph, OnnxStepGraph
from vesselfmu.validation.cosim import ScenarioRunner
from vesselfmu.validation.scenarios import Approach, ZigZag

from .fmu_driver import open_fmu, rebuilt

ATOL = 1e-12  # relative to each output's scale over the run


def _library(tmp_path, model: bytes):
    members, entry = native.compiled_step_resources(model)
    for name, data in members.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    (tmp_path / "model.onnx").write_bytes(model)
    library = entry["libraries"][toolchains.platform_folder()]["path"]
    return CompiledStepGraph(str(tmp_path / library), entry["function"], entry["advance"],
                             entry["digest_symbol"], entry["model_sha256"],
                             entry["sizes"]), OnnxStepGraph(str(tmp_path), "model.onnx")


def test_the_compiled_step_equals_onnxruntime_across_the_envelope(model_file, tmp_path):
    model = model_file.read_bytes()
    compiled, reference = _library(tmp_path, model)
    graph = onnx.load_from_string(model).graph
    sizes = {i.name: i.type.tensor_type.shape.dim[1].dim_value for i in graph.input}
    random = np.random.default_rng(7)
    for _ in range(200):  # states from rest to beyond the training range, both rudder sides
        state = random.uniform(-1.0, 1.0, sizes["state"]) * [12, 2, 0.02, 5e3, 5e3, 7, 0.6, 80]
        command = random.uniform(-1.0, 1.0, sizes["command"]) * [0.6, 90, 0] + [0, 0, 60]
        actuator = random.uniform(0.5, 2.0, sizes["actuator"])
        dt = float(random.uniform(0.0, 2.0))
        got = compiled.run(state, command, dt, actuator)
        expected = reference.run(state, command, dt, actuator)
        for a, b in zip(got, expected):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))


def test_the_state_rate_function_compiles_to_the_bits_of_its_inlined_graph(model_file, tmp_path):
    """The exported step graph calls its state rate (a model-local function) in each RK4 stage;
    the translation keeps it one C function and gives the same bits as the graph with the
    function inlined by onnx's own inliner (every node written out, as onnxruntime runs it)."""
    model = onnx.load(model_file)
    calls = [node for node in model.graph.node if node.domain == "vesselfmu"]
    assert len(model.functions) == 1 and len(calls) == 4
    source = translate(model)
    assert source.count("static OUTLINED void function_0(") == 1
    assert source.count("function_0(") == 1 + 4
    inlined = inline_local_functions(model)
    assert not inlined.functions
    by_function, _ = _library(tmp_path / "function", model_file.read_bytes())
    by_nodes, _ = _library(tmp_path / "inlined", inlined.SerializeToString())
    random = np.random.default_rng(11)
    for _ in range(50):
        state = random.uniform(-1.0, 1.0, 8) * [12, 2, 0.02, 5e3, 5e3, 7, 0.6, 80]
        command = random.uniform(-1.0, 1.0, 3) * [0.6, 90, 0] + [0, 0, 60]
        actuator = random.uniform(0.5, 2.0, len(by_nodes.actuator))
        for a, b in zip(by_function.run(state, command, 0.7, actuator),
                        by_nodes.run(state, command, 0.7, actuator)):
            np.testing.assert_array_equal(a, b)


def test_the_compiled_sub_steps_and_envelope_test_equal_onnxruntime(model_file, tmp_path):
    """advance: several steps, each from the last one's state, then whether every feature lies in
    its bounds; bounds around the state reached, one at a time moved past it (either side, by a
    relative 1e-9), and a NaN state (outside)."""
    compiled, reference = _library(tmp_path, model_file.read_bytes())
    state = np.array([7.0, 0.3, -0.002, 10.0, -20.0, 0.4, 0.2, 70.0])  # u v r x y psi delta n
    command, actuator = np.array([0.3, 75.0, 60.0]), np.ones(len(compiled.actuator))
    by_steps = state
    for _ in range(7):
        by_steps, _, features = reference.run(by_steps, command, 0.2, actuator)
    margin = 1e-9 * np.maximum(np.abs(features), 1.0)
    low, high = features - margin, features + margin
    for evaluator in (compiled, reference):
        evaluator.watch(low, high)
        reached, got, inside = evaluator.advance(state, command, 0.2, actuator, 7)
        np.testing.assert_allclose(reached, by_steps, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got, features, rtol=1e-12, atol=1e-12)
        assert inside is True
    for k in range(len(features)):
        raised, lowered = low.copy(), high.copy()
        raised[k] = features[k] + 2 * margin[k]  # the lower bound above the value
        lowered[k] = features[k] - 2 * margin[k]  # the upper bound below it
        for moved_low, moved_high in ((raised, high), (low, lowered)):
            answers = []
            for evaluator in (compiled, reference):
                evaluator.watch(moved_low, moved_high)
                answers.append(evaluator.advance(state, command, 0.2, actuator, 7)[2])
            assert answers == [False, False], (k, answers)
    for evaluator in (compiled, reference):
        evaluator.watch(low, high)
        assert evaluator.advance(np.full(len(state), np.nan), command, 0.2, actuator, 1)[2] \
            is False


def test_a_zigzag_on_the_compiled_fmu_equals_the_onnxruntime_fmu(model_file, tmp_path):
    compiled = build_surrogate_fmu(model_file, tmp_path / "compiled.fmu")
    onnxruntime = build_surrogate_fmu(model_file, tmp_path / "ort.fmu", compiled_step=False)
    with zipfile.ZipFile(compiled) as archive:
        config = json.loads(archive.read("resources/config.json"))
        assert f"resources/{config['compiled_step']['source']}" in archive.namelist()
        card = json.loads(archive.read("resources/model_card.json"))
    with zipfile.ZipFile(onnxruntime) as archive:
        assert "compiled_step" not in json.loads(archive.read("resources/config.json"))
    assert "compiled for linux64" in card["host_requirements"]
    scenario = ZigZag(rudder=20.0, heading=20.0, side="port", approach=Approach(shaft_speed=70))
    runs = []
    for path in (compiled, onnxruntime):
        with ScenarioRunner(path) as runner:
            runs.append(runner.run(scenario).series)
    assert len(runs[0]) == len(runs[1]) > 1000
    for name in ("u", "v", "r", "x", "y", "psi", "in_envelope"):
        scale = max(1.0, float(np.max(np.abs(runs[1][name]))))
        assert np.max(np.abs(runs[0][name] - runs[1][name])) <= ATOL * scale, name
    assert np.ptp(runs[0]["psi"]) > 0.3  # it zig-zagged


def _tamper_digest(name, data):
    if name == "resources/config.json":
        config = json.loads(data)
        config["compiled_step"]["model_sha256"] = hashlib.sha256(b"another model").hexdigest()
        return json.dumps(config).encode()
    return data


def _other_machine(name, data):
    if name == "resources/config.json":
        config = json.loads(data)
        for entry in config["compiled_step"]["libraries"].values():
            entry["machine"] = "sparc64"
        return json.dumps(config).encode()
    return data


@pytest.mark.parametrize("edit, why", [(_tamper_digest, "digest mismatch"),
                                       (_other_machine, "compiled step is for sparc64")])
def test_a_library_that_does_not_fit_falls_back_to_onnxruntime_and_says_why(
        model_file, tmp_path, edit, why):
    compiled = build_surrogate_fmu(model_file, tmp_path / "compiled.fmu")
    damaged = tmp_path / "damaged.fmu"
    rebuilt(compiled, damaged, edit)
    outputs = []
    for path in (compiled, damaged):
        messages = []
        with open_fmu(path, {"initial_surge_speed": 7.0, "start_on_equilibrium": False},
                      messages=messages) as (fmu, refs):
            for k in range(50):
                fmu.setReal([refs["rudder_command"]], [0.2])
                fmu.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
            outputs.append(fmu.getReal([refs[n] for n in ("u", "v", "r", "psi")]))
        notes = [text for _, text in messages if "runs on onnxruntime" in text]
        assert bool(notes) == (path == damaged)
    assert why in notes[0]
    np.testing.assert_allclose(outputs[0], outputs[1], rtol=1e-12, atol=1e-15)


def _tanh_library(folder, function: str):
    """The translation's tanh ``function`` compiled alone with the FMU's flags, as a function
    each(x, y, n) over arrays of n doubles."""
    source = folder / f"{function}.c"
    source.write_text(CLONES + "\n" + TANH + "\n" + SINGLE_TANH
                      + '\n__attribute__((visibility("default"))) '
                      "void each(const double *x, double *y, long n) {\n"
                      f"  {function}(x, y, n);\n}}\n")
    library = folder / f"{function}.so"
    subprocess.run([toolchains.compiler(), *toolchains.COMPILER_FLAGS, "-o", str(library),
                    str(source), "-lm"], check=True)
    return ctypes.CDLL(str(library)).each


def test_the_c_tanh_equals_numpy_to_a_few_ulp(tmp_path):
    each = _tanh_library(tmp_path, "vesselfmu_tanh")
    x = np.concatenate([np.linspace(-30.0, 30.0, 600_001), np.geomspace(1e-300, 40.0, 20_001),
                        -np.geomspace(1e-300, 40.0, 20_001), [0.0, -0.0, np.inf, -np.inf,
                                                              5e-324, -5e-324]])
    y = np.empty_like(x)  # 640,008 values: whole blocks of 64 and a part block
    each(ctypes.c_void_p(x.ctypes.data), ctypes.c_void_p(y.ctypes.data), ctypes.c_long(len(x)))
    expected = np.tanh(x)
    assert np.max(np.abs(y - expected) / np.abs(expected + (expected == 0))) < 5e-15
    assert np.array_equal(np.signbit(y), np.signbit(expected))  # -0.0 stays -0.0
    for size in (1, 3, 65):  # in place (the test's NaN among finite values), short arrays
        values = np.full(size, 0.5)
        values[size // 2] = np.nan
        each(ctypes.c_void_p(values.ctypes.data), ctypes.c_void_p(values.ctypes.data),
             ctypes.c_long(size))
        assert np.isnan(values[size // 2])
        np.testing.assert_allclose(np.delete(values, size // 2), np.tanh(0.5), rtol=5e-15)


def test_the_single_precision_c_tanh_is_within_two_float_roundings_of_numpy(tmp_path):
    each = _tanh_library(tmp_path, "vesselfmu_tanh_single")
    x = np.concatenate([np.linspace(-30.0, 30.0, 600_001), np.geomspace(1e-40, 40.0, 20_001),
                        -np.geomspace(1e-40, 40.0, 20_001), [0.0, -0.0, np.inf, -np.inf]])
    y = np.empty_like(x)
    each(ctypes.c_void_p(x.ctypes.data), ctypes.c_void_p(y.ctypes.data), ctypes.c_long(len(x)))
    expected = np.tanh(x.astype(np.float32).astype(np.float64))  # of the input as a float
    error = np.abs(y - expected) / np.abs(expected + (expected == 0))
    assert np.max(error) < 2 * float(np.finfo(np.float32).eps)
    assert np.max(np.abs(y - np.tanh(x))) > 1e-9  # single precision indeed
    assert np.array_equal(np.signbit(y), np.signbit(expected))  # -0.0 stays -0.0
    values = np.full(65, 0.5)
    values[32] = np.nan
    each(ctypes.c_void_p(values.ctypes.data), ctypes.c_void_p(values.ctypes.data),
         ctypes.c_long(65))
    assert np.isnan(values[32]) and np.allclose(np.delete(values, 32), np.tanh(0.5), rtol=3e-7)
