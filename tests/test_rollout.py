"""Trajectory training: free-run rollouts through a differentiable RK4 step (torch) fine-tune a
one-step fit, and what is kept is never worse in validation free run than the one-step fit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vesselfmu.surrogates.datasets import make_dataset, split
from vesselfmu.surrogates.dynamics import _prescribed_free_run
from vesselfmu.surrogates.rollout import TORCH, TrajectoryLoss
from vesselfmu.surrogates.training import train_surrogate
from vesselfmu.surrogates.vehicles import NUMPY

from tests.command import cli
from tests.small_data import VARIED_EPISODES

SMALL = {"hidden": (16, 16), "max_epochs": 8, "monitor_every": 2}


@pytest.fixture(scope="module")
def data():
    return make_dataset("random", samples=3000, seed=5, **VARIED_EPISODES)


@pytest.fixture(scope="module")
def fine_tuned(data):
    return train_surrogate("mlp-lbfgs", data, hyper_parameters={
        **SMALL, "rollout": (4, 12), "rollout_epochs": 2})


def test_the_torch_backend_gives_the_numpy_formulas(fine_tuned):
    """The vehicle's state rate of the trained surrogate on torch equals numpy's (1e-12)."""
    surrogate = fine_tuned.surrogate
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(3, 8, 50), rng.uniform(-0.5, 0.5, 50),
                              rng.uniform(-0.01, 0.01, 50), rng.uniform(0, 1e3, 50),
                              rng.uniform(0, 1e3, 50), rng.uniform(-3, 3, 50),
                              rng.uniform(-0.6, 0.6, 50), rng.uniform(30, 80, 50)])
    commands = np.column_stack([rng.uniform(-0.6, 0.6, 50), rng.uniform(30, 80, 50),
                                rng.uniform(25, 1000, 50)])
    identifier = surrogate.identifier

    def network(values):
        for i, (w, b) in enumerate(zip(identifier.coefs_, identifier.intercepts_)):
            values = values @ torch.from_numpy(w) + torch.from_numpy(b)
            if i + 1 < len(identifier.coefs_):
                values = torch.tanh(values)
        return values

    vehicle, actuator = surrogate.vehicle, surrogate.actuator_vector
    expected = vehicle.state_rate(NUMPY, states, commands, actuator, surrogate.predict)
    got = vehicle.state_rate(TORCH, torch.from_numpy(states), torch.from_numpy(commands),
                             torch.from_numpy(actuator),
                             surrogate.learned_map(TORCH, network)).numpy()
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_the_rollout_loss_is_the_free_run_error_of_its_windows(fine_tuned, data):
    """One window of K samples: the loss equals the squared velocity error, divided by each
    velocity's variance, of the numpy free run the validation scores (one state at a time, the
    recorded actuator states linear between samples)."""
    surrogate = fine_tuned.surrogate
    train = split(data)["train"]
    loss = TrajectoryLoss(surrogate, train, seed=3)
    length = 6
    index, starts = loss._windows(length)[0]
    start = int(starts[0])
    segment = train[index]
    identifier = surrogate.identifier

    def network(values):
        return torch.from_numpy(identifier.predict(values.detach().numpy()))

    loss._starts[length] = [(index, np.array([start]))]
    value = float(loss.loss(network, length))
    window = segment.segment(start, start + length + 1)
    flown = _prescribed_free_run(surrogate.predict, window, surrogate.vehicle)
    velocities = np.concatenate([s.states[:, :3] for s in train])
    error = flown[1:, :3] - window.states[1:, :3]
    expected = np.mean(error ** 2 / velocities.var(axis=0))
    assert expected > 0 and value == pytest.approx(expected, rel=1e-9)


def test_fine_tuning_keeps_the_best_validation_free_run(fine_tuned):
    rollout = fine_tuned.surrogate.summary["rollout"]
    assert rollout["schedule"] == [4, 12]
    assert [h["window"] for h in rollout["history"]] == [4, 4, 12, 12]
    kept = rollout["kept"]
    scores = [h["free_run_error"] for h in rollout["history"] if h["free_run_error"] is not None]
    assert kept["free_run_error"] <= min(scores) + 1e-12
    assert fine_tuned.metrics["validation"]["free_run_nrmse"] == pytest.approx(
        kept["free_run_error"], rel=1e-9)


def test_hybrid_fine_tunes_through_its_structured_part(data):
    result = train_surrogate("hybrid", make_dataset("random", samples=30000), hyper_parameters={
        "hidden": (16,), "max_epochs": 4, "rollout": (4,), "rollout_epochs": 1})
    rollout = result.surrogate.summary["network"]["rollout"]
    assert len(rollout["history"]) == 1 and np.isfinite(rollout["history"][0]["rollout_loss"])


@pytest.mark.parametrize("schedule", ["[1]", "[8,4]", "[4,4]", "[2.5]", '"long"'])
def test_a_bad_rollout_schedule_is_refused(tmp_path, schedule):
    done = cli("train", "--identifier", "mlp-lbfgs", "--recipe", "random", "--samples", "3000",
               "--set", f"rollout={schedule}", "-o", tmp_path / "m.onnx", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "rollout must be a list of increasing window lengths >= 2" in done.stderr
    assert list(tmp_path.iterdir()) == []
