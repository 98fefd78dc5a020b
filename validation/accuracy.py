"""Free-run accuracy of a surrogate against its plant on manoeuvres the surrogate never saw.

Each manoeuvre is flown on the plant FMU (through fmpy, heading-triggered controller); the
surrogate is then fed exactly the plant's command history from the same initial state and runs
free (its own state fed back for the whole run). Errors per channel u, v, r, x, y, psi and U
(speed) with :func:`validation.metrics.error_metrics`.
"""

from __future__ import annotations

import numpy as np

from surrogates.datasets import COMMAND_NAMES, STATE_NAMES
from surrogates.dynamics import free_run

from .campaign import standard_scenarios
from .cosim import FmuRunner
from .metrics import error_metrics

CHANNELS = ("u", "v", "r", "x", "y", "psi", "U")
ZIGZAGS = ("zigzag10_10", "zigzag20_20")


def reference_runs(plant_fmu, params, depth_ratios=(None, 2.0, 1.2), manoeuvres=ZIGZAGS,
                   step: float = 0.1):
    """[(depth ratio, run)] of the manoeuvres flown on the plant FMU, both sides each."""
    pairs = standard_scenarios(params, depth_ratios=depth_ratios, manoeuvres=manoeuvres)
    with FmuRunner(plant_fmu, step=step) as runner:
        return [(ratio, runner.run(scenario)) for ratio, scenario in pairs]


def start_and_commands(run) -> tuple[np.ndarray, np.ndarray]:
    """The run's start state (8,) and its command history (N - 1, 3), each row held over one
    step: what a replay of the run is fed."""
    series = run.series
    return (np.array([series[n][0] for n in STATE_NAMES]),
            np.column_stack([series[n] for n in COMMAND_NAMES])[:-1])


def replay(surrogate, run) -> np.ndarray:
    """The surrogate's free-run trajectory (N, 8) under the run's command history."""
    start, commands = start_and_commands(run)
    return free_run(surrogate, start, commands, run.step, max_step=run.step)


def channel_errors(surrogate, run) -> dict:
    """Error metrics per channel of the surrogate replaying ``run``."""
    trajectory = replay(surrogate, run)
    series = run.series
    predicted = {n: trajectory[:, i] for i, n in enumerate(STATE_NAMES)}
    predicted["U"] = np.hypot(trajectory[:, 0], trajectory[:, 1])
    reference = {n: series[n] for n in STATE_NAMES}
    reference["U"] = series["speed"]
    return {c: error_metrics(reference[c], predicted[c]) for c in CHANNELS}
