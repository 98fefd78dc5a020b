"""Fixed-step integration of a plant, shared by the Python plant and its FMU.

The inputs are held constant over each communication step (zero-order hold); a step longer than
``max_step`` is split into ``ceil(step / max_step)`` equal classical Runge-Kutta 4 sub-steps. The
FMU's ``do_step`` calls :func:`advance`, so an FMU and :func:`simulate` give the same trajectory
for the same inputs and steps.
"""

from __future__ import annotations

import math

import numpy as np

from .base import ConfigurationError

# Relative slack so that a step equal to max_step (up to rounding) is not split in two.
_STEP_SLACK = 1e-9


def rk4_step(derivatives, state: np.ndarray, inputs: np.ndarray, params, h: float) -> np.ndarray:
    """One classical fourth-order Runge-Kutta step of length ``h`` [s] with held inputs."""
    k1 = derivatives(state, inputs, params)
    k2 = derivatives(state + 0.5 * h * k1, inputs, params)
    k3 = derivatives(state + 0.5 * h * k2, inputs, params)
    k4 = derivatives(state + h * k3, inputs, params)
    return state + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def check_step(name: str, step: float) -> None:
    """Raise :class:`ConfigurationError` unless ``step`` is a finite number of seconds > 0."""
    if not (step > 0.0 and math.isfinite(step)):
        raise ConfigurationError(f"{name} must be a finite number > 0 s, got {step}")


def substeps(step: float, max_step: float) -> int:
    """Number of equal RK4 sub-steps for a communication step of ``step`` seconds."""
    check_step("max integration step", max_step)
    check_step("communication step", step)
    return max(1, math.ceil(step / max_step * (1.0 - _STEP_SLACK)))


def advance(plant, params, state: np.ndarray, inputs: np.ndarray, step: float,
            max_step: float) -> np.ndarray:
    """The state after ``step`` seconds with ``inputs`` held, sub-stepped at most ``max_step``."""
    plant.check_inputs(inputs, params)
    count = substeps(step, max_step)
    h = step / count
    for _ in range(count):
        state = rk4_step(plant.derivatives, state, inputs, params, h)
    return state


def simulate(plant, params, initial_state: np.ndarray, inputs: np.ndarray, step: float,
             max_step: float = 0.1) -> np.ndarray:
    """Trajectory for an input history, one row of ``inputs`` per communication step.

    ``inputs`` has shape (N, n_inputs); the result has shape (N + 1, n_states), row 0 being
    ``initial_state`` and row k + 1 the state after input row k was held for ``step`` seconds.
    """
    inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
    if inputs.shape[1] != len(plant.inputs):
        raise ConfigurationError(f"inputs must have {len(plant.inputs)} columns "
                                 f"({', '.join(plant.input_names)}), got {inputs.shape[1]}")
    trajectory = np.empty((inputs.shape[0] + 1, len(plant.states)))
    trajectory[0] = initial_state
    state = np.asarray(initial_state, dtype=float)
    for k, row in enumerate(inputs):
        state = advance(plant, params, state, row, step, max_step)
        trajectory[k + 1] = state
    return trajectory
