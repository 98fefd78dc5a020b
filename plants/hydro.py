"""Hydrodynamic building blocks shared by the plants."""

from __future__ import annotations

import numpy as np

STRIPS = 20


def crossflow_drag(length: float, draft: float, coefficient: float, density: float,
                   sway_velocity: float, yaw_rate: float) -> tuple[float, float]:
    """Sway force [N] and yaw moment [N m] of quadratic cross-flow drag on one slender hull.

    Strip theory over ``STRIPS`` equal strips from -L/2 to L/2 (Fossen 2021, section 6.7):
    dY = -1/2 rho T C_D |v + x r| (v + x r) dx with a constant 2-D drag coefficient.
    """
    dx = length / STRIPS
    x = -0.5 * length + dx * (np.arange(STRIPS) + 0.5)
    local = sway_velocity + x * yaw_rate
    drag = -0.5 * density * draft * coefficient * dx * np.abs(local) * local
    return float(np.sum(drag)), float(np.sum(x * drag))
