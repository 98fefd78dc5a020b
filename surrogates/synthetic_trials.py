"""Synthetic recorded trials: free-running model-ship runs as a logger on board would record them.

No measured data ship with vesselfmu, so identification from noisy "measured" data is tested on
runs generated here: the KVLCC2 7 m model (:mod:`plants.kvlcc2`) in wind (:mod:`plants.wind`),
with the astern branch of its propeller model, logged at 10 Hz with sensor noise and frozen
GNSS fixes. What a folder written by :func:`make_trials` holds:

* ``random_01.csv`` ... (role "training"): random manoeuvres of 200-400 s from a straight
  approach: rudder levels to both sides (a fifth hard over, holds of 3-12 s, a fifth of them
  15-45 s: steady turns), ahead shaft levels
  of 400-1000 rpm (holds of 20-60 s) and astern segments (-300 to -700 rpm, held until the model
  has slowed to 0.35-0.6 m/s, never to a stop: the MMG model is for ahead motion);
* ``zigzag10_10_starboard.csv`` ... ``turn35_port.csv`` (role "test"): the zig-zags 10/10 and
  20/20 and the 35 deg turning circles of :mod:`validation.scenarios` to both sides, at the
  approach shaft speed, time zero at the first rudder order;
* ``vessel.toml``: the vessel (particulars and actuator limits, SI units);
* ``trials.json``: the manifest: settings and, per run, its file, role, manoeuvre, side, true
  mean wind, astern share, frozen stretches and, for test runs, the IMO indices of
  :mod:`validation.metrics` on the noise-free trajectory.

Physics: the KVLCC2 equations (:func:`plants.kvlcc2.mmg_forces`,
:func:`plants.kvlcc2.motion_rates`) with the wind force added, integrated by RK4 at
:data:`INTEGRATION_STEP`; the true wind is held over each integration step and the apparent wind
recomputed from u, v, psi at every stage. Each run has its own true wind: mean speed uniform in
0-4 m/s (large on a 7 m hull, as in real model tests), direction uniform, with slow gusts
(first-order filtered noise on speed and direction, :class:`Gusts`). The rudder follows the
plant's servo; the shaft the plant's first-order lag, but its command may be negative (the plant
FMU keeps it at 0..limit). Every run starts on the straight-line equilibrium at the approach
shaft speed (in its mean wind: the apparent wind includes the model's own motion, so even calm
air adds a drag of about 1 % of the resistance) and is first held straight by a heading
autopilot for :data:`APPROACH_TIME` seconds in its wind (not logged), which settles drift and
rudder trim.

Measurement (:class:`SensorNoise`): Gaussian noise on every logged channel; a few frozen GNSS
stretches per run (0.5-3 s) in which x, y and psi repeat the last fix exactly; heading wrapped
to [0, 2 pi); wind as an on-board anemometer measures it (apparent), or the true wind. Every
random draw comes from its own stream of (seed, run, purpose), so a run's manoeuvre does not
depend on whether wind or noise is on, nor on how many training runs are asked for.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from vesselfmu import version
from vesselfmu.plants import ConfigurationError, PlantDomainError, get_plant
from vesselfmu.plants.actuators import clip, rudder_rate
from vesselfmu.plants.atomic import OutputKind, atomic_directory, check_output
from vesselfmu.plants.integrators import rk4_step
from vesselfmu.plants.kvlcc2 import (KVLCC2Parameters, mmg_forces, motion_rates,
                                     straight_line_speed)
from vesselfmu.plants.surface import bisect_root
from vesselfmu.plants.wind import KVLCC2_MODEL_WINDAGE, Windage, apparent_wind, wind_forces
from vesselfmu.validation import metrics
from vesselfmu.validation.cosim import SimulationError
from vesselfmu.validation.campaign import manoeuvre
from vesselfmu.validation.scenarios import Approach

DEG = math.pi / 180.0
TRIALS_OUTPUT = OutputKind("synthetic trials folder", folder="trials")
SUPPORTED_PLANTS = ("kvlcc2",)
DEEP_WATER = 1000.0  # m, the depth simulated and logged
INTEGRATION_STEP = 0.02  # s, the largest RK4 step
APPROACH_TIME = 30.0  # s of straight approach under the autopilot before a run is logged
DEFAULT_TRAINING_RUNS = 8
MAXIMUM_TRAINING_RUNS = 99
SAMPLE_TIME_RANGE = (0.01, 1.0)  # s
MAXIMUM_MEAN_WIND = 4.0  # m/s
LONGEST_TEST_RUN = 600.0  # s: a test manoeuvre of the 7 m model ends well before
TRIAL_COLUMNS = ("time", "u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed",
                 "water_depth")
APPARENT_WIND_COLUMNS = ("apparent_wind_speed", "apparent_wind_angle")
TRUE_WIND_COLUMNS = ("wind_speed", "wind_direction")
UNITS = {"time": "s", "u": "m/s", "v": "m/s", "r": "rad/s", "x": "m", "y": "m", "psi": "rad",
         "rudder_angle": "rad", "shaft_speed": "rpm", "water_depth": "m",
         "apparent_wind_speed": "m/s", "apparent_wind_angle": "rad", "wind_speed": "m/s",
         "wind_direction": "rad"}
TEST_MANOEUVRES = ("zigzag10_10", "zigzag20_20", "turn35")
SIDES = ("starboard", "port")


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the Gaussian sensor noise (SI units; model-test magnitudes)."""

    u: float = 0.01                     # m/s
    v: float = 0.01                     # m/s
    r: float = 0.2 * DEG                # rad/s
    psi: float = 0.1 * DEG              # rad
    position: float = 0.02              # m, x and y
    rudder_angle: float = 0.2 * DEG     # rad
    shaft_speed: float = 2.0            # rpm
    wind_speed: float = 0.1             # m/s, apparent or true
    wind_angle: float = 2.0 * DEG       # rad, apparent angle or true direction
    frozen_stretches: tuple[int, int] = (2, 5)        # per run, inclusive
    frozen_duration: tuple[float, float] = (0.5, 3.0)  # s


@dataclass(frozen=True)
class Gusts:
    """Slow gusts: first-order (Ornstein-Uhlenbeck) noise of ``time_constant`` seconds, of
    standard deviation ``relative_speed`` times the mean speed and ``direction`` [rad]."""

    relative_speed: float = 0.10
    direction: float = 5.0 * DEG
    time_constant: float = 10.0  # s


SENSOR_NOISE = SensorNoise()
GUSTS = Gusts()


# --------------------------------------------------------------------------- physics
def wind_derivatives(state, commands, wind, p: KVLCC2Parameters,
                     windage: Windage = KVLCC2_MODEL_WINDAGE) -> np.ndarray:
    """Rate of the KVLCC2 state [u, v, r, x, y, psi, rudder_angle, shaft_speed] (SI, rpm/s) with
    the wind force of :func:`plants.wind.wind_forces` added to the MMG forces.

    ``commands`` = (rudder command [rad], shaft speed command [rpm], which may be negative: the
    astern branch of :func:`plants.kvlcc2.mmg_forces`); ``wind`` = (true wind speed [m/s], the
    direction it comes from [rad, clockwise from north]), held over the step. The equations of
    motion are those of :func:`plants.kvlcc2.derivatives`; the rudder follows the plant's servo
    and the shaft its first-order lag, saturated at +-shaft_speed_limit.
    """
    u, v, r, _x, _y, psi, rudder_angle, shaft_speed = np.asarray(state, dtype=float).tolist()
    rudder_command, shaft_command = commands
    hull = mmg_forces(u, v, r, rudder_angle, shaft_speed, p)
    air = wind_forces(*apparent_wind(wind[0], wind[1], u, v, psi), windage)
    return np.array(motion_rates(u, v, r, psi, [a + b for a, b in zip(hull, air)], p) + [
        rudder_rate(rudder_command, rudder_angle, p.rudder_limit, p.rudder_rate_limit,
                    p.rudder_time_constant),
        (clip(shaft_command, p.shaft_speed_limit) - shaft_speed) / p.shaft_time_constant])


def gusty_wind(rng: np.random.Generator, mean_speed: float, mean_direction: float, steps: int,
               step: float, gusts: Gusts = GUSTS) -> np.ndarray:
    """(steps, 2): true wind speed [m/s] and direction [rad, from, clockwise from north] at
    each of ``steps`` integration steps of ``step`` seconds: the means plus stationary
    first-order noise (exact discretisation, started in its stationary distribution)."""
    from scipy.signal import lfilter  # here: scipy.signal takes ~1 s to import

    decay = math.exp(-step / gusts.time_constant)
    innovation = math.sqrt(1.0 - decay * decay)
    shocks = rng.standard_normal((steps, 2))
    # noise[k] = decay noise[k - 1] + innovation shocks[k], noise[0] = shocks[0]
    noise = lfilter([innovation], [1.0, -decay], shocks, axis=0,
                    zi=(1.0 - innovation) * shocks[:1])[0]
    speed = np.abs(mean_speed * (1.0 + gusts.relative_speed * noise[:, 0]))
    return np.column_stack([speed, (mean_direction + gusts.direction * noise[:, 1])
                            % (2.0 * math.pi)])


def substeps(sample_time: float) -> int:
    """RK4 steps per sample: the fewest equal steps no longer than :data:`INTEGRATION_STEP`."""
    return max(1, math.ceil(sample_time / INTEGRATION_STEP * (1.0 - 1e-9)))


def fly(commands: Callable, start: np.ndarray, samples: int, sample_time: float,
        wind: np.ndarray, p: KVLCC2Parameters,
        windage: Windage = KVLCC2_MODEL_WINDAGE) -> tuple[np.ndarray, np.ndarray]:
    """Free run of at most ``samples`` samples: (states (n, 8), command rows (n, 2)).

    ``commands(time, state) -> (rudder command [rad], shaft command [rpm])`` is asked at each
    sample time t_k = k * sample_time (None ends the run there, that sample included) and
    held until the next; ``wind`` has one row (speed, direction) per integration step
    (:func:`substeps` per sample). Row k of the states is the state at t_k.
    """
    count = substeps(sample_time)
    h = sample_time / count

    def rate(state, held_inputs, params):
        return wind_derivatives(state, held_inputs[0], held_inputs[1], params, windage)

    states = np.empty((samples, 8))
    applied = np.empty((samples, 2))
    state = np.asarray(start, dtype=float)
    n = samples
    for k in range(samples):
        states[k] = state
        held = commands(k * sample_time, state)
        if held is None:
            n = k + 1
            applied[k] = applied[k - 1] if k else (0.0, state[7])
            break
        applied[k] = held
        if k + 1 == samples:
            break
        for j in range(count):  # the true wind held over each integration step
            state = rk4_step(rate, state, (held, wind[k * count + j]), p, h)
    return states[:n], applied[:n]


# --------------------------------------------------------------------------- manoeuvres
class HeadingAutopilot:
    """Holds the heading of its first call (the approach): rudder command from a PID law on the
    heading error, the integral taking out the trim a steady wind needs (its share limited to
    the rudder ``limit``); the shaft command is held."""

    def __init__(self, shaft_speed: float, gain: float = 3.0, damping: float = 10.0,
                 integral: float = 0.2, limit: float = 15.0 * DEG):
        self.shaft_speed, self.limit = shaft_speed, limit
        self.gain, self.damping, self.integral = gain, damping, integral
        self.heading, self.time, self.trim = None, 0.0, 0.0

    def __call__(self, time, state):
        if self.heading is None:
            self.heading, self.time = state[5], time
        error = state[5] - self.heading
        self.trim = clip(self.trim - self.integral * error * (time - self.time), self.limit)
        self.time = time
        rudder = self.trim - self.gain * error - self.damping * state[2]
        return clip(rudder, self.limit), self.shaft_speed


class ScenarioPilot:
    """A manoeuvre of :mod:`validation.scenarios` (its controller sees psi and r) at a held
    shaft speed; ends when the controller has finished."""

    def __init__(self, scenario, shaft_speed: float):
        self.controller = scenario.controller()
        self.shaft_speed = shaft_speed
        self.rudder = 0.0

    def __call__(self, time, state):
        if self.controller.finished:
            return None
        changes = self.controller.inputs(time, {"psi": state[5], "r": state[2]})
        self.rudder = changes.get("rudder_command", self.rudder)
        return self.rudder, self.shaft_speed


class RandomManoeuvre:
    """The random programme of a training run (module docstring): rudder levels drawn in
    advance; the shaft alternates ahead holds with astern segments, which start only above
    :attr:`ASTERN_START_SPEED` and while the run has spent less than :attr:`ASTERN_SHARE` of
    its duration astern (the first as soon as it may), and end when u falls below their drawn
    end speed (or after :attr:`ASTERN_LONGEST` seconds)."""

    AHEAD = (400.0, 1000.0)            # rpm
    RESTART = (600.0, 1000.0)          # rpm, ahead again after an astern segment
    ASTERN = (-700.0, -300.0)          # rpm
    ASTERN_END_SPEED = (0.35, 0.6)     # m/s
    ASTERN_START_SPEED = 0.7           # m/s
    ASTERN_PROBABILITY = 0.5
    ASTERN_LONGEST = 45.0              # s
    ASTERN_SHARE = 0.2
    SHAFT_HOLD = (20.0, 60.0)          # s
    RUDDER_HOLD = (3.0, 12.0)          # s
    # A fraction of the levels held long enough for a steady turn (several L/U): the random
    # runs then cover the drift, yaw rate and speed loss of a turning circle.
    LONG_HOLD, LONG_FRACTION = (15.0, 45.0), 0.2  # s, fraction of the rudder levels
    HARD_OVER, AMIDSHIPS, REVERSAL = 0.2, 0.1, 0.75  # fractions of the rudder levels

    def __init__(self, rng: np.random.Generator, duration: float, approach_shaft: float,
                 rudder_limit: float):
        self.rng = rng
        side = float(rng.choice((-1.0, 1.0)))
        self.rudder_times, self.rudder_levels = [0.0], [0.0]
        time = rng.uniform(5.0, 15.0)  # straight at first
        while time < duration:
            side = -side if rng.random() < self.REVERSAL else side
            draw = rng.random()
            level = (rudder_limit if draw < self.HARD_OVER
                     else 0.0 if draw < self.HARD_OVER + self.AMIDSHIPS
                     else rng.uniform(2.0 * DEG, rudder_limit))
            self.rudder_times.append(time)
            self.rudder_levels.append(side * level)
            time += rng.uniform(*(self.LONG_HOLD if rng.random() < self.LONG_FRACTION
                                  else self.RUDDER_HOLD))
        self.shaft = approach_shaft
        self.shaft_until = rng.uniform(*self.SHAFT_HOLD)
        self.astern_since = None
        self.astern_time, self.duration = 0.0, duration
        self.end_speed = 0.0

    def __call__(self, time, state):
        index = int(np.searchsorted(self.rudder_times, time, side="right")) - 1
        u, rng = state[0], self.rng
        if self.astern_since is not None:
            if u < self.end_speed or time - self.astern_since > self.ASTERN_LONGEST:
                self.astern_time += time - self.astern_since
                self.astern_since = None
                self.shaft = rng.uniform(*self.RESTART)
                self.shaft_until = time + rng.uniform(*self.SHAFT_HOLD)
        elif time >= self.shaft_until:
            first = self.astern_time == 0.0  # every run has an astern segment
            if ((first or rng.random() < self.ASTERN_PROBABILITY) and u > self.ASTERN_START_SPEED
                    and self.astern_time < self.ASTERN_SHARE * self.duration):
                self.astern_since = time
                self.shaft = rng.uniform(*self.ASTERN)
                self.end_speed = rng.uniform(*self.ASTERN_END_SPEED)
            else:
                self.shaft = rng.uniform(*self.AHEAD)
                self.shaft_until = time + rng.uniform(*self.SHAFT_HOLD)
        return self.rudder_levels[index], self.shaft


# --------------------------------------------------------------------------- runs
@dataclass
class Run:
    """One noise-free run: its file, role, manoeuvre, side, states (n, 8) at the samples, the
    true wind (n, 2) at the samples, its mean wind, the rudder orders of a scenario and the
    IMO indices of a test run."""

    file: str
    role: str
    manoeuvre: str
    side: str | None
    states: np.ndarray
    wind: np.ndarray
    mean_wind: tuple[float, float]
    executes: list = field(default_factory=list)
    reference: dict | None = None


def _streams(seed: int, role: int, index: int):
    """Independent generators for a run's manoeuvre, wind and measurement."""
    return tuple(np.random.default_rng([seed, role, index, purpose]) for purpose in range(3))


def straight_start(p: KVLCC2Parameters, shaft: float, heading: float, wind=(0.0, 0.0),
                   windage: Windage = KVLCC2_MODEL_WINDAGE) -> np.ndarray:
    """The straight approach at ``shaft`` rpm in deep water, heading ``heading`` [rad], rudder
    amidships, v = r = 0: the surge speed at which the MMG force and the wind's X balance for
    the true ``wind`` (speed [m/s], direction [rad]; calm air still gives the drag of the
    model's own motion). The wind's side force and moment are left to the approach autopilot."""
    def surge(u):
        return (mmg_forces(u, 0.0, 0.0, 0.0, shaft, p)[0]
                + wind_forces(*apparent_wind(wind[0], wind[1], u, 0.0, heading), windage)[0])
    speed = bisect_root(surge, 1e-6, 2.0 * straight_line_speed(shaft, DEEP_WATER, p),
                        f"no straight approach at {shaft:g} rpm in this wind")
    return np.array([speed, 0.0, 0.0, 0.0, 0.0, heading, 0.0, shaft])


def _simulate(pilot, rng_wind, heading_rng, duration: float, sample_time: float,
              p: KVLCC2Parameters, shaft: float, wind: bool):
    """The approach (not logged) and then ``pilot`` for at most ``duration`` seconds: (states,
    true wind at the samples, mean wind)."""
    mean = ((rng_wind.uniform(0.0, MAXIMUM_MEAN_WIND), rng_wind.uniform(0.0, 2.0 * math.pi))
            if wind else (0.0, 0.0))
    approach = int(round(APPROACH_TIME / sample_time))
    samples = int(round(duration / sample_time)) + 1
    count = substeps(sample_time)
    history = gusty_wind(rng_wind, mean[0], mean[1], (approach + samples) * count,
                         sample_time / count)
    start = straight_start(p, shaft, heading_rng.uniform(0.0, 2.0 * math.pi), mean)
    try:
        settled, _ = fly(HeadingAutopilot(shaft), start, approach + 1, sample_time, history, p)
        states, _ = fly(pilot, settled[-1], samples, sample_time, history[approach * count:], p)
    except PlantDomainError as error:  # the programme keeps u > 0: a generator fault
        raise SimulationError(f"a synthetic run left the model's domain: {error}") from None
    return states, history[approach * count::count][:len(states)], mean


def _series(states: np.ndarray, sample_time: float) -> np.ndarray:
    """The record array :mod:`validation.metrics` reads: time, x, y, psi, r, speed."""
    return np.rec.fromarrays([np.arange(len(states)) * sample_time, states[:, 3], states[:, 4],
                              states[:, 5], states[:, 2], np.hypot(states[:, 0], states[:, 1])],
                             names="time,x,y,psi,r,speed")


def _reference(scenario, states, executes, sample_time: float, length: float) -> dict:
    """The IMO indices of a test run on its noise-free trajectory."""
    series = _series(states, sample_time)
    if scenario.kind == "turning_circle":
        return metrics.turning_circle_metrics(series, length, scenario.side_sign)
    values = metrics.zigzag_metrics(series, executes, scenario.heading, scenario.side_sign)
    return {k: v for k, v in values.items() if k != "execute_times"}


def training_run(index: int, seed: int, sample_time: float, wind: bool,
                 p: KVLCC2Parameters, shaft: float) -> Run:
    """Random run ``index`` (1, 2, ...): 200-400 s (module docstring)."""
    rng, rng_wind, _ = _streams(seed, 0, index)
    duration = rng.uniform(200.0, 400.0)
    pilot = RandomManoeuvre(rng, duration, shaft, p.rudder_limit)
    states, true_wind, mean = _simulate(pilot, rng_wind, rng, duration, sample_time, p, shaft,
                                        wind)
    return Run(f"random_{index:02d}.csv", "training", "random", None, states, true_wind, mean)


def held_out_run(index: int, name: str, side: str, seed: int, sample_time: float, wind: bool,
                 p: KVLCC2Parameters, shaft: float) -> Run:
    """Held-out run ``index``: manoeuvre ``name`` (:data:`TEST_MANOEUVRES`) to ``side``."""
    rng, rng_wind, _ = _streams(seed, 1, index)
    scenario = manoeuvre(name, side, Approach(shaft_speed=shaft, water_depth=DEEP_WATER))
    pilot = ScenarioPilot(scenario, shaft)
    states, true_wind, mean = _simulate(pilot, rng_wind, rng, LONGEST_TEST_RUN, sample_time, p,
                                        shaft, wind)
    if not pilot.controller.finished:
        raise SimulationError(f"{scenario.name} did not finish within {LONGEST_TEST_RUN:g} s")
    executes = [(float(t), float(order)) for t, order in pilot.controller.executes]
    return Run(f"{scenario.name}.csv", "test", name, side, states, true_wind, mean, executes,
               _reference(scenario, states, executes, sample_time, p.length))


# --------------------------------------------------------------------------- measurement
def _frozen_stretches(rng, samples: int, sample_time: float, noise: SensorNoise):
    """Sorted (first sample, count) of frozen GNSS fixes, at least one live fix before each."""
    stretches = []
    wanted = int(rng.integers(noise.frozen_stretches[0], noise.frozen_stretches[1] + 1))
    for _ in range(20 * wanted):
        if len(stretches) == wanted:
            break
        count = max(1, int(round(rng.uniform(*noise.frozen_duration) / sample_time)))
        if count + 2 > samples:
            break
        first = int(rng.integers(1, samples - count + 1))
        if all(first + count < a or a + c < first for a, c in stretches):
            stretches.append((first, count))
    return sorted(stretches)


def measure(run: Run, rng: np.random.Generator, sample_time: float, noisy: bool,
            true_wind: bool, noise: SensorNoise = SENSOR_NOISE):
    """(columns by name, frozen stretches) of the logged run: noise, frozen fixes, wrapped
    heading, the anemometer's apparent wind (or the true wind)."""
    states, n = run.states, len(run.states)
    u, v, psi = states[:, 0], states[:, 1], states[:, 5]
    if true_wind:
        names = TRUE_WIND_COLUMNS
        wind_speed, wind_angle = run.wind[:, 0].copy(), run.wind[:, 1].copy()
    else:
        names = APPARENT_WIND_COLUMNS
        apparent = np.array([apparent_wind(s, d, a, b, c) for (s, d), a, b, c
                             in zip(run.wind, u, v, psi)]).reshape(n, 2)
        wind_speed, wind_angle = apparent[:, 0], apparent[:, 1]
    columns = {"time": np.arange(n) * sample_time, "u": u.copy(), "v": v.copy(),
               "r": states[:, 2].copy(), "x": states[:, 3].copy(), "y": states[:, 4].copy(),
               "psi": psi.copy(), "rudder_angle": states[:, 6].copy(),
               "shaft_speed": states[:, 7].copy(), "water_depth": np.full(n, DEEP_WATER),
               names[0]: wind_speed, names[1]: wind_angle}
    stretches = []
    if noisy:
        sigma = {"u": noise.u, "v": noise.v, "r": noise.r, "x": noise.position,
                 "y": noise.position, "psi": noise.psi, "rudder_angle": noise.rudder_angle,
                 "shaft_speed": noise.shaft_speed, names[0]: noise.wind_speed,
                 names[1]: noise.wind_angle}
        for name, std in sigma.items():
            columns[name] = columns[name] + std * rng.standard_normal(n)
        columns[names[0]] = np.abs(columns[names[0]])
        stretches = _frozen_stretches(rng, n, sample_time, noise)
        for first, count in stretches:
            for name in ("x", "y", "psi"):
                columns[name][first:first + count] = columns[name][first - 1]
    columns["psi"] = np.mod(columns["psi"], 2.0 * math.pi)
    if true_wind:
        columns[names[1]] = np.mod(columns[names[1]], 2.0 * math.pi)
    else:
        columns[names[1]] = np.angle(np.exp(1j * columns[names[1]]))
    return columns, stretches


def csv_text(columns: dict) -> str:
    """The CSV of a logged run: header first, 10 significant digits."""
    names = list(columns)
    table = np.column_stack([columns[name] for name in names])
    buffer = io.StringIO()
    buffer.write(",".join(names) + "\n")
    for row in table:
        buffer.write(",".join(format(float(value), ".10g") for value in row) + "\n")
    return buffer.getvalue()


def vessel_toml(p: KVLCC2Parameters, name: str, title: str) -> str:
    """``vessel.toml``: the vessel the trials were run with (SI units, shaft speeds in rpm)."""
    lines = [
        f"# {title}: the vessel of these synthetic trials (vesselfmu make-trials).",
        "# SI units; shaft speeds in rpm. The recorded rudder angle and shaft speed are the",
        "# actuator states: a rate-limited rudder servo with a lag, a first-order shaft lag.",
        "# shaft_speed_min: the model's motor is assumed to reverse up to the same speed.",
        f'name = "{name}"',
        f"length = {p.length!r}",
        f"draft = {p.draft!r}",
        f"beam = {p.beam!r}",
        f"rudder_limit = {p.rudder_limit!r}",
        f"rudder_rate_limit = {p.rudder_rate_limit!r}",
        f"rudder_time_constant = {p.rudder_time_constant!r}",
        f"shaft_speed_min = {-p.shaft_speed_limit!r}",
        f"shaft_speed_max = {p.shaft_speed_limit!r}",
        f"shaft_time_constant = {p.shaft_time_constant!r}",
        f"water_depth = {DEEP_WATER!r}",
    ]
    return "\n".join(lines) + "\n"


def _json_value(value):
    if isinstance(value, dict):
        return {str(k): _json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# --------------------------------------------------------------------------- the folder
def check_settings(plant: str, seed, training_runs, sample_time) -> None:
    """Raise :class:`ConfigurationError` naming the problem and what is allowed."""
    if plant not in SUPPORTED_PLANTS:
        raise ConfigurationError(
            f"synthetic trials cannot be made of plant '{plant}': only the KVLCC2 model's "
            "equations (a mass matrix in SI units, an astern propeller branch) take wind forces "
            "and astern thrust; allowed: " + ", ".join(SUPPORTED_PLANTS))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigurationError(f"seed (--seed) must be an integer >= 0, got {seed!r}")
    if (isinstance(training_runs, bool) or not isinstance(training_runs, (int, np.integer))
            or not 0 <= training_runs <= MAXIMUM_TRAINING_RUNS):
        raise ConfigurationError(f"training_runs (--training-runs) must be an integer from 0 to "
                                 f"{MAXIMUM_TRAINING_RUNS}, got {training_runs!r}")
    low, high = SAMPLE_TIME_RANGE
    if not (isinstance(sample_time, (int, float)) and math.isfinite(sample_time)
            and low <= sample_time <= high):
        raise ConfigurationError(f"sample_time (--sample-time) must be a number of seconds from "
                                 f"{low:g} to {high:g}, got {sample_time!r}")


def make_trials(output_dir, plant: str = "kvlcc2", seed: int = 0,
                training_runs: int = DEFAULT_TRAINING_RUNS, sample_time: float = 0.1,
                wind: bool = True, noise: bool = True, true_wind: bool = False,
                force: bool = False, progress: Callable[[float, str], None] | None = None
                ) -> list[Path]:
    """Write synthetic trials into the folder ``output_dir`` (module docstring); the paths
    written. Deterministic for a ``seed``.

    ``training_runs`` random runs and the six test runs; logged every ``sample_time`` seconds;
    ``wind`` False: calm; ``noise`` False: the true states at the samples (no sensor noise, no
    frozen fixes; heading still wrapped); ``true_wind``: the wind columns are the true wind
    (wind_speed, wind_direction) instead of the apparent wind. The folder is written atomically;
    an existing folder that is not such an output is refused unless ``force`` (then entries of
    other names are kept). ``progress(fraction, message)`` is told after each run.
    """
    check_settings(plant, seed, training_runs, sample_time)
    output = check_output(output_dir, TRIALS_OUTPUT, force)
    definition = get_plant(plant)
    p = definition.default_parameters
    shaft = definition.input_start("shaft_speed_command")
    definition.check_inputs(np.array([0.0, shaft, DEEP_WATER]), p)
    progress = progress or (lambda fraction, message: None)
    jobs = [(training_run, (i, seed, sample_time, wind, p, shaft))
            for i in range(1, training_runs + 1)]
    jobs += [(held_out_run, (i, name, side, seed, sample_time, wind, p, shaft))
             for i, (name, side) in enumerate(((n, s) for n in TEST_MANOEUVRES for s in SIDES),
                                              start=1)]
    files, entries = {}, []
    for done, (make, arguments) in enumerate(jobs, start=1):
        run = make(*arguments)
        role_code = 0 if run.role == "training" else 1
        _, _, rng_noise = _streams(seed, role_code, arguments[0])
        columns, stretches = measure(run, rng_noise, sample_time, noise, true_wind)
        files[run.file] = csv_text(columns)
        astern = float(np.mean(run.states[:, 7] < 0.0))
        entries.append({
            "file": run.file, "role": run.role, "manoeuvre": run.manoeuvre, "side": run.side,
            "samples": len(run.states), "duration_s": (len(run.states) - 1) * sample_time,
            "mean_wind_speed_m_s": run.mean_wind[0],
            "mean_wind_direction_rad": run.mean_wind[1],
            "astern_fraction": astern,
            "lowest_surge_speed_m_s": float(run.states[:, 0].min()),
            "frozen_stretches": [{"first_sample": a, "samples": c} for a, c in stretches],
            **({"rudder_orders": [{"time_s": t, "rudder_rad": o} for t, o in run.executes],
                "reference": run.reference} if run.role == "test" else {})})
        progress(done / len(jobs), f"{run.file}: {len(run.states)} samples")
    manifest = {
        "generator": "vesselfmu make-trials", "vesselfmu_version": version(),
        "plant": plant, "title": definition.title, "seed": int(seed), "vessel": "vessel.toml",
        "settings": {
            "training_runs": int(training_runs), "sample_time_s": float(sample_time),
            "integration_step_s": sample_time / substeps(sample_time), "wind": wind,
            "noise": noise, "wind_columns": "true" if true_wind else "apparent",
            "water_depth_m": DEEP_WATER, "approach_shaft_speed_rpm": shaft,
            "approach_time_s": APPROACH_TIME, "maximum_mean_wind_speed_m_s": MAXIMUM_MEAN_WIND,
            "gusts": asdict(GUSTS), "sensor_noise": asdict(SENSOR_NOISE) if noise else None,
            "windage": asdict(KVLCC2_MODEL_WINDAGE),
        },
        "columns": {name: UNITS[name] for name in TRIAL_COLUMNS
                    + (TRUE_WIND_COLUMNS if true_wind else APPARENT_WIND_COLUMNS)},
        "runs": entries,
    }
    # A name of its own: the surrogate of these trials is not the plant's (its FMU has wind
    # inputs and the trials' limits).
    files["vessel.toml"] = vessel_toml(p, f"{definition.name}-model", definition.title)
    files["trials.json"] = json.dumps(_json_value(manifest), indent=1) + "\n"
    with atomic_directory(output, TRIALS_OUTPUT, force) as folder:
        for name, text in files.items():
            (folder / name).write_text(text, encoding="utf-8")
    return [output / name for name in files]
