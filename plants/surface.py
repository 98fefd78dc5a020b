"""The surface-vessel interface shared by the rudder-and-propeller ship plants.

Conventions (all surface-vessel plants): body axes x forward, y starboard, z down; earth axes x
north, y east; heading psi from north, clockwise positive, continuous; positions of the midship
point; positive rudder angle turns the ship to starboard; SI units, shaft speeds in rpm.

States u, v [m/s], r [rad/s], x, y [m], psi [rad], rudder_angle [rad], shaft_speed [rpm];
inputs rudder_command [rad], shaft_speed_command [rpm], water_depth [m]; derived output speed
[m/s]; initial conditions initial_surge_speed (0: the straight-line equilibrium), initial_x,
initial_y, initial_heading.
"""

from __future__ import annotations

import math

import numpy as np

from .base import ConfigurationError, PlantDomainError, Signal

SURFACE_STATES = (
    Signal("u", "m/s", "surge velocity (body x, forward)"),
    Signal("v", "m/s", "sway velocity of the midship point (body y, starboard)"),
    Signal("r", "rad/s", "yaw rate (positive turning to starboard)"),
    Signal("x", "m", "midship position north"),
    Signal("y", "m", "midship position east"),
    Signal("psi", "rad", "heading from north, clockwise positive, continuous (not wrapped)"),
    Signal("rudder_angle", "rad", "actual rudder angle (positive turns to starboard)"),
    Signal("shaft_speed", "rpm", "actual propeller shaft speed"),
)
SURFACE_DERIVED = (Signal("speed", "m/s", "speed over ground sqrt(u^2 + v^2)"),)
SURFACE_INITIAL_CONDITIONS = (
    Signal("initial_surge_speed", "m/s", "initial surge speed; 0 starts on the straight-line "
           "equilibrium for the shaft speed command and water depth", 0.0, 0.0),
    Signal("initial_x", "m", "initial midship position north", 0.0),
    Signal("initial_y", "m", "initial midship position east", 0.0),
    Signal("initial_heading", "rad", "initial heading", 0.0),
)


def surface_inputs(shaft_start: float, shaft_limit: float, minimum_depth: float,
                   deep_water: float) -> tuple[Signal, ...]:
    """The three inputs, with the approach shaft speed [rpm] and depths [m] of one plant."""
    return (
        Signal("rudder_command", "rad", "commanded rudder angle (positive turns to starboard); "
               "saturated at rudder_limit", 0.0),
        Signal("shaft_speed_command", "rpm", f"commanded shaft speed; saturated to "
               f"0..shaft_speed_limit (start: the approach, {shaft_start:.6g} rpm)", shaft_start,
               0.0, shaft_limit),
        Signal("water_depth", "m", f"water depth; must exceed {minimum_depth:g} m", deep_water,
               minimum_depth),
    )


def speed_output(state: np.ndarray, _params) -> dict:
    """Outputs that are functions of the state: total speed over ground [m/s]."""
    return {"speed": math.hypot(float(state[0]), float(state[1]))}


def check_finite_commands(inputs: np.ndarray) -> None:
    """Rudder and shaft commands must be finite (beyond their limits they saturate)."""
    for name, value in (("rudder_command", float(inputs[0])),
                        ("shaft_speed_command", float(inputs[1]))):
        if not math.isfinite(value):
            raise PlantDomainError(f"{name} = {value}: inputs must be finite numbers")


def straight_start(inputs: np.ndarray, shaft_limit: float, conditions,
                   straight_line_speed) -> np.ndarray:
    """Start state: a straight approach, rudder amidships, shaft at its (saturated) command.

    The rudder starts at 0 whatever is commanded, so a rudder order given at time zero moves it
    at the rate limit from there (IMO: time zero is the rudder order). ``conditions``:
    ``initial_surge_speed`` [m/s] (0: ``straight_line_speed(shaft_speed)``), ``initial_x``,
    ``initial_y`` [m], ``initial_heading`` [rad].
    """
    shaft = min(max(float(inputs[1]), 0.0), shaft_limit)
    surge = float(conditions.get("initial_surge_speed", 0.0))
    if not math.isfinite(surge) or surge < 0.0:
        raise ConfigurationError(f"initial_surge_speed must be >= 0 m/s (0: equilibrium), got "
                                 f"{surge}")
    if surge == 0.0:
        if not shaft > 0.0:
            raise ConfigurationError(f"no ahead equilibrium at shaft speed {shaft} rpm; give a "
                                     "shaft speed > 0 rpm or an initial surge speed > 0 m/s")
        surge = straight_line_speed(shaft)
    return np.array([surge, 0.0, 0.0, float(conditions.get("initial_x", 0.0)),
                     float(conditions.get("initial_y", 0.0)),
                     float(conditions.get("initial_heading", 0.0)), 0.0, shaft])


def bisect_root(function, low: float, high: float, failure: str,
                tolerance: float = 1e-12) -> float:
    """The root of ``function``, positive at ``low`` and not at ``high``, by bisection."""
    if not function(low) > 0.0 or function(high) > 0.0:
        raise PlantDomainError(f"{failure} (no sign change between {low:g} and {high:g})")
    while high - low > tolerance * max(1.0, abs(high)):
        middle = 0.5 * (low + high)
        if function(middle) > 0.0:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def straight_running(check_depth, straight_line_speed):
    """``check_inputs`` and ``initial_state`` of a rudder-and-propeller ship, from its depth check
    ``check_depth(depth, params)`` and ``straight_line_speed(shaft_rpm, depth, params)``."""

    def check_inputs(inputs: np.ndarray, params) -> None:
        """Reject non-finite inputs and depths outside the model; commands beyond limits
        saturate."""
        check_finite_commands(inputs)
        check_depth(float(inputs[2]), params)

    def initial_state(inputs: np.ndarray, params, conditions) -> np.ndarray:
        """Straight approach, rudder amidships (see :func:`straight_start`)."""
        check_inputs(inputs, params)
        return straight_start(inputs, params.shaft_speed_limit, conditions,
                              lambda shaft: straight_line_speed(shaft, float(inputs[2]), params))

    return check_inputs, initial_state
