"""Free-run accuracy of a surrogate against its plant on manoeuvres the surrogate never saw.

Each manoeuvre is flown on the plant FMU (through fmpy, heading-triggered controller); the
surrogate is then fed exactly the plant's command history from the same initial state and runs
free (its own state fed back for the whole run). Errors per channel u, v, r, x, y, psi and speed
(the channels of :data:`vesselfmu.validation.comparison.CHANNELS`) with
:func:`vesselfmu.validation.metrics.error_metrics`. For comparison with figures that are
one-step-ahead predictions, :func:`ahead_errors` scores the surrogate started from every
recorded state for one horizon (the model's sample time) instead.
"""

from __future__ import annotations

import math

import numpy as np

from vesselfmu.plants import ConfigurationError
from vesselfmu.surrogates.datasets import COMMAND_NAMES, STATE_NAMES
from vesselfmu.surrogates.dynamics import free_run, predict_ahead

from .campaign import standard_scenarios
from .comparison import CHANNELS
from .cosim import ScenarioRunner
from .metrics import error_metrics

ZIGZAGS = ("zigzag10_10", "zigzag20_20")


def reference_runs(plant_fmu, params, depth_ratios=(None, 2.0, 1.2), manoeuvres=ZIGZAGS,
                   step: float = 0.1):
    """[(depth ratio, run)] of the manoeuvres flown on the plant FMU, both sides each."""
    pairs = standard_scenarios(params, depth_ratios=depth_ratios, manoeuvres=manoeuvres)
    with ScenarioRunner(plant_fmu, step=step) as runner:
        return [(ratio, runner.run(scenario)) for ratio, scenario in pairs]


def _recorded_states(run) -> np.ndarray:
    """The run's states (N, 8) at its samples."""
    return np.column_stack([run.series[n] for n in STATE_NAMES])


def _held_commands(run) -> np.ndarray:
    """The run's command history (N - 1, 3), row k held over step k."""
    return np.column_stack([run.series[n] for n in COMMAND_NAMES])[:-1]


def start_and_commands(run) -> tuple[np.ndarray, np.ndarray]:
    """The run's start state (8,) and its command history (N - 1, 3), each row held over one
    step: what a replay of the run is fed."""
    return _recorded_states(run)[0], _held_commands(run)


def replay(surrogate, run) -> np.ndarray:
    """The surrogate's free-run trajectory (N, 8) under the run's command history (of an
    ensemble: the mean of its members', each flown on its own state)."""
    start, commands = start_and_commands(run)
    return np.mean([free_run(member, start, commands, run.step, max_step=run.step)
                    for member in surrogate.members], axis=0)


def _errors(reference_states: np.ndarray, reference_speed: np.ndarray,
            predicted_states: np.ndarray) -> dict:
    predicted = {n: predicted_states[:, i] for i, n in enumerate(STATE_NAMES)}
    predicted["speed"] = np.hypot(predicted_states[:, 0], predicted_states[:, 1])
    reference = {n: reference_states[:, i] for i, n in enumerate(STATE_NAMES)}
    reference["speed"] = reference_speed
    return {c: error_metrics(reference[c], predicted[c]) for c in CHANNELS}


def channel_errors(surrogate, run) -> dict:
    """Error metrics per channel of the surrogate replaying ``run`` (free run)."""
    return _errors(_recorded_states(run), run.series["speed"], replay(surrogate, run))


def ahead_errors(surrogate, run, horizon: float) -> dict:
    """Error metrics per channel of the surrogate's predictions ``horizon`` seconds ahead of
    every recorded state of ``run`` (:func:`surrogates.dynamics.predict_ahead`; with the
    model's sample time as horizon, its one-step-ahead error). ``horizon`` must be a whole
    number of the run's steps."""
    count = round(horizon / run.step)
    if count < 1 or not math.isclose(count * run.step, horizon, rel_tol=1e-9):
        raise ConfigurationError(f"horizon {horizon} s must be a whole number (>= 1) of the "
                                 f"run's {run.step} s steps")
    states = _recorded_states(run)
    predicted = predict_ahead(surrogate, states, _held_commands(run), run.step, count)
    return _errors(states[count:], run.series["speed"][count:], predicted)
