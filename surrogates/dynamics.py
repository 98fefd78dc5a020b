"""The dynamic-surrogate layer shared by every identifier and every kind of vehicle.

What is learned (decided once, for all identifiers): the body-frame dynamics, a continuous-time
map from the vehicle's features (velocities, actuator states, environment) to its body-frame
accelerations. Everything else is known physics and is integrated exactly as in the plant: the
kinematics, the actuators with the plant's limits and, for the USV, the current (see
:mod:`surrogates.vehicles`, which holds the formulas per kind of vehicle). Because the actuator
state is part of the state, the surrogate knows what the actuators do within a step; any
integration step works (fixed-step RK4, as for the plants).

Training targets: where the dataset records the plant's state rates (a recipe run on the Python
plant), the accelerations at the samples themselves (:func:`rate_pairs`); otherwise (recorded
trials, a plant FMU) the mean accelerations between successive samples of each contiguous
segment, attached to the midpoint state (:func:`midpoint_pairs`); no pair crosses a segment
boundary. On recorded trials an identifier with a ``test_function`` (``abkowitz``) gets the
weak form of the training runs as well (:mod:`surrogates.weak_form`) and fits its rows instead.
"""

from __future__ import annotations

import math

import numpy as np

from vesselfmu.plants import ConfigurationError, Plant
from vesselfmu.plants.integrators import advance, rk4_step

from .datasets import Dataset
from .vehicles import NUMPY, Vehicle


def midpoint_pairs(segment: Dataset, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Features at the midpoints of successive samples and the mean accelerations between them.

    For samples k and k + 1 of one contiguous segment: features of the mean state (and mean
    environment), target: the learned velocities' change over the sample time, less the known
    (kinematic) acceleration at the midpoint. The midpoint rule is second-order accurate and,
    unlike a spline slope, does not ring where the rudder servo's rate limit puts kinks into the
    response.
    """
    if len(segment.run_starts) > 1:  # no pair across the start of a run
        pairs = [midpoint_pairs(run, vehicle) for run in segment.runs() if len(run) >= 2]
        return np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs])
    if len(segment) < 2:
        raise ConfigurationError(f"a segment needs at least 2 samples, got {len(segment)}")
    states = 0.5 * (segment.states[1:] + segment.states[:-1])
    environment = vehicle.dataset_environment(segment)
    if environment is not None:
        environment = 0.5 * (environment[1:] + environment[:-1])
    learned = len(vehicle.learned)
    targets = np.diff(segment.states[:, :learned], axis=0) / np.diff(segment.time)[:, None]
    known = vehicle.known_acceleration(NUMPY, states, environment)
    if known is not None:
        targets = targets - known
    return vehicle.features(NUMPY, states, environment), targets


def rate_pairs(segment: Dataset, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Features at every sample and the learned accelerations the dataset records there (its
    ``state_rates``), less the known (kinematic) acceleration."""
    environment = vehicle.dataset_environment(segment)
    targets = segment.state_rates[:, :len(vehicle.learned)]
    known = vehicle.known_acceleration(NUMPY, segment.states, environment)
    if known is not None:
        targets = targets - known
    return vehicle.features(NUMPY, segment.states, environment), targets


def training_pairs(segment: Dataset, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """The segment's training pairs: :func:`rate_pairs` where it records state rates, else
    :func:`midpoint_pairs`."""
    if segment.state_rates is not None:
        return rate_pairs(segment, vehicle)
    return midpoint_pairs(segment, vehicle)


def training_arrays(segments, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Features and acceleration targets of a list of segments, concatenated."""
    segments = list(segments)
    if not segments:
        raise ConfigurationError("no segments to train on: the dataset is empty")
    for segment in segments:
        if segment.state_names != vehicle.state_names:
            raise ConfigurationError(f"the dataset has the states {', '.join(segment.state_names)}"
                                     f"; a {vehicle.plant_name} surrogate needs "
                                     f"{', '.join(vehicle.state_names)}")
    pairs = [training_pairs(s, vehicle) for s in segments]
    return np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs])


def training_envelope(features: np.ndarray, vehicle: Vehicle) -> dict:
    """feature name -> [min, max] over training features (N, n_features)."""
    return {name: [float(lo), float(hi)] for name, lo, hi in
            zip(vehicle.feature_names, features.min(axis=0), features.max(axis=0))}


class Scaler:
    """Affine scaling x_scaled = (x - offset) / scale, per column ("standard", "minmax", or
    "none" for an identifier written in the physical quantities themselves)."""

    KINDS = ("standard", "minmax", "none")

    def __init__(self, kind: str = "standard"):
        if kind not in self.KINDS:
            raise ConfigurationError(f"unknown scaling '{kind}'; allowed: {', '.join(self.KINDS)}")
        self.kind = kind

    def fit(self, values: np.ndarray) -> "Scaler":
        if self.kind == "none":
            self.offset_, scale = np.zeros(values.shape[1]), np.ones(values.shape[1])
        elif self.kind == "standard":
            self.offset_, scale = values.mean(axis=0), values.std(axis=0)
        else:
            self.offset_, scale = values.min(axis=0), np.ptp(values, axis=0)
        self.scale_ = np.where(scale > 0, scale, 1.0)
        return self

    def transform(self, values, ops=NUMPY):
        """Scaled ``values`` (arrays of the ``ops`` backend)."""
        return (values - ops.const(self.offset_)) / ops.const(self.scale_)

    def inverse(self, values, ops=NUMPY):
        return values * ops.const(self.scale_) + ops.const(self.offset_)


class DynamicSurrogate:
    """An identifier wrapped with scalers, actuators and known physics into a vessel model.

    ``vehicle`` is the layout (:func:`surrogates.vehicles.vehicle_of`); ``actuators`` the
    settings its actuator dynamics use (:attr:`Vehicle.actuator_names`, plant units).
    ``fit(train, validation)`` takes lists of :class:`Dataset` segments; the identifier sees
    scaled network inputs and outputs, and a ``monitor`` that scores a candidate by free-run
    error on the validation segments (for early stopping and model selection on free-run error).
    ``test_function_width``: the weak form's support [s] on recorded trials, "auto" (from
    ``train``, :meth:`test_function_width`) or None (none); an ensemble's members take the whole
    training data's.
    """

    def __init__(self, identifier, vehicle: Vehicle, actuators: dict, scaling: str | None = None):
        self.identifier = identifier
        self.vehicle = vehicle
        self.actuators = vehicle.check_actuator_settings(actuators)
        self.scaling = scaling or getattr(identifier, "preferred_scaling", "standard")

    @property
    def actuator_vector(self) -> np.ndarray:
        return np.array([[self.actuators[name] for name in self.vehicle.actuator_names]])

    # ---------------------------------------------------------------- learning
    def _network_pairs(self, x, y):
        scale = self.vehicle.output_scale(NUMPY, x)
        return self.vehicle.network_inputs(NUMPY, x), y if scale is None else y / scale

    def fit(self, train, validation=None, progress=None, test_function_width="auto"
            ) -> "DynamicSurrogate":
        x, y = training_arrays(train, self.vehicle)
        self.envelope_ = training_envelope(x, self.vehicle)
        mirrored = self.vehicle.mirror(x, y)
        if mirrored is not None:
            x, y = np.concatenate([x, mirrored[0]]), np.concatenate([y, mirrored[1]])
        inputs, outputs = self._network_pairs(x, y)
        self.input_scaler_ = Scaler(self.scaling).fit(inputs)
        self.output_scaler_ = Scaler(getattr(self.identifier, "preferred_output_scaling",
                                             "standard")).fit(outputs)
        xs, ys = self.input_scaler_.transform(inputs), self.output_scaler_.transform(outputs)
        validation = list(validation or [])
        monitor = None
        held_out = None
        if validation:
            xv, yv = self._network_pairs(*training_arrays(validation, self.vehicle))
            held_out = (self.input_scaler_.transform(xv), self.output_scaler_.transform(yv))
            monitor = lambda predict_scaled: free_run_error(  # noqa: E731
                self._predictor(predict_scaled), validation, self.vehicle)
        extra = ({"input_names": self.vehicle.network_input_names}
                 if getattr(self.identifier, "needs_input_names", False) else {})
        runs = [run for segment in train for run in segment.runs()]
        seconds = (self.test_function_width(runs) if test_function_width == "auto"
                   else test_function_width)
        if seconds is not None:  # noisy trials: the weak form's rows
            from .weak_form import WeakForm
            extra["weak_form"] = WeakForm.of(runs, self, seconds)
        if getattr(self.identifier, "rollout", ()):  # trajectory training (surrogates.rollout)
            from .rollout import TrajectoryLoss
            extra["trajectory"] = TrajectoryLoss(self, runs).loss
        self.identifier.fit(xs, ys, validation=held_out, monitor=monitor, progress=progress,
                            **extra)
        return self

    def test_function_width(self, train) -> float | None:
        """The support [s] of the test function where the identifier fits the weak form of
        ``train`` (recorded trials, an identifier with a ``test_function``), else None
        (:func:`surrogates.weak_form.test_function_width`)."""
        width = getattr(self.identifier, "test_function", None)
        if width is None or not all(segment.recorded for segment in train):
            return None
        from .weak_form import test_function_width
        return test_function_width(width, [run for segment in train for run in segment.runs()],
                                   self.vehicle)

    def learned_map(self, ops, predict_scaled):
        """features -> learned accelerations on the ``ops`` backend (numpy, ONNX graph symbols,
        torch), ``predict_scaled`` being the identifier's map of scaled inputs to scaled outputs:
        network inputs, scaling, the identifier, unscaling, the vehicle's output scale and its
        symmetry, written once for every backend."""
        def learned(x):
            scaled = self.input_scaler_.transform(self.vehicle.network_inputs(ops, x), ops)
            acceleration = self.output_scaler_.inverse(predict_scaled(scaled), ops)
            scale = self.vehicle.output_scale(ops, x)
            return acceleration if scale is None else acceleration * scale
        return lambda x: self.vehicle.symmetric(ops, x, learned)

    def _predictor(self, predict_scaled):
        return self.learned_map(NUMPY, predict_scaled)

    def features_of(self, dataset: Dataset) -> np.ndarray:
        """The features (N, n_features) at a dataset's samples."""
        return self.vehicle.features(NUMPY, dataset.states,
                                     self.vehicle.dataset_environment(dataset))

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Learned accelerations (N, len(vehicle.learned)) for features (N, n_features)."""
        return self._predictor(self.identifier.predict)(np.atleast_2d(x))

    @property
    def members(self) -> list["DynamicSurrogate"]:
        """The models integrated side by side: this one (an ensemble has several)."""
        return [self]

    @property
    def summary(self) -> dict:
        """The identifier's training summary."""
        return self.identifier.summary_

    # ---------------------------------------------------------------- simulation
    def derivatives(self, state: np.ndarray, inputs: np.ndarray, actuators: dict) -> np.ndarray:
        """State rate for held inputs (the imitated plant's inputs)."""
        vector = np.array([[actuators[name] for name in self.vehicle.actuator_names]])
        return self.vehicle.state_rate(NUMPY, np.asarray(state, dtype=float)[None, :],
                                       np.asarray(inputs, dtype=float)[None, :], vector,
                                       self.predict)[0]

    def as_plant(self) -> Plant:
        """The surrogate as a :class:`plants.Plant` with the imitated plant's interface."""
        reference = self.vehicle.plant
        bounds = [(self.vehicle.command_names.index(b["name"]), b)
                  for b in self.vehicle.input_bounds()]

        def check_inputs(inputs, _actuators):
            if not np.all(np.isfinite(inputs)):
                raise ConfigurationError(f"inputs must be finite, got {inputs}")
            for index, bound in bounds:
                value = inputs[index]
                if not (value > bound["lower"] if bound["strict"] else value >= bound["lower"]):
                    raise ConfigurationError(f"{bound['name']} = {value:g}: {bound['why']}")

        return Plant(
            name="surrogate", kind=reference.kind,
            title=f"{type(self.identifier).__name__} surrogate",
            description="data-driven surrogate", sources=(), states=reference.states,
            inputs=reference.inputs, derived=reference.derived,
            initial_conditions=reference.initial_conditions, default_parameters=self.actuators,
            derivatives=self.derivatives, initial_state=None,
            derived_outputs=reference.derived_outputs, check_inputs=check_inputs)


def free_run(surrogate: DynamicSurrogate, initial_state, commands, step: float,
             max_step: float = 0.1) -> np.ndarray:
    """Free-run trajectory (N + 1, n_states) of the surrogate under an input history (N, n_in).

    The surrogate is fed back its own state for the whole run (what a bridge simulator does);
    inputs are held over each step of ``step`` seconds, integrated by RK4 sub-steps of at
    most ``max_step`` (the same integrator as the plants and the FMUs). A run that diverges
    (non-finite state) is NaN from there on.
    """
    plant = surrogate.as_plant()
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    trajectory = np.full((len(commands) + 1, len(plant.states)), np.nan)
    state = trajectory[0] = np.asarray(initial_state, dtype=float)
    vehicle, actuator = surrogate.vehicle, surrogate.actuator_vector
    with np.errstate(all="ignore"):
        for k, row in enumerate(commands):
            try:
                state = vehicle.direct_actuators(NUMPY, state[None, :], row[None, :],
                                                 actuator)[0]
                state = advance(plant, surrogate.actuators, state, row, step, max_step)
            except ValueError:  # math domain errors of a diverged state
                break
            if not np.all(np.isfinite(state)):
                break
            trajectory[k + 1] = state
    return trajectory


def predict_ahead(surrogate: DynamicSurrogate, states, commands, step: float,
                  count: int) -> np.ndarray:
    """Predictions ``count`` steps ahead (rows k = 0 ... N - 1 - count, n_states) from each
    recorded state (N, n_states) under the recorded commands (N - 1, n_in; row k held over step
    k); within the horizon the surrogate is fed back its own state.

    Row k is the state at t_k + count * step predicted from the true state at t_k: with
    ``count * step`` the sample time, the one-step-ahead prediction an identifier is trained
    for (seed 000 appears to report this). One classical RK4 step of ``step`` seconds per
    command row, all start states at once (batched); a diverged row is NaN.
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    if not (isinstance(count, int) and 0 < count < len(states)):
        raise ConfigurationError(f"count must be an integer in [1, {len(states) - 1}], got "
                                 f"{count!r}")
    if len(commands) != len(states) - 1:
        raise ConfigurationError(f"commands must have one row less than states ({len(states) - 1}"
                                 f"), got {len(commands)}")
    actuator = surrogate.actuator_vector

    def rate(state, command, _settings):
        return surrogate.vehicle.state_rate(NUMPY, state, command, actuator, surrogate.predict)

    predicted = states[:-count].copy()
    with np.errstate(all="ignore"):
        for j in range(count):
            held = commands[j:j + len(predicted)]
            predicted = surrogate.vehicle.direct_actuators(NUMPY, predicted, held, actuator)
            predicted = rk4_step(rate, predicted, held, None, step)
    return predicted


def interpolated_rk4_step(rate, state, a0, a1, e0, e1, h: float):
    """One classical RK4 step of ``h`` seconds of the motion states with the actuator states
    (and the environment, None if there is none) linear from a0 (e0) to a1 (e1) over the step:
    ``rate(state, actuators, environment)``. Plain arithmetic: numpy arrays or torch tensors,
    one state or a batch."""
    mid = 0.5 * (a0 + a1)
    e_mid = None if e0 is None else 0.5 * (e0 + e1)
    k1 = rate(state, a0, e0)
    k2 = rate(state + 0.5 * h * k1, mid, e_mid)
    k3 = rate(state + 0.5 * h * k2, mid, e_mid)
    k4 = rate(state + h * k3, a1, e1)
    return state + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def _prescribed_free_run(predict, segment: Dataset, vehicle: Vehicle) -> np.ndarray:
    """The non-actuator states (N, n_motion) in free run over a segment with its recorded
    actuator history (:func:`_prescribed_free_runs` of it alone)."""
    return _prescribed_free_runs(predict, [segment], vehicle)[0]


def _prescribed_free_runs(predict, segments, vehicle: Vehicle) -> list[np.ndarray]:
    """The non-actuator states (N, n_motion) of each segment in free run with its recorded
    actuator history.

    RK4 at the sample time with the actuator states and the environment linear between samples
    (valid for recorded trials, which have no commands). The segments of one sample time fly
    side by side (one model call per RK4 stage for all of them: the model's cost per call, not
    per row, dominates a single state's step), the same arithmetic row by row; each is held at
    its last sample once it ends. A segment that diverges is NaN from its first non-finite step
    on; a math domain error of a diverged state flies the segments one at a time, and ends a
    segment flown alone there.
    """
    runs: list = [None] * len(segments)
    groups: dict = {}
    for index, segment in enumerate(segments):
        groups.setdefault(segment.sample_time, []).append(index)
    motion = vehicle.actuator_slice.start
    for h, members in groups.items():
        group = [segments[i] for i in members]
        environments = [vehicle.dataset_environment(s) for s in group]
        if len(group) > 1 and len({e is None for e in environments}) > 1:
            for i in members:  # with and without an environment: one at a time
                runs[i] = _prescribed_free_run(predict, segments[i], vehicle)
            continue
        lengths = np.array([len(s) for s in group])
        longest = int(lengths.max())

        def padded(rows):  # (S, longest, columns), each segment held at its last row
            return np.stack([np.concatenate([r, np.repeat(r[-1:], longest - len(r), axis=0)])
                             for r in rows])

        actuators = padded([s.states[:, vehicle.actuator_slice] for s in group])
        environment = None if environments[0] is None else padded(environments)
        state = np.stack([s.states[0, :motion] for s in group])
        out = np.full((len(group), longest, motion), np.nan)
        out[:, 0] = state
        alive = np.ones(len(group), dtype=bool)

        def rate(s, act, env):
            full = np.concatenate([s, act], axis=1)
            return vehicle.motion_rate(NUMPY, full, env, predict(vehicle.features(NUMPY, full,
                                                                                  env)))

        try:
            with np.errstate(all="ignore"):
                for k in range(longest - 1):
                    ends = ((None, None) if environment is None else
                            (environment[:, k], environment[:, k + 1]))
                    stepped = interpolated_rk4_step(rate, state, actuators[:, k],
                                                    actuators[:, k + 1], *ends, h)
                    alive &= np.all(np.isfinite(stepped), axis=1)
                    if not alive.any():
                        break
                    write = alive & (k + 1 < lengths)
                    out[write, k + 1] = stepped[write]
                    state = np.where(alive[:, None], stepped, state)
        except ValueError:  # math domain errors of a diverged state
            if len(group) > 1:  # which segment's: one at a time
                for i in members:
                    runs[i] = _prescribed_free_run(predict, segments[i], vehicle)
                continue
            # alone: NaN from this step on (out holds NaN beyond the steps written)
        for row, (i, length) in enumerate(zip(members, lengths)):
            runs[i] = out[row, :length]
    return runs


def free_run_error(predict, segments, vehicle: Vehicle) -> float:
    """Mean NRMSE (by range) of the non-actuator states in free run over the segments (inf if
    diverged). ``predict`` is one model's map or a list of them (an ensemble: each member runs
    on its own state, the error is that of the members' mean)."""
    predicts = list(predict) if isinstance(predict, (list, tuple)) else [predict]
    segments = list(segments)
    errors = []
    motion = vehicle.actuator_slice.start
    runs = [_prescribed_free_runs(p, segments, vehicle) for p in predicts]
    for index, segment in enumerate(segments):
        simulated = np.mean([member[index] for member in runs], axis=0)
        if not np.all(np.isfinite(simulated)):
            return math.inf
        truth = segment.states[:, :motion]
        spread = np.maximum(np.ptp(truth, axis=0), 1e-9)
        errors.append(np.sqrt(np.mean((simulated - truth) ** 2, axis=0)) / spread)
    return float(np.mean(errors))
