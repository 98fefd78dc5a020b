"""Surrogates of the craft steered by thrust (USV, AUV): recipes, ONNX parity, FMUs (pythonfmu
and native), the known physics they integrate exactly, and their fidelity to the plant FMUs."""

from __future__ import annotations

import json
import math

import numpy as np
import onnxruntime as ort
import pytest

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.plants import ConfigurationError, get_plant
from vesselfmu.plants.integrators import rk4_step
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.dynamics import free_run, training_arrays
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation.comparison import CHANNELS, channels_of, compare
from vesselfmu.validation.thrust_scenarios import thrust_campaign

from .command import cli
from .fmu_driver import open_fmu, read

SAMPLES = 8000  # 800 s at 0.1 s
HYPER = {"hidden": (32, 32), "max_epochs": 40}


@pytest.fixture(scope="module")
def vehicles(tmp_path_factory):
    """Per craft: the training result, its ONNX file, python and native surrogate FMUs and the
    plant FMU."""
    folder = tmp_path_factory.mktemp("vehicles")
    built = {}
    for plant in ("usv", "auv"):
        trained = train_surrogate("mlp-lbfgs", make_dataset("random", plant=plant,
                                                            samples=SAMPLES, seed=2),
                                  plant=plant, hyper_parameters=HYPER)
        model = folder / f"{plant}.onnx"
        save(trained, model)
        built[plant] = {"trained": trained, "model": model,
                        "python": build_surrogate_fmu(model, folder / f"{plant}_py.fmu"),
                        "native": build_surrogate_fmu(model, folder / f"{plant}_c.fmu",
                                                      native=True),
                        "plant": build_plant_fmu(plant, folder / f"{plant}.fmu")}
    return built


def test_recipes_excite_the_whole_range_and_the_auv_pitch_is_trimmed():
    usv = make_dataset("random", plant="usv", samples=6000, seed=1)
    limits = get_plant("usv").default_parameters
    assert usv.recipe["name"] == "usv-random" and usv.sample_time == 0.1
    assert usv.commands[:, :2].max() > 0.9 * limits.thruster_speed_limit
    assert usv.commands[:, :2].min() < -0.9 * limits.thruster_astern_limit
    assert np.mean(usv.commands[:, 0] == usv.commands[:, 1]) > 0.2  # common levels
    assert usv.water_depth is None and usv.states.shape == (6000, 8)
    auv = make_dataset("random", plant="auv", samples=3000, seed=1)
    theta = auv.states[:, auv.state_names.index("theta")]
    levels = make_dataset("random", plant="auv", samples=3000, seed=1).commands
    np.testing.assert_array_equal(levels, auv.commands)  # deterministic
    assert np.max(np.abs(theta)) < math.radians(60)  # trimmed: no loop
    with pytest.raises(ConfigurationError, match="allowed for usv: usv-random"):
        make_dataset("seed000", plant="usv")
    with pytest.raises(ConfigurationError, match="not 'tanker'"):
        make_dataset("auv-random")


def test_the_auv_recipe_runs_identically_on_the_plant_fmu(vehicles):
    on_fmu = make_dataset("random", plant="auv", samples=300, fmu=vehicles["auv"]["plant"])
    on_python = make_dataset("random", plant="auv", samples=300)
    np.testing.assert_allclose(on_fmu.states, on_python.states, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(on_fmu.commands, on_python.commands, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("plant", ["usv", "auv"])
def test_onnx_step_graph_equals_predict_and_the_python_rk4_step(vehicles, plant):
    trained = vehicles[plant]["trained"]
    surrogate = trained.surrogate
    session = ort.InferenceSession(trained.onnx, providers=["CPUExecutionProvider"])
    segment = trained.parts["test"][0]
    commands = segment.commands.copy()
    if plant == "usv":  # a current the recipe may not have had here
        commands[:, 2:4] = (0.25, 1.1)
    n = len(segment)
    next_state, derivative, next_features = session.run(None, {
        "state": segment.states, "command": commands, "dt": np.full((n, 1), 0.3),
        "actuator": np.tile(surrogate.actuator_vector, (n, 1))})
    learned = len(surrogate.vehicle.learned)
    if plant == "auv":
        predicted = surrogate.predict(surrogate.features_of(segment))
        _, targets = training_arrays([segment], surrogate.vehicle)
        assert np.max(np.abs(derivative[:, :learned] - predicted) / np.std(targets, axis=0)) \
            < 1e-5
    stepped = np.array([rk4_step(surrogate.as_plant().derivatives, s, c, surrogate.actuators, 0.3)
                        for s, c in zip(segment.states, commands)])
    scale = np.max(np.abs(stepped), axis=0) + 1e-12
    assert np.max(np.abs(next_state - stepped) / scale) < 1e-9
    assert next_features.shape == (n, len(surrogate.vehicle.feature_names))


def _fly(path, plant, commands, step=0.1, start=None):
    names = get_plant(plant).state_names + ("speed", "in_envelope")
    inputs = get_plant(plant).input_names
    rows = []
    with open_fmu(path, start or dict(zip(inputs, commands[0]))) as (fmu, refs):
        names = [n for n in names if n in refs]  # a plant FMU has no in_envelope
        rows.append(list(read(fmu, refs, names).values()))
        for k, command in enumerate(commands):
            fmu.setReal([refs[n] for n in inputs], list(command))
            fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
            rows.append(list(read(fmu, refs, names).values()))
    return np.array(rows)


@pytest.mark.parametrize("plant", ["usv", "auv"])
def test_python_and_native_fmus_equal_the_numpy_free_run(vehicles, plant):
    trained = vehicles[plant]["trained"]
    commands = trained.parts["test"][0].commands[:400]
    python = _fly(vehicles[plant]["python"], plant, commands)
    native = _fly(vehicles[plant]["native"], plant, commands)
    scale = np.max(np.abs(python), axis=0) + 1e-9
    assert np.max(np.abs(python - native) / scale) < 1e-12
    states = len(get_plant(plant).states)
    reference = free_run(trained.surrogate, python[0, :states], commands, 0.1)
    assert np.max(np.abs(python[:, :states] - reference) / scale[:states]) < 1e-9
    # The start: actuators at their saturated commands, the surrogate's own steady speed, near
    # the plant's own; in_envelope says 0 while the surge speed is above the fastest the
    # training data reached (the recipe's levels seldom last long enough to reach steady speed).
    craft = get_plant(plant)
    steady = craft.initial_state(commands[0], craft.default_parameters, {})[0]
    assert python[0, 0] == pytest.approx(steady, rel=0.05)
    low, high = trained.surrogate.envelope_[trained.surrogate.vehicle.feature_names[0]]
    above = python[:, 0] > high + 0.02 * (high - low)  # the FMU's slack on the envelope
    assert np.all(python[above, -1] == 0.0) and np.any(python[:, -1] == 1.0)


@pytest.mark.parametrize("kind", ["python", "native"])
def test_the_usv_surrogate_is_port_starboard_symmetric_like_its_plant(vehicles, kind):
    """Equal thrusters run exactly straight; one thruster's run mirrors the other's (x, u the
    same, y, v, r, psi of opposite sign), as for the symmetric plant."""
    start = {"initial_surge_speed": 0.0}
    equal = np.tile([800.0, 800.0, 0.0, 0.0], (300, 1))
    straight = _fly(vehicles["usv"][kind], "usv", equal, start=start)
    assert straight[-1, 0] > 1.5  # under way
    assert np.all(straight[:, [1, 2, 4, 5]] == 0.0)  # v, r, y, psi
    port_only = np.tile([800.0, 0.0, 0.0, 0.0], (300, 1))
    turns = [_fly(path, "usv", commands, start=start)
             for path in (vehicles["usv"][kind], vehicles["usv"]["plant"])
             for commands in (port_only, port_only[:, [1, 0, 2, 3]])]
    for port, starboard in (turns[:2], turns[2:]):
        assert abs(port[-1, 5]) > 1.0  # a turn of more than a radian
        np.testing.assert_allclose(starboard[:, [0, 3]], port[:, [0, 3]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(starboard[:, [1, 2, 4, 5]], -port[:, [1, 2, 4, 5]], rtol=0,
                                   atol=1e-12)


@pytest.mark.parametrize("kind", ["python", "native"])
def test_a_current_carries_the_usv_surrogate_exactly_as_it_does_the_plant(vehicles, kind):
    """Fossen's irrotational constant current: the motion relative to the water does not depend
    on it, so the track in a current is the track in still water plus the current's drift.
    The surrogate integrates this exactly (it learns the dynamics through the water)."""
    speed, direction = 0.3, 0.0  # flowing north, along the initial heading
    differential = np.column_stack([np.full(600, 700.0), np.full(600, 300.0)])
    still = np.column_stack([differential, np.zeros((600, 2))])
    carried = np.column_stack([differential, np.tile([speed, direction], (600, 1))])
    start = {"port_thruster_command": 700.0, "starboard_thruster_command": 300.0}
    for path in (vehicles["usv"][kind], vehicles["usv"]["plant"]):
        # The same start through the water: 1 m/s ahead of the water in both runs.
        without = _fly(path, "usv", still, start={**start, "start_on_equilibrium": False,
                                                 "initial_surge_speed": 1.0})
        within = _fly(path, "usv", carried, start={**start, "start_on_equilibrium": False,
                                                   "initial_surge_speed": 1.0 + speed,
                                                   "current_speed": speed})
        time = np.arange(len(without)) * 0.1
        assert np.ptp(without[:, 5]) > math.pi  # a turn: the current sweeps round the body axes
        np.testing.assert_allclose(within[:, 3] - without[:, 3],
                                   speed * math.cos(direction) * time, atol=1e-6)
        np.testing.assert_allclose(within[:, 4] - without[:, 4],
                                   speed * math.sin(direction) * time, atol=1e-6)
        np.testing.assert_allclose(within[:, 5], without[:, 5], atol=1e-7)  # same heading


@pytest.mark.parametrize("kind", ["python", "native"])
def test_a_negative_current_speed_is_refused_with_its_reason(vehicles, kind):
    messages = []
    with open_fmu(vehicles["usv"][kind], messages=messages) as (fmu, refs):
        fmu.setReal([refs["current_speed"]], [-0.5])
        with pytest.raises(Exception):
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert any("current_speed = -0.5 must be at least 0" in text for _, text in messages), messages


AUV_CHANNELS = ("u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi", "speed")


@pytest.mark.parametrize("plant, channels", [("usv", CHANNELS), ("auv", AUV_CHANNELS)])
def test_surrogate_fmus_fly_the_campaign_like_the_plant(vehicles, plant, channels):
    """Closed loop and replay on the craft's campaign (never in training): turning indices and
    pitch overshoots within a few percent of the plant's; no divergence; inside the envelope."""
    length = get_plant(plant).default_parameters.length
    vehicle = get_plant(plant)
    comparisons = compare(vehicles[plant]["plant"], vehicles[plant]["python"],
                          thrust_campaign(vehicle), length, channels=channels_of(vehicle),
                          progress=lambda _text: None)
    for c in comparisons:
        assert c["failures"] == {"closed_loop": None, "replay": None}, c["scenario"]
        assert set(c["series_errors"]) == set(channels)
        assert c["fraction_in_envelope"] > 0.95, c["scenario"]
        for name in ("tactical_diameter_per_length", "first_overshoot", "second_overshoot"):
            if name in c["index_errors"]:
                assert abs(c["index_errors"][name]["relative_error_percent"]) < 10.0, \
                    (c["scenario"], name, c["index_errors"][name])
        assert c["series_errors"]["speed"]["max_relative_error"] < 5.0, c["scenario"]


@pytest.mark.parametrize("plant, gate, foreign", [("usv", "v", "w"), ("auv", "w", "rudder")])
def test_validate_gates_the_craft_steered_by_thrust_on_its_campaign(vehicles, tmp_path, plant,
                                                                    gate, foreign):
    """`vesselfmu validate` takes the USV and AUV: their campaign, their channels as gates."""
    pair = (vehicles[plant]["plant"], vehicles[plant]["native"])
    refused = cli("validate", *pair, "--max-error", f"{foreign}=5", cwd=tmp_path)
    assert refused.returncode == 2 and f"unknown channel '{foreign}'" in refused.stderr
    refused = cli("validate", *pair, "--manoeuvre", "turn35", cwd=tmp_path)
    assert refused.returncode == 2 and "steered by thrust" in refused.stderr
    done = cli("validate", *pair, "--max-error", f"{gate}=1e6", "--max-error", "speed=1e-9",
               "-o", "report", cwd=tmp_path)
    assert done.returncode == 1, done.stderr  # the speed gate cannot pass, the other can
    document = json.loads((tmp_path / "report" / "report.json").read_text())
    assert document["plant"] == plant
    assert [c["scenario"] for c in document["comparisons"]] == [
        s.name for _, s in thrust_campaign(get_plant(plant))]
    assert all(set(c["series_errors"]) == set(channels_of(get_plant(plant)))
               for c in document["comparisons"])
    gates = {g["channel"]: g["passed"] for g in document["gates"]}
    assert gates == {gate: True, "speed": False}
