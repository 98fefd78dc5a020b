"""A scipy reference integration of a plant, to check the fixed-step RK4 used everywhere else.

Not part of the FMU runtime (it needs scipy). Inputs are held over each communication step as in
:func:`plants.integrators.simulate`; each interval is integrated by an adaptive high-order method
(DOP853) started afresh, so the input jumps fall on interval ends.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def simulate_reference(plant, params, initial_state, inputs, step: float, rtol: float = 1e-11,
                       atol: float = 1e-11) -> np.ndarray:
    """Trajectory of shape (N + 1, n_states) for ``inputs`` of shape (N, n_inputs)."""
    inputs = np.atleast_2d(np.asarray(inputs, dtype=float))
    trajectory = np.empty((inputs.shape[0] + 1, len(plant.states)))
    trajectory[0] = state = np.asarray(initial_state, dtype=float)
    for k, row in enumerate(inputs):
        solution = solve_ivp(lambda _t, s: plant.derivatives(s, row, params), (0.0, step), state,
                             method="DOP853", rtol=rtol, atol=atol)
        if not solution.success:
            raise RuntimeError(f"reference integration failed at step {k}: {solution.message}")
        trajectory[k + 1] = state = solution.y[:, -1]
    return trajectory
