"""The dynamic-surrogate layer shared by every identifier.

What is learned (decided once, for all identifiers): the body-frame hull dynamics, a continuous
time map from the features (u, v, r, rudder_angle, shaft_speed, z) to the
accelerations (u_dot, v_dot, r_dot). Everything else is known physics and is integrated
exactly as in the plant: the kinematics x_dot = u cos psi - v sin psi, y_dot = u sin psi +
v cos psi, psi_dot = r (so the surrogate never sees position or heading), and the actuators
(:mod:`plants.actuators`: rate-limited rudder servo, first-order shaft) with the plant's
limits. Because the actuator state is part of the state, the surrogate knows what the rudder
does within a step; any integration step works (fixed-step RK4, as for the plants).

Training targets: mean accelerations between successive samples of each contiguous segment,
attached to the midpoint state (:func:`midpoint_pairs`); no pair crosses a segment boundary.

The network works in the prime system of ship manoeuvring (dimensional analysis, not fitted
coefficients): inputs v/U, r L/U, rudder angle, n L/U (shaft revolutions per ship length
travelled), z and the Froude number U/sqrt(g L); outputs u_dot L/U^2, v_dot L/U^2,
r_dot L^2/U^2 (U = sqrt(u^2 + v^2), at least 0.1 m/s; L the ship length). Hydrodynamic forces
scale with U^2, so the map it learns hardly changes with speed.

Depth enters as the shallow-water parameter z = T / (h - T) (T the draft, h the depth): 0 in
deep water, 1 at h/T = 2, 5 at h/T = 1.2. It spreads the shallow range where the hydrodynamics
change fast, which 1/h or h would crowd into a corner.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from plants import ConfigurationError, Plant, get_plant
from plants.actuators import rudder_rate, shaft_acceleration
from plants.integrators import advance

from .datasets import Dataset

FEATURE_NAMES = ("u", "v", "r", "rudder_angle", "shaft_speed", "depth_parameter")
FEATURE_UNITS = ("m/s", "m/s", "rad/s", "rad", "rpm", "1")
TARGET_NAMES = ("u_dot", "v_dot", "r_dot")
TARGET_UNITS = ("m/s2", "m/s2", "rad/s2")


@dataclass(frozen=True)
class Actuators:
    """Actuator settings of the imitated plant (units as in the plant's parameters)."""

    rudder_limit: float
    rudder_rate_limit: float
    rudder_time_constant: float
    shaft_speed_limit: float
    shaft_time_constant: float

    @classmethod
    def of_plant(cls, plant_name: str = "tanker") -> "Actuators":
        params = get_plant(plant_name).default_parameters
        return cls(**{f.name: float(getattr(params, f.name)) for f in fields(cls)})

    def vector(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)])

    def as_dict(self) -> dict:
        return asdict(self)


def depth_parameter(water_depth, draft: float):
    """z = T / (h - T) for depth h [m] and draft T [m]."""
    return draft / (np.asarray(water_depth, dtype=float) - draft)


def features(states: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Feature matrix (N, 6) from states (N, 8) and depth parameters z (N,)."""
    states = np.atleast_2d(states)
    return np.column_stack([states[:, 0], states[:, 1], states[:, 2], states[:, 6], states[:, 7],
                            np.asarray(z, dtype=float)])


GRAVITY = 9.81
MINIMUM_SPEED = 0.1  # m/s; keeps the prime system finite at (near) standstill
NETWORK_INPUT_NAMES = ("v_over_U", "r_L_over_U", "rudder_angle", "n_L_over_U", "depth_parameter",
                       "froude_number")
NETWORK_OUTPUT_NAMES = ("u_dot_L_over_U2", "v_dot_L_over_U2", "r_dot_L2_over_U2")


def _speed(x: np.ndarray) -> np.ndarray:
    return np.maximum(np.hypot(x[:, 0], x[:, 1]), MINIMUM_SPEED)


def network_inputs(x: np.ndarray, length: float) -> np.ndarray:
    """Prime-system network inputs (N, 6) from features (N, 6)."""
    speed = _speed(x)
    return np.column_stack([x[:, 1] / speed, x[:, 2] * length / speed, x[:, 3],
                            x[:, 4] / 60.0 * length / speed, x[:, 5],
                            speed / math.sqrt(GRAVITY * length)])


def acceleration_scale(x: np.ndarray, length: float) -> np.ndarray:
    """(N, 3) factors turning prime-system outputs into accelerations [m/s2, m/s2, rad/s2]."""
    dynamic = _speed(x) ** 2 / length
    return np.column_stack([dynamic, dynamic, dynamic / length])


def midpoint_pairs(segment: Dataset, draft: float) -> tuple[np.ndarray, np.ndarray]:
    """Features at the midpoints of successive samples and the mean accelerations between them.

    For samples k and k + 1 of one contiguous segment: features of the mean state (and mean
    depth parameter), target (u, v, r)_{k+1} - (u, v, r)_k over the sample time. The midpoint rule
    is second-order accurate and, unlike a spline slope, does not ring where the rudder servo's
    rate limit puts kinks into the response (measured on the tanker: 0.06-0.6 percent RMS error
    against the true accelerations at 1 s samples, four times less than a cubic spline).
    """
    if len(segment) < 2:
        raise ConfigurationError(f"a segment needs at least 2 samples, got {len(segment)}")
    states = 0.5 * (segment.states[1:] + segment.states[:-1])
    z = depth_parameter(segment.water_depth, draft)
    targets = np.diff(segment.states[:, :3], axis=0) / np.diff(segment.time)[:, None]
    return features(states, 0.5 * (z[1:] + z[:-1])), targets


def training_arrays(segments, draft: float) -> tuple[np.ndarray, np.ndarray]:
    """Features and acceleration targets of a list of segments, concatenated."""
    segments = list(segments)
    if not segments:
        raise ConfigurationError("no segments to train on: the dataset is empty")
    for segment in segments:
        if not np.all(segment.water_depth > draft):
            raise ConfigurationError(f"water depth must exceed the draft ({draft} m) everywhere")
    pairs = [midpoint_pairs(s, draft) for s in segments]
    return np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs])


class Scaler:
    """Affine scaling x_scaled = (x - offset) / scale, per column ("standard" or "minmax")."""

    def __init__(self, kind: str = "standard"):
        if kind not in ("standard", "minmax"):
            raise ConfigurationError(f"unknown scaling '{kind}'; allowed: standard, minmax")
        self.kind = kind

    def fit(self, values: np.ndarray) -> "Scaler":
        if self.kind == "standard":
            self.offset_, scale = values.mean(axis=0), values.std(axis=0)
        else:
            self.offset_, scale = values.min(axis=0), np.ptp(values, axis=0)
        self.scale_ = np.where(scale > 0, scale, 1.0)
        return self

    def transform(self, values: np.ndarray) -> np.ndarray:
        return (values - self.offset_) / self.scale_

    def inverse(self, values: np.ndarray) -> np.ndarray:
        return values * self.scale_ + self.offset_


class DynamicSurrogate:
    """An identifier wrapped with scalers, actuators and kinematics into a vessel model.

    ``fit(train, validation)`` takes lists of :class:`Dataset` segments; the identifier sees
    scaled features and targets, and a ``monitor`` that scores a candidate by free-run error on
    the validation segments (for early stopping and model selection on free-run error).
    """

    def __init__(self, identifier, actuators: Actuators, draft: float, length: float,
                 scaling: str | None = None):
        for name, value in (("draft", draft), ("length", length)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigurationError(f"{name} must be a finite number > 0 m, got {value!r}")
        self.identifier = identifier
        self.actuators = actuators
        self.draft = float(draft)
        self.length = float(length)
        self.scaling = scaling or getattr(identifier, "preferred_scaling", "standard")

    # ---------------------------------------------------------------- learning
    def fit(self, train, validation=None, progress=None) -> "DynamicSurrogate":
        x, y = training_arrays(train, self.draft)
        self.envelope_ = {name: [float(lo), float(hi)] for name, lo, hi in
                          zip(FEATURE_NAMES, x.min(axis=0), x.max(axis=0))}
        inputs = network_inputs(x, self.length)
        outputs = y / acceleration_scale(x, self.length)
        self.input_scaler_ = Scaler(self.scaling).fit(inputs)
        self.output_scaler_ = Scaler("standard").fit(outputs)
        xs, ys = self.input_scaler_.transform(inputs), self.output_scaler_.transform(outputs)
        validation = list(validation or [])
        monitor = None
        held_out = None
        if validation:
            xv, yv = training_arrays(validation, self.draft)
            held_out = (self.input_scaler_.transform(network_inputs(xv, self.length)),
                        self.output_scaler_.transform(yv / acceleration_scale(xv, self.length)))
            monitor = lambda predict_scaled: free_run_error(  # noqa: E731
                self._predictor(predict_scaled), validation, self.draft)
        self.identifier.fit(xs, ys, validation=held_out, monitor=monitor, progress=progress)
        return self

    def _predictor(self, predict_scaled):
        def predict(x):
            scaled = self.input_scaler_.transform(network_inputs(x, self.length))
            return (self.output_scaler_.inverse(predict_scaled(scaled))
                    * acceleration_scale(x, self.length))
        return predict

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Accelerations (N, 3) for features (N, 6)."""
        return self._predictor(self.identifier.predict)(np.atleast_2d(x))

    # ---------------------------------------------------------------- simulation
    def derivatives(self, state: np.ndarray, inputs: np.ndarray, actuators) -> np.ndarray:
        """State rate for held commands (rudder_command, shaft_speed_command, water_depth)."""
        u, v, r, _x, _y, psi, rudder, shaft = (float(s) for s in state)
        rudder_command, shaft_command, depth = (float(i) for i in inputs)
        z = self.draft / (depth - self.draft)
        acceleration = self.predict(np.array([[u, v, r, rudder, shaft, z]]))[0]
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        return np.array([
            acceleration[0], acceleration[1], acceleration[2],
            u * cos_psi - v * sin_psi, u * sin_psi + v * cos_psi, r,
            rudder_rate(rudder_command, rudder, actuators.rudder_limit,
                        actuators.rudder_rate_limit, actuators.rudder_time_constant),
            shaft_acceleration(shaft_command, shaft, actuators.shaft_speed_limit,
                               actuators.shaft_time_constant)])

    def as_plant(self) -> Plant:
        """The surrogate as a :class:`plants.Plant` (same states and inputs as the tanker)."""
        reference = get_plant("tanker")

        def check_inputs(inputs, _actuators):
            if not np.all(np.isfinite(inputs)) or not inputs[2] > self.draft:
                raise ConfigurationError(f"inputs must be finite with water depth above the draft "
                                         f"({self.draft} m), got {inputs}")

        return Plant(
            name="surrogate", title=f"{type(self.identifier).__name__} surrogate",
            description="data-driven surrogate", sources=(), states=reference.states,
            inputs=reference.inputs, derived=reference.derived,
            initial_conditions=reference.initial_conditions, default_parameters=self.actuators,
            derivatives=self.derivatives, initial_state=None,
            derived_outputs=reference.derived_outputs, check_inputs=check_inputs)


def free_run(surrogate: DynamicSurrogate, initial_state, commands, step: float,
             max_step: float = 0.1) -> np.ndarray:
    """Free-run trajectory (N + 1, 8) of the surrogate under a command history (N, 3).

    The surrogate is fed back its own state for the whole run (what a bridge simulator does);
    commands are held over each step of ``step`` seconds, integrated by RK4 sub-steps of at
    most ``max_step`` (the same integrator as the plants and the FMUs). A run that diverges
    (non-finite state) is NaN from there on.
    """
    plant = surrogate.as_plant()
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    trajectory = np.full((len(commands) + 1, len(plant.states)), np.nan)
    state = trajectory[0] = np.asarray(initial_state, dtype=float)
    with np.errstate(all="ignore"):
        for k, row in enumerate(commands):
            try:
                state = advance(plant, surrogate.actuators, state, row, step, max_step)
            except ValueError:  # math domain errors of a diverged state
                break
            if not np.all(np.isfinite(state)):
                break
            trajectory[k + 1] = state
    return trajectory


def _prescribed_free_run(predict, segment: Dataset, draft: float) -> np.ndarray:
    """u, v, r, x, y, psi (N, 6) free-run over a segment with its recorded actuator history.

    RK4 at the sample time with rudder angle and shaft speed linear between samples (valid for
    recorded trials, which have no commands).
    """
    h = segment.sample_time
    actuator = segment.states[:, 6:8]
    depth = depth_parameter(segment.water_depth, draft)
    state = segment.states[0, :6].copy()
    out = np.empty((len(segment), 6))
    out[0] = state

    def rate(s, act, z):
        accel = predict(np.array([[s[0], s[1], s[2], act[0], act[1], z]]))[0]
        c, sn = math.cos(s[5]), math.sin(s[5])
        return np.array([accel[0], accel[1], accel[2], s[0] * c - s[1] * sn,
                         s[0] * sn + s[1] * c, s[2]])

    with np.errstate(all="ignore"):
        for k in range(len(segment) - 1):
            a0, a1 = actuator[k], actuator[k + 1]
            mid = 0.5 * (a0 + a1)
            d0, d1 = depth[k], depth[k + 1]
            try:
                k1 = rate(state, a0, d0)
                k2 = rate(state + 0.5 * h * k1, mid, 0.5 * (d0 + d1))
                k3 = rate(state + 0.5 * h * k2, mid, 0.5 * (d0 + d1))
                k4 = rate(state + h * k3, a1, d1)
                state = state + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            except ValueError:  # math domain errors of a diverged state
                state = np.full_like(state, np.nan)
            if not np.all(np.isfinite(state)):
                out[k + 1:] = np.nan
                break
            out[k + 1] = state
    return out


def free_run_error(predict, segments, draft: float) -> float:
    """Mean NRMSE (by range) of u, v, r, x, y, psi in free-run over the segments (inf if diverged)."""
    errors = []
    for segment in segments:
        simulated = _prescribed_free_run(predict, segment, draft)
        if not np.all(np.isfinite(simulated)):
            return math.inf
        truth = segment.states[:, :6]
        spread = np.maximum(np.ptp(truth, axis=0), 1e-9)
        errors.append(np.sqrt(np.mean((simulated - truth) ** 2, axis=0)) / spread)
    return float(np.mean(errors))

