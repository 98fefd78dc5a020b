"""Identifiers: estimator shape, ONNX parity, determinism, errors, and that they learn."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from vesselfmu.plants import ConfigurationError
from vesselfmu.plants.integrators import rk4_step
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.dynamics import free_run, predict_ahead, training_arrays
from vesselfmu.surrogates.identifiers import IDENTIFIERS, make_identifier
from vesselfmu.surrogates.identifiers.mlp import build_network
from vesselfmu.surrogates.training import train_surrogate
from tests.small_data import VARIED_EPISODES

QUICK = {"mdrbfn": {}, "mlp-lm": {"max_epochs": 40}, "mlp-rprop": {"max_epochs": 60},
         "mlp-momentum": {"max_epochs": 60}, "mlp-bp": {"max_epochs": 60},
         "mlp-lbfgs": {"hidden": (16, 16), "max_epochs": 6},
         "mlp-relu": {"hidden": (128,), "max_epochs": 6}, "linear": {}, "abkowitz": {},
         "hybrid": {"hidden": (16, 16), "max_epochs": 6}}
METADATA_KEYS = {"vesselfmu.inputs", "vesselfmu.outputs", "vesselfmu.units",
                 "vesselfmu.sample_time", "vesselfmu.envelope", "vesselfmu.identifier",
                 "vesselfmu.recipe", "vesselfmu.dataset_sha256", "vesselfmu.metrics"}


@pytest.fixture(scope="module")
def data():
    return make_dataset("random", samples=4000, seed=3, **VARIED_EPISODES)


# The structured identifiers' cubic terms need the recipe's whole envelope (a model that
# diverges in its validation or test free run is refused).
STRUCTURED = ("abkowitz", "hybrid")


@pytest.fixture(scope="module")
def trained(data):
    whole = make_dataset("random", samples=30000, seed=3)
    return {name: train_surrogate(name, whole if name in STRUCTURED else data,
                                  hyper_parameters=hp) for name, hp in QUICK.items()}


def test_every_identifier_is_registered_and_quick_settings_cover_them():
    assert set(QUICK) == set(IDENTIFIERS)


@pytest.mark.parametrize("name", sorted(QUICK))
def test_onnx_step_graph_equals_predict_and_the_python_rk4_step(trained, name):
    result = trained[name]
    model = onnx.load_from_string(result.onnx)
    onnx.checker.check_model(model, full_check=True)
    assert model.opset_import[0].version >= 17
    meta = {p.key: json.loads(p.value) for p in model.metadata_props}  # the file format
    assert METADATA_KEYS <= set(meta)
    assert meta["vesselfmu.identifier"]["name"] == name
    assert meta["vesselfmu.dataset_sha256"] == result.dataset.sha256()
    assert meta["vesselfmu.envelope"]["u"][0] < meta["vesselfmu.envelope"]["u"][1]
    session = ort.InferenceSession(result.onnx, providers=["CPUExecutionProvider"])
    surrogate = result.surrogate
    plant = surrogate.as_plant()
    for segment in result.parts["test"]:
        n = len(segment)
        inputs = {"state": segment.states, "command": segment.commands,
                  "dt": np.full((n, 1), 0.25),
                  "actuator": np.tile(surrogate.actuator_vector, (n, 1))}
        next_state, derivative, next_features = session.run(None, inputs)
        stepped_segment = dataclasses.replace(segment, states=next_state)
        np.testing.assert_allclose(next_features, surrogate.features_of(stepped_segment),
                                   rtol=1e-12)
        predicted = surrogate.predict(surrogate.features_of(segment))
        _, targets = training_arrays([segment], surrogate.vehicle)
        scale = np.std(targets, axis=0)
        assert np.max(np.abs(derivative[:, :3] - predicted) / scale) < 1e-5
        stepped = np.array([rk4_step(plant.derivatives, s, c, surrogate.actuators, 0.25)
                            for s, c in zip(segment.states, segment.commands)])
        channel_scale = np.max(np.abs(stepped), axis=0) + 1e-12
        assert np.max(np.abs(next_state - stepped) / channel_scale) < 1e-9
    one = session.run(None, {k: v[:1] for k, v in inputs.items()})[0]  # dynamic batch
    np.testing.assert_allclose(one, next_state[:1], rtol=1e-12)


@pytest.mark.parametrize("name", ["mlp-lm", "mlp-lbfgs", "mlp-relu"])
def test_same_random_state_gives_identical_results(data, trained, name):
    again = train_surrogate(name, data, hyper_parameters=QUICK[name])
    x = again.surrogate.features_of(data.segment(0, 50))
    np.testing.assert_array_equal(again.surrogate.predict(x), trained[name].surrogate.predict(x))
    assert again.onnx == trained[name].onnx


def test_mdrbfn_trained_twice_on_the_same_data_is_identical():
    """mdrbfn (numpy, growing and pruning): two trainings on the same data, the same bytes."""
    data = make_dataset("prbs", samples=1200, seed=2)
    first, second = (train_surrogate("mdrbfn", data) for _ in range(2))
    assert first.surrogate.identifier.summary_["units"] >= 3
    assert first.onnx == second.onnx


def test_training_does_not_depend_on_the_callers_torch_thread_count(data, trained):
    """Torch identifiers train on one thread (on 2 threads the weights used to differ in their
    last digits from a one-thread fit), and the caller's thread count is restored."""
    previous = torch.get_num_threads()
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            again = train_surrogate("mlp-lbfgs", data, hyper_parameters=QUICK["mlp-lbfgs"])
            assert torch.get_num_threads() == threads
            assert again.onnx == trained["mlp-lbfgs"].onnx
    finally:
        torch.set_num_threads(previous)


def test_nonlinear_identifiers_predict_better_than_the_linear_baseline(trained):
    def one_step(name):
        return np.mean(trained[name].metrics["test"]["one_step_nmse"])

    for name in ("mdrbfn", "mlp-lm"):
        assert one_step(name) < 0.5 * one_step("linear"), name
    _, v_nmse, r_nmse = trained["mlp-lm"].metrics["test"]["one_step_nmse"]
    # 4000 samples (about seven episodes), LM stopped by patience near epoch 19: measured
    # v 0.15 / r 0.11 with depth ramps linear in h, v 0.07 / r 0.26 with ramps linear in z
    assert v_nmse < 0.3 and r_nmse < 0.3


def test_mdrbfn_grows_and_prunes(trained):
    summary = trained["mdrbfn"].surrogate.identifier.summary_
    assert 3 <= summary["units"] <= 100
    assert summary["peak_units"] >= summary["units"]
    assert trained["mdrbfn"].surrogate.identifier.centers_.shape == (summary["units"], 6)


@pytest.fixture(scope="module")
def seed000_mdrbfn():
    return train_surrogate("mdrbfn", make_dataset("seed000"))


def test_mdrbfn_on_seed000_reproduces_its_own_held_out_data(seed000_mdrbfn):
    assert seed000_mdrbfn.metrics["test"]["free_run_nrmse"] < 0.05
    assert seed000_mdrbfn.surrogate.identifier.summary_["units"] < 60


def test_bad_names_hyper_parameters_and_data_are_refused():
    with pytest.raises(ConfigurationError, match="unknown identifier 'svm'; allowed: mdrbfn"):
        make_identifier("svm")
    with pytest.raises(ConfigurationError, match="unknown hyper-parameter.*allowed: hidden"):
        make_identifier("mlp-lm", hiden=(3,))
    with pytest.raises(ConfigurationError, match="beta must lie in"):
        make_identifier("mdrbfn", beta=1.5).fit(np.zeros((5, 6)), np.zeros((5, 3)))
    with pytest.raises(ConfigurationError, match="hidden must be"):
        make_identifier("mlp-rprop", hidden=(0,)).fit(np.zeros((5, 6)), np.zeros((5, 3)))
    with pytest.raises(ConfigurationError, match="initialisation must be one of pytorch, "
                                                 "nguyen-widrow, got 'xavier'"):
        make_identifier("mlp-lm", initialisation="xavier").fit(np.zeros((5, 6)), np.zeros((5, 3)))
    estimator = make_identifier("linear")
    with pytest.raises(ConfigurationError, match="empty"):
        estimator.fit(np.zeros((0, 6)), np.zeros((0, 3)))
    with pytest.raises(ConfigurationError, match="as many rows"):
        estimator.fit(np.zeros((5, 6)), np.zeros((4, 3)))
    with pytest.raises(ConfigurationError, match="NaN"):
        estimator.fit(np.full((5, 6), np.nan), np.zeros((5, 3)))
    estimator.fit(np.random.default_rng(0).normal(size=(20, 6)), np.zeros((20, 3)))
    with pytest.raises(ConfigurationError, match="must have 6 columns"):
        estimator.predict(np.zeros((3, 4)))


def test_nguyen_widrow_start_tiles_the_training_inputs_with_the_units_active_regions():
    """Nguyen-Widrow (MATLAB initnw): in inputs mapped onto [-1, 1] every hidden unit's weight
    vector has length 4 x 0.7 S^(1/R) (logsig's active region [-4, 4]) and the units' net
    inputs at the box centre are spread evenly over +-that length; deeper layers see [0, 1]."""
    rng = np.random.default_rng(5)
    low, high = np.array([0.0, -3.0, 100.0]), np.array([10.0, -1.0, 101.0])
    inputs = low + (high - low) * rng.random((500, 3))
    network = build_network(3, (10, 8), 2, "sigmoid", 7, "nguyen-widrow", inputs)
    first, second, _ = [m for m in network if isinstance(m, torch.nn.Linear)]
    spans = ((first, inputs.min(axis=0), inputs.max(axis=0)), (second, np.zeros(10), np.ones(10)))
    for linear, lo, hi in spans:
        weight, bias = linear.weight.detach().numpy(), linear.bias.detach().numpy()
        units, fan_in = weight.shape
        length = 4 * 0.7 * units ** (1 / fan_in)
        normalised = weight * (hi - lo) / 2  # the weights seen by inputs on [-1, 1]
        np.testing.assert_allclose(np.linalg.norm(normalised, axis=1), length, rtol=1e-12)
        centre_net_input = weight @ ((lo + hi) / 2) + bias
        np.testing.assert_allclose(np.sort(np.abs(centre_net_input)),
                                   np.sort(np.abs(np.linspace(-length, length, units))),
                                   atol=1e-9)
    default = build_network(3, (10, 8), 2, "sigmoid", 7)[0].weight.detach().numpy()
    assert np.all(np.abs(default) <= 1 / math.sqrt(3))  # torch.nn.Linear's uniform start


@pytest.mark.slow
def test_mdrbfn_linear_tail_keeps_the_seed000_network_bounded_on_a_zigzag(tanker_fmu,
                                                                        seed000_mdrbfn):
    """A 20/20 zig-zag leaves seed000's envelope (v, r about 2.5 times larger): a pure RBF
    network falls back to its bias there and the free run diverges; the linear tail keeps it
    bounded (same data, same thresholds)."""
    from vesselfmu.plants import get_plant
    from vesselfmu.validation.accuracy import ahead_errors, channel_errors, reference_runs

    runs = reference_runs(tanker_fmu, get_plant("tanker").default_parameters,
                          depth_ratios=(None,), manoeuvres=("zigzag20_20",), step=1.0)
    tail = seed000_mdrbfn.surrogate
    pure = train_surrogate("mdrbfn", seed000_mdrbfn.dataset,
                           hyper_parameters={"linear_tail": False}).surrogate
    assert np.allclose(pure.identifier.linear_, 0.0) and not np.allclose(tail.identifier.linear_, 0)
    for _, run in runs:
        assert math.isfinite(channel_errors(tail, run)["psi"]["max_relative_error"])
        # one sample time ahead of every recorded state (seed 000's kind of figure) it is close
        ahead = ahead_errors(tail, run, horizon=1.0)
        assert max(ahead[c]["max_relative_error"] for c in ("x", "y", "psi", "speed")) < 1.0
        assert ahead["u"]["max_relative_error"] < 6.0 and ahead["v"]["max_relative_error"] < 8.0
    with pytest.raises(ConfigurationError, match="whole number"):
        ahead_errors(tail, runs[0][1], horizon=1.5)
    assert any(not math.isfinite(channel_errors(pure, run)["psi"]["max_relative_error"])
               for _, run in runs)


def test_prediction_ahead_is_a_free_run_from_every_recorded_state(trained):
    """predict_ahead (batched, one-step-ahead error) equals free_run started from each recorded
    state under the commands that follow it; its error grows with the horizon."""
    surrogate = trained["mlp-lm"].surrogate
    segment = trained["mlp-lm"].parts["test"][0]
    states, commands, step = segment.states, segment.commands[:-1], segment.sample_time
    ahead = predict_ahead(surrogate, states, commands, step, 3)
    assert ahead.shape == (len(states) - 3, states.shape[1])
    for k in (0, 11, len(states) - 4):
        alone = free_run(surrogate, states[k], commands[k:k + 3], step, max_step=step)
        assert np.allclose(ahead[k], alone[-1], rtol=1e-12, atol=1e-12)
    one = predict_ahead(surrogate, states, commands, step, 1)
    heading_error = [np.mean(np.abs(p[:, 5] - states[n:, 5])) for n, p in ((1, one), (3, ahead))]
    assert 0.0 < heading_error[0] < heading_error[1]
    with pytest.raises(ConfigurationError, match="count must be an integer"):
        predict_ahead(surrogate, states, commands, step, 0)
    with pytest.raises(ConfigurationError, match="one row less"):
        predict_ahead(surrogate, states, segment.commands, step, 1)


def test_segments_flown_side_by_side_equal_each_flown_alone(trained):
    """The validation free run flies segments of unequal length in one batch: each segment's
    run equals its run alone, and a segment the model cannot fly (a state that overflows)
    is NaN from its first non-finite step on without touching the others."""
    from vesselfmu.surrogates.dynamics import _prescribed_free_run, _prescribed_free_runs
    result = trained["abkowitz"]
    surrogate = result.surrogate
    segments = list(result.parts["validation"]) + list(result.parts["test"])
    shortened = segments[0].segment(0, 137)
    blown_up = segments[1].states.copy()
    blown_up[0, 0] = 1e300  # a surge speed whose square overflows
    wild = dataclasses.replace(segments[1], states=blown_up)
    flown = segments + [shortened, wild]
    predict = surrogate.members[0].predict
    together = _prescribed_free_runs(predict, flown, surrogate.vehicle)
    for segment, run in zip(flown[:-1], together[:-1]):
        alone = _prescribed_free_run(predict, segment, surrogate.vehicle)
        assert run.shape == alone.shape and np.all(np.isfinite(run))
        assert np.allclose(run, alone, rtol=1e-9, atol=1e-9)
    wild_alone = _prescribed_free_run(predict, wild, surrogate.vehicle)
    assert np.array_equal(np.isnan(together[-1]), np.isnan(wild_alone))
    assert np.isnan(together[-1][-1]).all()
