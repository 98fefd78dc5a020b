"""The one generic co-simulation slave for every trained dynamic surrogate (ONNX step graph).

``resources/config.json`` holds the variable table (the imitated plant's interface plus
``in_envelope``), the ONNX file name, the actuator settings, the training envelope and the
vehicle layout (:meth:`surrogates.vehicles.Vehicle.as_dict`: state names, which initial
conditions set which states, which actuator states start at their saturated command, lower
bounds on inputs). The step graph's evaluator is opened per instance at instantiation. Each
communication step is split into equal sub-steps of at most ``max_integration_step`` seconds,
one call of the graph each (the graph holds the whole RK4 step: features, scaling, network,
kinematics and actuators), compiled C through ctypes where the FMU carries a library for the host,
else onnxruntime (:mod:`.step_graph`); a single model's sub-steps and the envelope test of the
state reached take one call of the compiled library (the slave's Python is most of a pythonfmu
step's cost). ``start_on_equilibrium`` true starts on the surrogate's own
straight-line equilibrium (bisection on its surge acceleration) for the inputs set before
initialisation ends, v = r = 0 (a non-zero initial velocity then fails the initialisation);
false starts exactly at the initial velocities, any finite values (a surrogate's equations hold
anywhere; whether it was trained there is what ``in_envelope`` says). A layout without the
switch (the AUV) starts on the equilibrium when ``initial_surge_speed`` is 0. An ensemble
(``members`` > 1 in the config) integrates each member on its own state; a member that diverges
(a learned velocity outside its training range by more than the range, or a non-finite state) is
left out of the outputs from then on (warning logged; ``in_envelope`` 0 until a reset), and the
step fails only when every member has diverged.
"""

from __future__ import annotations

import math
import operator

import numpy as np
from pythonfmu.enums import Fmi2Status

from .interface import MAX_STEP_NAME, SPREAD_SUFFIX, START_ON_EQUILIBRIUM
from .onnx_session import ModelResourceError
from .slave_base import VesselSlave
from .step_graph import open_step_graph

# Slack on the training ranges before a state counts as outside the envelope (of each range).
ENVELOPE_SLACK = 0.02
# An ensemble member has diverged when a learned velocity lies outside its training range by
# more than the range itself (or is not finite): it is left out before its numbers explode.
DIVERGED_SLACK = 1.0
# m/s: the slowest straight-line speed searched where the layout gives no floor of its own
# (a ship's is its prime-system floor, vehicle["minimum_speed"])
MINIMUM_SPEED = 0.1
# Relative rounding allowed on top, so that a feature constant in training (deep water only)
# is inside at that value.
ENVELOPE_ROUNDING = 1e-9


def parse_bound(bound) -> tuple[str | None, float]:
    """A start bound of the vehicle layout (a number, an actuator setting's name, or "-name") as
    (setting name or None, factor on the setting or the number itself)."""
    if isinstance(bound, str):
        return bound.lstrip("-"), -1.0 if bound.startswith("-") else 1.0
    return None, float(bound)


def envelope_slack(low: float, high: float) -> float:
    """How far outside the training range [low, high] a feature may be and count as inside."""
    return ENVELOPE_SLACK * (high - low) + ENVELOPE_ROUNDING * (abs(low) + abs(high))


class SurrogateSlave(VesselSlave):
    """Generic surrogate slave driven by the ONNX step graph in resources/."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.step_graph = None
        try:
            self.step_graph, note = open_step_graph(self.resources, self.config)
            if note:
                self.report(f"the step graph runs on onnxruntime: {note}", Fmi2Status.ok)
        except ModelResourceError as error:
            self.unavailable = str(error)
        self.vehicle = self.config["vehicle"]
        self.state_names = self.vehicle["states"]
        self.members = int(self.config.get("members", 1))
        self.spread_of = [self.state_names.index(name) for name in self.vehicle.get("learned", ())]
        self.speed_of = [self.state_names.index(name) for name in self.vehicle["speed_of"]]
        self.speed_components = operator.itemgetter(*self.speed_of)
        self.spread_names = [f"{self.state_names[index]}{SPREAD_SUFFIX}"
                             for index in self.spread_of]
        # Learned velocities that are features too: (state index, their training range).
        self.watched = [(self.state_names.index(name),
                         self.config["envelope"][name]) for name in self.vehicle.get(
                             "learned", ()) if name in self.config["envelope"]]
        self.watched_index = [index for index, _ in self.watched]
        self.watched_low = np.array([low - DIVERGED_SLACK * (high - low)
                                     for _, (low, high) in self.watched])
        self.watched_high = np.array([high + DIVERGED_SLACK * (high - low)
                                      for _, (low, high) in self.watched])
        self.envelope = [self.config["envelope"][name] for name in self.vehicle["features"]]
        # The envelope with its slack per feature of every member: the test of every step.
        self.inside_low = [low - envelope_slack(low, high)
                           for low, high in self.envelope] * self.members
        self.inside_high = [high + envelope_slack(low, high)
                            for low, high in self.envelope] * self.members
        if self.step_graph is not None:
            self.step_graph.watch(self.inside_low, self.inside_high)
        self.input_bounds = [(self.input_names.index(bound["name"]), bound)
                             for bound in self.vehicle["input_bounds"]]
        self.actuators = np.array([self.config["actuators"][name]
                                   for name in self.config["actuator_names"]])
        self.inside = True
        self.alive = np.ones(self.members, dtype=bool)
        self._initialise(log_failure=False)

    # ---------------------------------------------------------------- helpers
    def _settings(self) -> dict:
        settings = {**self.config["actuators"], **self.values_of("parameter")}
        bounds = self.vehicle.get("actuator_bounds", {})
        for name, value in settings.items():
            lower, strict = bounds.get(name, (0.0, True))
            if not math.isfinite(value) or (lower is not None and (
                    value <= lower if strict else value < lower)):
                allowed = ("" if lower is None else
                           f" {'>' if strict else '>='} {lower:g}")
                raise ValueError(f"{name} must be a finite number{allowed}, got {value}")
        return settings

    def _commands(self) -> list[float]:
        commands = [self.values[name] for name in self.input_names]
        if not all(map(math.isfinite, commands)):
            raise ValueError(f"inputs must be finite numbers, got {commands}")
        for index, bound in self.input_bounds:
            value = commands[index]
            if not (value > bound["lower"] if bound["strict"] else value >= bound["lower"]):
                relation = "exceed" if bound["strict"] else "be at least"
                raise ValueError(f"{bound['name']} = {value:g} must {relation} "
                                 f"{bound['lower']:g}: {bound['why']}")
        return commands

    def _run(self, state: np.ndarray, commands: list[float], dt: float):
        """(next_state, state_derivative, next_features) of one RK4 step, 1-D arrays valid until
        the next call (the compiled evaluator's buffer)."""
        return self.step_graph.run(state, commands, dt, self.actuators)

    @staticmethod
    def _bound(bound, settings: dict) -> float:
        name, value = parse_bound(bound)
        return value if name is None else value * settings[name]

    def _sound(self, blocks: np.ndarray) -> np.ndarray:
        """Per member (rows of ``blocks``): finite, and its learned velocities within
        DIVERGED_SLACK ranges of their training ranges."""
        watched = blocks[:, self.watched_index]  # a NaN compares False: not sound
        return np.isfinite(blocks).all(axis=1) & (
            (watched >= self.watched_low) & (watched <= self.watched_high)).all(axis=1)

    def _member_blocks(self, vector: np.ndarray) -> np.ndarray:
        """A state-sized row per member (members x S) of an ensemble vector."""
        return vector.reshape(self.members, -1)

    def _straight_line_speed(self, state: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """Each member's stable straight-line speed (members,) from the member state ``state``."""
        size = len(self.state_names)

        def accelerating(speeds):
            trial = np.tile(state, (self.members, 1))
            trial[:, 0] = speeds
            rate = self._run(trial.reshape(-1), commands, 1e-3)[1]
            return rate[::size] > 0.0

        # The first crossing from accelerating to decelerating on a grid over the speeds seen in
        # training (and half again), refined by bisection: the stable straight-line speed.
        slowest = float(self.vehicle.get("minimum_speed", MINIMUM_SPEED))
        grid = np.linspace(slowest, 1.5 * self.envelope[0][1], 61)
        signs = np.array([accelerating(np.full(self.members, u)) for u in grid])
        low, high = np.empty(self.members), np.empty(self.members)
        for member in range(self.members):
            crossings = [i for i in range(60) if signs[i, member] and not signs[i + 1, member]]
            if not crossings:
                raise ValueError(f"the surrogate has no straight-line equilibrium between "
                                 f"{grid[0]:g} and {grid[-1]:.3g} m/s for the inputs "
                                 f"{commands}; set {START_ON_EQUILIBRIUM} = false "
                                 "and the initial velocities")
            low[member], high[member] = grid[crossings[0]], grid[crossings[0] + 1]
        while np.max(high - low) > 1e-10:
            middle = 0.5 * (low + high)
            faster = accelerating(middle)
            low, high = np.where(faster, middle, low), np.where(faster, high, middle)
        return 0.5 * (low + high)

    def _check_envelope(self, point: np.ndarray) -> None:
        """Update ``inside`` for the features ``point`` of the new state (every live member's;
        a member that diverged counts as outside); warn on leaving."""
        values = point.tolist()  # a NaN compares False: outside
        if all(map(operator.le, self.inside_low, values)) and all(
                map(operator.le, values, self.inside_high)):
            self.inside = self.members == 1 or bool(self.alive.all())
            return
        outside = [(name, value, low, high)
                   for row in self._member_blocks(point)[self.alive]
                   for name, value, (low, high) in zip(self.vehicle["features"], row,
                                                       self.envelope)
                   if not (low - envelope_slack(low, high) <= value
                           <= high + envelope_slack(low, high))]
        if outside and self.inside:
            name, value, low, high = outside[0]
            self.report(f"at t = {self.time:g} s the surrogate left its training envelope: "
                        f"{name} = {value:.6g} outside [{low:.6g}, {high:.6g}]",
                        Fmi2Status.warning)
        self.inside = not outside and bool(self.alive.all())

    def _on_equilibrium(self, initial: dict) -> bool:
        """Whether the start is on the straight-line equilibrium (module docstring); ValueError
        when the initial values contradict it."""
        if START_ON_EQUILIBRIUM not in initial:  # a layout without the switch (the AUV)
            surge = initial["initial_surge_speed"]
            if not surge >= 0.0:
                raise ValueError(f"initial_surge_speed must be >= 0 m/s (0: equilibrium), got "
                                 f"{surge}")
            return surge == 0.0
        if not initial[START_ON_EQUILIBRIUM]:
            return False
        learned = self.vehicle["learned"]
        given = [f"{condition} = {initial[condition]:g}"
                 for condition, name in self.vehicle["initial_conditions"].items()
                 if name in learned and initial[condition] != 0.0]
        if given:
            raise ValueError(f"{START_ON_EQUILIBRIUM} = true starts on the straight-line "
                             f"equilibrium (v = r = 0), which contradicts {', '.join(given)}: "
                             f"set {START_ON_EQUILIBRIUM} = false to start from given velocities")
        return True

    # ---------------------------------------------------------------- VesselSlave
    def _start(self):
        if not (math.isfinite(self.values[MAX_STEP_NAME]) and self.values[MAX_STEP_NAME] > 0):
            raise ValueError(f"{MAX_STEP_NAME} must be a finite number > 0 s, got "
                             f"{self.values[MAX_STEP_NAME]}")
        settings = self._settings()
        self.actuators = np.array([settings[name] for name in self.config["actuator_names"]])
        commands = self._commands()
        state = np.zeros(len(self.state_names))
        for name, (command, lower, upper) in self.vehicle["start_actuators"].items():
            value = commands[self.input_names.index(command)]
            state[self.state_names.index(name)] = min(max(value, self._bound(lower, settings)),
                                                      self._bound(upper, settings))
        initial = self.values_of("initial")
        for condition, name in self.vehicle["initial_conditions"].items():
            if not math.isfinite(initial[condition]):
                raise ValueError(f"{condition} must be a finite number, got {initial[condition]}")
            state[self.state_names.index(name)] = initial[condition]
        members = np.tile(state, (self.members, 1))
        if self._on_equilibrium(initial):
            members[:, 0] = self._straight_line_speed(state, commands)
        state = members.reshape(-1)
        self.inside = True
        self.alive = np.ones(self.members, dtype=bool)
        self._check_envelope(self._run(state, commands, 0.0)[2])
        return state

    def _advance(self, state, step):
        commands = self._commands()
        count = max(1, math.ceil(step / self.values[MAX_STEP_NAME] * (1.0 - 1e-9)))
        dt = step / count
        if self.members == 1:  # the common case, kept short: a bridge simulator steps it often
            state, features, inside = self.step_graph.advance(state, commands, dt,
                                                              self.actuators, count)
            if inside:
                self.inside = True
            else:  # which feature, and the warning on leaving
                self._check_envelope(features)
            return state
        alive = self.alive.copy()
        for _ in range(count):
            next_state, _, features = self._run(state, commands, dt)
            # A diverged member is left out, not the ensemble.
            blocks = self._member_blocks(next_state)
            diverged = alive & ~self._sound(blocks)
            if diverged.any():
                if diverged.sum() == alive.sum():
                    raise ValueError("every ensemble member diverged (a velocity far outside "
                                     "its training range, or not finite)")
                for member in np.flatnonzero(diverged):
                    self.report(f"at t = {self.time:g} s ensemble member {member + 1} of "
                                f"{self.members} diverged (a velocity far outside its "
                                "training range, or not finite): it is left out of the "
                                "outputs from here on", Fmi2Status.warning)
                alive &= ~diverged
            if not alive.all():
                blocks[~alive] = self._member_blocks(state)[~alive]  # frozen where it was
            state = next_state.copy()
        self.alive = alive
        self._check_envelope(features)
        return state

    def _publish(self):
        if self.members > 1:
            members = self._member_blocks(self.state)[self.alive]
            mean = members.mean(axis=0)
        else:  # one member never diverges away (the step fails instead)
            mean = self.state
        values = mean.tolist()
        self.outputs.update(zip(self.state_names, values))
        self.outputs["speed"] = math.hypot(*self.speed_components(values))
        self.outputs["in_envelope"] = 1.0 if self.inside else 0.0
        if self.members > 1:  # +inf once fewer than two members are left: it cannot say
            if len(members) > 1:  # the sample standard deviation
                deviation = members[:, self.spread_of] - mean[self.spread_of]
                spread = np.sqrt((deviation * deviation).sum(axis=0) / (len(members) - 1))
            else:
                spread = np.full(len(self.spread_of), math.inf)
            self.outputs.update(zip(self.spread_names, spread.tolist()))

    def _extra_state(self):
        # The actuator settings in effect (set when initialisation ended), not the values set
        # since: a restored state runs on as it ran when saved.
        return {"inside": self.inside, "actuators": self.actuators.tolist(),
                "alive": self.alive.tolist()}

    def _restore_extra_state(self, saved):
        self.inside = bool(saved["inside"])
        self.alive = np.array(saved["alive"], dtype=bool)
        self.actuators = np.array(saved["actuators"], dtype=float).reshape(-1)
