"""The plant abstraction shared by every reference vessel model.

Conventions (all surface-vessel plants, stated once here):

* Body axes: x forward, y starboard, z down. Earth axes: x north, y east, heading ``psi`` from
  north, clockwise positive. Positions are those of the **midship point**.
* SI units at every interface (m, m/s, rad, rad/s, N, N m, s). Shaft speeds are in rpm and are
  named so. Degrees appear only in user-facing scenario parameters and reports.
* Rudder sign, project wide: **a positive rudder angle turns the vessel to starboard** (heading
  increases). A plant whose source uses the opposite sign converts once, inside its physics.
* ``psi`` is continuous (never wrapped), so a co-simulation master never sees a jump.

A plant is plain data (:class:`Plant`) around pure functions: ``derivatives(state, inputs,
params)`` gives the state rate, ``hydrodynamic_forces(...)`` the hull, rudder and propeller forces
for prescribed kinematics (captive / PMM tests), and ``initial_state(...)`` the state a run starts
from. Only numpy and the standard library are used, because this package is copied into every
plant FMU and must run on a host where vesselfmu is not installed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np


class ConfigurationError(ValueError):
    """An impossible or unknown setting given by a user (name, parameter, input, path)."""


class PlantDomainError(ValueError):
    """A state or input outside the region where a plant's equations are valid."""


# The FMI 2.0 types a plant interface uses: a number in a unit, or a switch.
REAL = "Real"
BOOLEAN = "Boolean"


@dataclass(frozen=True)
class Signal:
    """One named scalar at a plant interface.

    ``minimum``/``maximum`` are the physical range (None: unbounded); ``start`` is the value a
    simulation uses when the caller gives none. ``value_type`` is :data:`REAL` (a number in
    ``unit``) or :data:`BOOLEAN` (a switch: ``start`` True or False, no unit); an FMU declares
    the variable with that type.
    """

    name: str
    unit: str
    description: str
    start: float | bool = 0.0
    minimum: float | None = None
    maximum: float | None = None
    value_type: str = REAL


def floats(values) -> list[float]:
    """``values`` (an array or a sequence) as Python floats, to unpack into the scalar
    arithmetic of a plant's equations (cheaper per element than numpy scalars, same values)."""
    return np.asarray(values, dtype=float).tolist()


def switch(name: str, description: str, start: bool) -> Signal:
    """A Boolean signal (an on/off setting) with its default ``start``."""
    return Signal(name, "", description, bool(start), value_type=BOOLEAN)


def parameter(default: float, unit: str, description: str, *, exposed: bool = False):
    """A plant parameter field: its default, unit and meaning.

    ``exposed`` marks the parameters an FMU offers as tunable-before-initialisation variables
    (actuator limits and the like); the hydrodynamic coefficients stay fixed inside the model.
    """
    return field(default=default, metadata={"unit": unit, "description": description,
                                            "exposed": exposed})


def require_positive(params, names, plant: str) -> None:
    """Raise :class:`ConfigurationError` unless every field in ``names`` is finite and > 0."""
    for name in names:
        value = getattr(params, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigurationError(f"{plant} parameter {name} must be a finite number > 0, "
                                     f"got {value}")


def exposed_parameters(params) -> list[dataclasses.Field]:
    """The fields of a parameter dataclass that an FMU exposes, in declaration order."""
    return [f for f in dataclasses.fields(params) if f.metadata.get("exposed")]


def parameter_table(params) -> list[dict]:
    """Every parameter with value, unit and description: for model cards and reports."""
    return [{"name": f.name, "value": getattr(params, f.name), "unit": f.metadata.get("unit", ""),
             "description": f.metadata.get("description", "")}
            for f in dataclasses.fields(params)]


def replace_parameters(params, changes: Mapping[str, float]):
    """A copy of ``params`` with ``changes`` applied; unknown names are refused, naming the
    allowed ones."""
    allowed = {f.name for f in dataclasses.fields(params)}
    unknown = sorted(set(changes) - allowed)
    if unknown:
        raise ConfigurationError(
            f"unknown parameter(s) {', '.join(unknown)} for {type(params).__name__}; "
            f"allowed: {', '.join(sorted(allowed))}")
    updated = dataclasses.replace(params, **{k: float(v) for k, v in changes.items()})
    validate = getattr(updated, "validate", None)
    if validate is not None:
        validate()
    return updated


# The kinds of vehicle: how a craft is steered decides its surrogate layout, its recipes, its
# campaign and its report (each module downstream maps the kind to its own piece).
SHIP = "ship"                      # rudder and shaft speed, in water of finite depth
TWIN_THRUSTER = "twin-thruster"    # two fixed thrusters, differential thrust, current
VECTORED_THRUST = "vectored-thrust"  # one thrust vector at the stern, 6 DOF
KINDS = (SHIP, TWIN_THRUSTER, VECTORED_THRUST)


@dataclass(frozen=True)
class Plant:
    """A reference vessel model: its interface as data and its physics as pure functions.

    ``kind`` is one of :data:`KINDS`. ``derivatives(state, inputs, params) -> state_rate``
    (numpy arrays in the order of ``states`` and ``inputs``); ``initial_state(inputs, params,
    initial_conditions) -> state``; ``derived_outputs(state, params) -> dict`` for outputs that
    are functions of the state; ``hydrodynamic_forces(kinematics, rudder_angle, shaft_speed,
    water_depth, params)`` -> (X, Y, N) in N, N, N m; ``check_inputs(inputs, params)`` raises
    :class:`PlantDomainError` for inputs the model cannot take. ``yaw_sway_coefficients``: the
    parameters that make up the linear yaw-moment coefficient in sway speed at any depth (all
    changed by one fraction, it changes by that fraction): the yardstick of a surrogate's
    equivalent coefficient error (:mod:`vesselfmu.validation.sensitivity`); empty for a craft
    steered by thrust.
    """

    name: str
    kind: str
    title: str
    description: str
    sources: tuple[str, ...]
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    derived: tuple[Signal, ...]
    initial_conditions: tuple[Signal, ...]
    default_parameters: object
    derivatives: Callable[[np.ndarray, np.ndarray, object], np.ndarray]
    initial_state: Callable[[np.ndarray, object, Mapping[str, float]], np.ndarray]
    derived_outputs: Callable[[np.ndarray, object], dict]
    check_inputs: Callable[[np.ndarray, object], None]
    hydrodynamic_forces: Callable[..., tuple[float, float, float]] | None = None
    yaw_sway_coefficients: tuple[str, ...] = ()

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigurationError(f"unknown kind of vehicle '{self.kind}' for plant "
                                     f"'{self.name}'; allowed: {', '.join(KINDS)}")

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    def input_start(self, name: str) -> float:
        """The start value of input ``name`` (a ship's approach shaft speed, for instance)."""
        return next(s.start for s in self.inputs if s.name == name)
