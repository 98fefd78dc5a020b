"""Standard manoeuvres as data, and the small controllers that fly them (IMO MSC.137(76), ITTC).

A scenario states the approach (shaft speed, water depth, initial velocities: all 0 means the
plant's straight-line equilibrium, anything else a start exactly there, e.g. a recorded start
state) and what the rudder does. Angles are in degrees here, because these are
user-facing; the controllers emit rudder commands in rad with the project sign (positive turns to
starboard). Controllers run in the harness between communication steps: they see the FMU's
outputs after each step and set the rudder command for the next one.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

from vesselfmu.plants import ConfigurationError

from .cosim import SURFACE_VESSEL_INPUTS, SURFACE_VESSEL_OUTPUTS

# What every rudder manoeuvre needs of an FMU: (inputs, outputs).
SURFACE_VESSEL_INTERFACE = (SURFACE_VESSEL_INPUTS, SURFACE_VESSEL_OUTPUTS)
SIDES = ("starboard", "port")
DEEP_WATER = 1000.0


def _side_sign(side: str) -> float:
    if side not in SIDES:
        raise ConfigurationError(f"unknown side '{side}'; allowed: {', '.join(SIDES)}")
    return 1.0 if side == "starboard" else -1.0


def _positive(name: str, value: float, unit: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigurationError(f"{name} must be a finite number > 0 {unit}, got {value!r}")


def check_turn(turn) -> None:
    """Validate a turning circle's ``side``, ``heading_change`` [deg] and ``max_duration`` [s]."""
    _side_sign(turn.side)
    _positive("max_duration", turn.max_duration, "s")
    if not turn.heading_change >= 360.0:
        raise ConfigurationError("heading_change must be at least 360 deg (steady turn "
                                 f"measured over a full circle), got {turn.heading_change}")


def check_executes(executes) -> None:
    """A zig-zag needs an integer number of orders, at least three (two overshoots)."""
    if not (isinstance(executes, int) and executes >= 3):
        raise ConfigurationError(f"executes must be an integer >= 3 (first and second "
                                 f"overshoot need three), got {executes!r}")


def start_velocity_values(approach) -> dict:
    """The initial-condition values of a surface vessel's ``approach`` (its
    ``initial_surge_speed``, ``initial_sway_speed`` [m/s], ``initial_yaw_rate`` [rad/s]): all 0
    starts on the straight-line equilibrium (``start_on_equilibrium`` true), anything else
    exactly at those velocities (false)."""
    velocities = {name: float(getattr(approach, name)) for name in
                  ("initial_surge_speed", "initial_sway_speed", "initial_yaw_rate")}
    for name, value in velocities.items():
        if not math.isfinite(value):
            raise ConfigurationError(f"{name} must be a finite number, got {value!r}")
    return {"start_on_equilibrium": not any(velocities.values()), **velocities}


@dataclass(frozen=True)
class Approach:
    """Steady straight approach: shaft speed [rpm], water depth [m], and the initial surge and
    sway speeds [m/s] and yaw rate [rad/s] (all 0: on the equilibrium; see
    :func:`start_velocity_values`)."""

    shaft_speed: float = 80.0
    water_depth: float = DEEP_WATER
    initial_surge_speed: float = 0.0
    initial_sway_speed: float = 0.0
    initial_yaw_rate: float = 0.0

    def __post_init__(self):
        _positive("water_depth", self.water_depth, "m")
        if not (math.isfinite(self.shaft_speed) and self.shaft_speed >= 0):
            raise ConfigurationError(f"shaft_speed must be a finite number >= 0 rpm, got "
                                     f"{self.shaft_speed!r}")
        if not (math.isfinite(self.initial_surge_speed) and self.initial_surge_speed >= 0):
            raise ConfigurationError("initial_surge_speed must be >= 0 m/s (0: equilibrium), got "
                                     f"{self.initial_surge_speed!r}")
        start_velocity_values(self)

    def start_values(self) -> dict:
        """Values set before initialisation ends: the approach, rudder amidships."""
        return {**start_velocity_values(self), "shaft_speed_command": self.shaft_speed,
                "water_depth": self.water_depth, "rudder_command": 0.0}


@dataclass(frozen=True)
class TurningCircle:
    """Constant rudder to one side until the heading has changed by ``heading_change`` [deg].

    540 deg by default: the last full circle then lies in the steady turn.
    """

    rudder: float = 35.0
    side: str = "starboard"
    heading_change: float = 540.0
    max_duration: float = 4000.0
    approach: Approach = field(default_factory=Approach)

    kind = "turning_circle"
    interface = SURFACE_VESSEL_INTERFACE

    def __post_init__(self):
        check_turn(self)
        _positive("rudder", self.rudder, "deg")

    @property
    def side_sign(self) -> float:
        """+1 for a turn to starboard, -1 to port."""
        return _side_sign(self.side)

    @property
    def name(self) -> str:
        return f"turn{self.rudder:g}_{self.side}"

    def controller(self) -> "RudderController":
        return ConstantRudder(self.side_sign * math.radians(self.rudder),
                              math.radians(self.heading_change))


@dataclass(frozen=True)
class ZigZag:
    """Zig-zag ``rudder``/``heading`` [deg/deg] with ``executes`` rudder orders.

    First execute (time zero): rudder to ``side``; each time the heading deviation reaches
    ``heading`` on the side the ship is turning to, the rudder is reversed.
    """

    rudder: float = 10.0
    heading: float = 10.0
    side: str = "starboard"
    executes: int = 5
    max_duration: float = 4000.0
    approach: Approach = field(default_factory=Approach)

    kind = "zigzag"
    interface = SURFACE_VESSEL_INTERFACE

    def __post_init__(self):
        _side_sign(self.side)
        _positive("rudder", self.rudder, "deg")
        _positive("heading", self.heading, "deg")
        _positive("max_duration", self.max_duration, "s")
        check_executes(self.executes)

    @property
    def side_sign(self) -> float:
        """+1 when the first execute is to starboard, -1 to port."""
        return _side_sign(self.side)

    @property
    def name(self) -> str:
        return f"zigzag{self.rudder:g}_{self.heading:g}_{self.side}"

    def controller(self) -> "RudderController":
        return ZigZagRudder(math.radians(self.rudder), math.radians(self.heading),
                            self.side_sign, self.executes)


@dataclass(frozen=True)
class StraightRun:
    """Rudder amidships for ``duration`` seconds."""

    duration: float = 600.0
    approach: Approach = field(default_factory=Approach)

    kind = "straight"
    interface = SURFACE_VESSEL_INTERFACE

    def __post_init__(self):
        _positive("duration", self.duration, "s")

    @property
    def max_duration(self) -> float:
        return self.duration

    @property
    def name(self) -> str:
        return "straight"

    def controller(self) -> "RudderController":
        return ConstantRudder(0.0, math.inf)


class Channel(NamedTuple):
    """What a steering controller sets and watches: its input, the angle and that angle's rate."""

    command: str
    angle: str
    rate: str


HEADING = Channel("rudder_command", "psi", "r")


class Controller(ABC):
    """Chooses the FMU inputs for the next step from the time and the outputs so far.

    ``executes`` records (time [s], order) of every steering order; ``finished`` tells the
    harness that the manoeuvre is complete.
    """

    def __init__(self):
        self.executes: list[tuple[float, float]] = []
        self.finished = False

    @abstractmethod
    def inputs(self, time: float, outputs: dict) -> dict:
        """The inputs to set (name -> value) for the step from ``time`` [s]; only changes."""


class RudderController(Controller):
    """Gives the rudder command [rad] for the next step from the time and the outputs so far.

    ``executes`` records (time [s], rudder command [rad]) of every rudder order. ``channel``
    names the steering input and the angle watched: the rudder and heading by default; a thrust
    deflection and the heading or pitch angle for vehicles steered by thrust.
    """

    def __init__(self, channel: Channel = HEADING):
        super().__init__()
        self.channel = channel
        self.initial_angle = None

    def inputs(self, time: float, outputs: dict) -> dict:
        """The harness's call: the input to set for the next step from the FMU's outputs."""
        angle, rate = outputs[self.channel.angle], outputs[self.channel.rate]
        if self.initial_angle is None:
            self.initial_angle = angle
        return {self.channel.command: self.command(time, angle - self.initial_angle, rate)}

    @abstractmethod
    def command(self, time: float, heading_change: float, yaw_rate: float) -> float:
        """Rudder command [rad] given time [s], heading change [rad] and yaw rate [rad/s]."""


class ConstantRudder(RudderController):
    """One rudder order at time zero; finished once |heading change| reaches ``stop_change``."""

    def __init__(self, rudder: float, stop_change: float, channel: Channel = HEADING):
        super().__init__(channel)
        self.rudder = rudder
        self.stop_change = stop_change

    def command(self, time, heading_change, yaw_rate):
        if not self.executes:
            self.executes.append((time, self.rudder))
        if abs(heading_change) >= self.stop_change:
            self.finished = True
        return self.rudder


class ZigZagRudder(RudderController):
    """Heading-triggered rudder reversals; finished at the heading extremum after the last order."""

    def __init__(self, rudder: float, trigger: float, first_sign: float, executes: int,
                 channel: Channel = HEADING):
        super().__init__(channel)
        self.rudder = rudder
        self.trigger = trigger
        self.sign = first_sign
        self.total = executes

    def command(self, time, heading_change, yaw_rate):
        if not self.executes:
            self.executes.append((time, self.sign * self.rudder))
        elif len(self.executes) < self.total:
            if self.sign * heading_change >= self.trigger:
                self.sign = -self.sign
                self.executes.append((time, self.sign * self.rudder))
        elif self.sign * yaw_rate > 0.0:
            # After the last order the heading extremum is where yaw rate turns to the rudder side.
            self.finished = True
        return self.sign * self.rudder


class ReplayInputs(Controller):
    """Gives back a recorded input history (name -> values), one row per communication step."""

    def __init__(self, inputs: dict, step: float, executes):
        super().__init__()
        self.recorded = inputs
        self.length = len(next(iter(inputs.values())))
        self.step = step
        self.recorded_executes = list(executes)

    def inputs(self, time, outputs):
        index = min(int(round(time / self.step)), self.length - 1)
        if index == 0:
            self.executes = list(self.recorded_executes)
        if index >= self.length - 1:
            self.finished = True
        return {name: values[index] for name, values in self.recorded.items()}


@dataclass(frozen=True)
class Replay:
    """Another run's inputs replayed open loop, from a given approach.

    The surrogate-versus-plant replay mode: the surrogate FMU is fed exactly the plant's input
    history (rudder, shaft speed and depth of a ship; thruster commands and current of the USV;
    thrust and deflections of the AUV) and starts at the plant's speed. ``inputs`` maps each
    input name to its values per communication step.
    """

    original: object
    inputs: dict
    step: float
    executes: tuple
    approach: object

    @property
    def interface(self) -> tuple:
        return tuple(self.inputs), self.original.interface[1]

    @property
    def kind(self) -> str:
        return self.original.kind

    @property
    def name(self) -> str:
        return self.original.name

    @property
    def max_duration(self) -> float:
        return (len(next(iter(self.inputs.values()))) - 1) * self.step

    def __getattr__(self, attribute):  # rudder, heading, side, side_sign of the original
        if attribute == "original" or attribute.startswith("__"):  # not set yet (unpickling)
            raise AttributeError(attribute)
        return getattr(self.original, attribute)

    def controller(self) -> Controller:
        return ReplayInputs(self.inputs, self.step, self.executes)
