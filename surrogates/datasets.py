"""Identification datasets: recipes run on a plant (Python or FMU); recorded trials are read by
:mod:`surrogates.trials` into the same :class:`Dataset`.

A :class:`Dataset` holds samples at a constant sample time. Alignment, for every source: row k
is the vessel's state measured at t_k = k * sample_time (the plant's states: for the ships u, v,
r, x, y, psi, rudder_angle, shaft_speed and the water depth); for recipes, ``commands[k]`` (the
plant's inputs: rudder_command, shaft_speed_command, water_depth for the ships) is held constant
over [t_k, t_k+1). Recorded trials have no commands: a surrogate is identified from the measured
actuator states, which is all it needs (the actuator dynamics are modelled explicitly, see
:mod:`surrogates.dynamics`).

Recipes (all start where the plant starts for their first commands: the straight-line
equilibrium):

Each recipe is made for kinds of vehicle (:data:`vesselfmu.plants.KINDS`), ``seed000`` for the
tanker alone; "random" names each kind's own random excitation.

* ``seed000`` (the tanker): seed 000's experiment: rudder command A sin(omega t), A = 35 deg,
  omega = 9 deg/s, through the plant's servo (rate limit 2.33 deg/s, limit 35 deg), constant
  80 rpm, deep water (1000 m), 3000 samples at 1 s.
* ``random`` (ships): episodes of 400-1000 s, each at one shaft speed (80 rpm in three of five,
  else 30-80 rpm: about 6-16 kn) and one depth (deep in one of three, else h/T 1.15-4 with the
  shallow-water parameter T / (h - T) uniform, so h/T = 1.2 lies inside the range; changed over
  120 s ramps linear in T / (h - T)): a straight run of 150-400 s, then in one episode of
  five a hard-over turn held 300-900 s (to the steady turn) and a hard-over reversal, then
  multi-level rudder alternately to port and starboard (0-35 deg, one level in five hard over,
  holds 15-150 s). The turns' speeds and depths are stratified: every third of the speed range
  and deep, moderately and very shallow water in each three turns, and every pairing of the two
  in nine (the slowest turn loses the most speed, the shallowest the least drift). The first
  two episodes (deep, full speed) open with hard-over turns held past 540 deg to starboard and
  to port, each a run of its own from the approach equilibrium (the dataset's
  ``run_starts``): the largest drift and yaw rate the campaign reaches.
* ``prbs`` (ships): a maximum-length pseudo-random binary rudder sequence (+-20 deg, 20 s clock,
  127 clocks), constant shaft speed and depth.
* ``usv-random`` and ``auv-random`` (``random`` for twin-thruster and vectored-thrust craft):
  :func:`usv_random_commands`, :func:`auv_random_levels` (at 0.1 s).
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vesselfmu import plants
from vesselfmu.plants import SHIP, TWIN_THRUSTER, VECTORED_THRUST, ConfigurationError, Plant
from vesselfmu.plants.auv import AUV
from vesselfmu.plants.integrators import advance, simulate
from vesselfmu.plants.tanker import TANKER
from vesselfmu.plants.usv import USV

from .fmu_runner import FmuFile

STATE_NAMES = ("u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed")
STATE_UNITS = ("m/s", "m/s", "rad/s", "m", "m", "rad", "rad", "rpm")
COMMAND_NAMES = ("rudder_command", "shaft_speed_command", "water_depth")
DEEP_WATER = 1000.0
ALIGNMENT = ("row k: state at t_k = k * sample_time; commands[k] held over [t_k, t_k+1); "
             "water depth at t_k")
DEG = math.pi / 180.0


@dataclass(frozen=True)
class Dataset:
    """Samples of one or more runs at a constant ``sample_time`` [s]; see the module docstring.

    ``run_starts`` are the rows where an independent run begins (the first is 0): no training
    pair, segment or free run crosses one. ``states`` has the columns ``state_names`` (the
    imitated plant's states; the surface-vessel ones by default); ``water_depth`` is the depth
    history of a surface ship (None for craft without a depth input), ``commands`` the plant's
    inputs (None for recorded trials), ``wind`` the true wind (N, 2): speed [m/s] and the
    direction it comes from [rad, clockwise from north] (None without wind). ``state_rates``
    (N, n_states) is the plant's state rate at each sample under the commands held from it
    (units of ``states`` per second): a recipe run on the Python plant records it, because the
    simulation knows it exactly, and training then needs no difference quotients (which err by
    up to a few per cent where an actuator's rate limit or lag bends its path within a sample);
    None for recorded trials and for recipes run on an FMU.
    """

    time: np.ndarray
    states: np.ndarray
    water_depth: np.ndarray | None
    sample_time: float
    recipe: dict
    commands: np.ndarray | None = None
    alignment: str = field(default=ALIGNMENT)
    state_names: tuple[str, ...] = STATE_NAMES
    run_starts: tuple[int, ...] = (0,)
    wind: np.ndarray | None = None
    state_rates: np.ndarray | None = None

    def __post_init__(self):
        n = len(self.time)
        if n < 2:
            raise ConfigurationError(f"a dataset needs at least 2 samples, got {n}")
        starts = self.run_starts
        if not (starts and starts[0] == 0 and all(a < b for a, b in zip(starts, starts[1:]))
                and starts[-1] < n):
            raise ConfigurationError(f"run_starts must begin at 0 and increase below {n}, got "
                                     f"{starts}")
        if self.states.shape != (n, len(self.state_names)):
            raise ConfigurationError(f"states must have shape ({n}, {len(self.state_names)}) for "
                                     f"{', '.join(self.state_names)}, got {self.states.shape}")
        if self.water_depth is not None and self.water_depth.shape != (n,):
            raise ConfigurationError(f"water_depth must have shape ({n},)")
        if self.wind is not None and self.wind.shape != (n, 2):
            raise ConfigurationError(f"wind must have shape ({n}, 2): speed and direction")
        if self.state_rates is not None and self.state_rates.shape != self.states.shape:
            raise ConfigurationError(f"state_rates must have the shape of states "
                                     f"{self.states.shape}, got {self.state_rates.shape}")
        if self.commands is not None and len(self.commands) != n:
            raise ConfigurationError(f"commands must have {n} rows, got {len(self.commands)}")
        for name, values in self._arrays():
            if not np.all(np.isfinite(values)):
                raise ConfigurationError(f"{name} contains NaN or infinite values")
        if not (self.sample_time > 0 and math.isfinite(self.sample_time)):
            raise ConfigurationError(f"sample_time must be > 0 s, got {self.sample_time}")

    @property
    def recorded(self) -> bool:
        """Recorded measurements (a trial: no commands, noisy states), not a simulation."""
        return self.commands is None

    def _arrays(self):
        arrays = [("time", self.time), ("states", self.states)]
        if self.water_depth is not None:
            arrays.append(("water_depth", self.water_depth))
        if self.wind is not None:
            arrays.append(("wind", self.wind))
        if self.state_rates is not None:
            arrays.append(("state_rates", self.state_rates))
        return arrays

    def __len__(self) -> int:
        return len(self.time)

    def column(self, name: str) -> np.ndarray:
        if name == "water_depth":
            return self.water_depth
        return self.states[:, self.state_names.index(name)]

    def sha256(self) -> str:
        """Hash of the samples (time, states, depth, wind and state rates where given) and the
        sample time."""
        digest = hashlib.sha256()
        for _, array in self._arrays():
            digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
        digest.update(repr(float(self.sample_time)).encode())
        if len(self.run_starts) > 1:
            digest.update(repr(tuple(self.run_starts)).encode())
        return digest.hexdigest()

    def segment(self, start: int, stop: int) -> "Dataset":
        """Samples [start, stop) as a dataset of their own."""
        def rows(array):
            return None if array is None else array[start:stop]
        return Dataset(time=self.time[start:stop], states=self.states[start:stop],
                       water_depth=rows(self.water_depth), sample_time=self.sample_time,
                       recipe=self.recipe, commands=rows(self.commands),
                       alignment=self.alignment, state_names=self.state_names,
                       run_starts=(0,) + tuple(r - start for r in self.run_starts
                                               if start < r < stop), wind=rows(self.wind),
                       state_rates=rows(self.state_rates))

    def runs(self) -> list["Dataset"]:
        """The independent runs, each a dataset of its own."""
        edges = list(self.run_starts) + [len(self)]
        return [self.segment(a, b) for a, b in zip(edges, edges[1:])]


SPLIT_SEGMENTS, SPLIT_GAP = 20, 10
# The fewest samples split_segments takes with its defaults.
MINIMUM_SAMPLES = SPLIT_SEGMENTS * (2 * SPLIT_GAP + 2)
# The most samples a recipe may be asked for (about 5 GB of float64 training arrays).
MAXIMUM_SAMPLES = 10_000_000


def split_segments(count: int, segments: int = SPLIT_SEGMENTS, gap: int = SPLIT_GAP):
    """Contiguous index ranges for training, validation and test (80/10/10 by samples).

    The run is cut into ``segments`` equal pieces; every tenth piece (the 5th, 15th, ...) is
    validation, every tenth (the 10th, 20th, ...) test, the rest training. ``gap`` samples at each
    boundary between pieces of different splits are dropped, so no neighbouring samples are
    shared across splits. Adjacent training pieces are merged.
    """
    if count < segments * (2 * gap + 2):
        raise ConfigurationError(f"{count} samples are too few to split into {segments} "
                                 f"segments with {gap}-sample gaps: give at least "
                                 f"{segments * (2 * gap + 2)}")
    edges = np.linspace(0, count, segments + 1).astype(int)
    roles = ["validation" if i % 10 == 4 else "test" if i % 10 == 9 else "train"
             for i in range(segments)]
    ranges = {"train": [], "validation": [], "test": []}
    for i, role in enumerate(roles):
        start, stop = int(edges[i]), int(edges[i + 1])
        if i > 0 and roles[i - 1] != role:
            start += gap
        if i + 1 < segments and roles[i + 1] != role:
            stop -= gap
        if ranges[role] and ranges[role][-1][1] == start:
            ranges[role][-1] = (ranges[role][-1][0], stop)
        else:
            ranges[role].append((start, stop))
    return ranges


def split(dataset: Dataset, segments: int = SPLIT_SEGMENTS,
          gap: int = SPLIT_GAP) -> dict[str, list[Dataset]]:
    """The dataset's training, validation and test segments (see :func:`split_segments`), each
    cut where a run starts (pieces of fewer than 2 samples dropped)."""
    return {role: [run for a, b in pieces for run in dataset.segment(a, b).runs()
                   if len(run) >= 2]
            for role, pieces in split_segments(len(dataset), segments, gap).items()}


# --------------------------------------------------------------------------- recipes
def _ramped(levels: np.ndarray, ramp: int) -> np.ndarray:
    """Levels joined by linear ramps of ``ramp`` samples (a smoothed staircase)."""
    kernel = np.ones(ramp) / ramp
    padded = np.concatenate([np.full(ramp, levels[0]), levels])
    return np.convolve(padded, kernel, mode="full")[ramp:ramp + len(levels)]


def seed000_commands(samples: int = 3000, sample_time: float = 1.0, amplitude_deg: float = 35.0,
                     frequency_deg_s: float = 9.0, shaft_speed: float = 80.0,
                     water_depth: float = DEEP_WATER) -> np.ndarray:
    """Seed 000: rudder command A sin(omega t) (omega in deg/s), constant shaft and depth."""
    t = np.arange(samples) * sample_time
    rudder = amplitude_deg * DEG * np.sin(frequency_deg_s * DEG * t)
    return np.column_stack([rudder, np.full(samples, shaft_speed), np.full(samples, water_depth)])


# h/T of the shallow episodes of the ship recipe "random" (h/T = 1.2 inside).
DEPTH_RATIO_RANGE = (1.15, 4.0)


def random_commands(samples: int = 3000, sample_time: float = 1.0, seed: int = 0,
                    rudder_max_deg: float = 35.0, shaft_speed_range=(30.0, 80.0),
                    depth_ratio_range=DEPTH_RATIO_RANGE, deep_fraction: float = 0.35,
                    full_fraction: float = 0.6, turn_fraction: float = 0.2,
                    hard_over_fraction: float = 0.2, opening_turns: bool = True,
                    draft: float = 18.46,
                    time_scale: float = 1.0) -> np.ndarray:
    """Episodes of random conditions and rudder (see the module docstring).

    Each episode (400-1000 s, longer when it holds a turn) draws a shaft speed (the maximum with
    probability ``full_fraction``, else uniform in ``shaft_speed_range``) and a depth (deep with
    probability ``deep_fraction``, else h/T in ``depth_ratio_range`` drawn so that z = T / (h -
    T), the shallow-water parameter the hydrodynamics depend on, is uniform; changed over a 120
    s ramp linear in z: a ramp linear in h would pass the shallow end of a 1000 m change within
    a few seconds, where the mean acceleration between samples is no longer the acceleration at
    their mean state), runs straight for 150-400 s so the ship settles near its approach speed,
    then steers with rudder levels alternately to port and starboard (0-``rudder_max_deg``, a
    fraction ``hard_over_fraction`` of them hard over, held 15-150 s). A fraction
    ``turn_fraction`` of the episodes (one in every 1/``turn_fraction``, at a random phase)
    starts the steering, after 600-1000 s straight, with a hard-over turn held 300-900 s
    (900-1200 s in the first two episodes: past 540 deg of heading change), long enough to reach
    the steady turn and its speed loss (sides alternating from turn to turn), then a reversal to
    the other side held 30-150 s. A turn's speed and depth come from strata, not independent
    draws (which may leave out the slow end, where a turn loses the most speed, or the shallow
    end): in each three turns, one in each third of the shaft speed range (the maximum in half
    the top third's) and one in each of deep water, the deeper and the shallower half of the z
    range, paired as a Latin square over three threes (:func:`_turn_strata`). With
    ``opening_turns`` the first two episodes are at full shaft speed in deep water and start
    with such a turn, to starboard and to port, each from the straight-line equilibrium at the
    approach speed (the second is a run of its own: a row of NaN in the returned commands
    separates runs): where the ship reaches its largest drift and yaw rate. Every duration is
    multiplied by ``time_scale`` (Froude scaling of the tanker's seconds to another ship, see
    :func:`ship_time_scale`).
    """
    rng = np.random.default_rng(seed)
    per_second = time_scale / sample_time  # samples per tanker second
    rudder, shaft, depth = (np.empty(samples) for _ in range(3))
    hard_over = rudder_max_deg * DEG
    z_range = sorted(1.0 / (ratio - 1.0) for ratio in depth_ratio_range)
    strata = _turn_strata(rng, shaft_speed_range, z_range, deep_fraction < 1.0)
    phase = rng.random()  # of the turns among the episodes after the opening ones
    k, side, turn_side, episode, second_run = 0, 1.0, -1.0, 0, samples
    while k < samples:
        # Deep water, full speed, a hard-over turn: starboard, then port.
        first = opening_turns and episode < 2
        later = episode - (2 if opening_turns else 0)  # the episode's index after the openings
        length = int(rng.uniform(400, 1000) * per_second)
        full = first or rng.random() < full_fraction
        deep = first or rng.random() < deep_fraction
        shaft_speed = shaft_speed_range[1] if full else rng.uniform(*shaft_speed_range)
        z = rng.uniform(*z_range)
        turning = first or math.floor((later + 1) * turn_fraction + phase) > math.floor(
            later * turn_fraction + phase)
        if turning and not first:
            shaft_speed, z = next(strata)
            deep = z is None
        # Before a turn the ship regains its approach speed: the turn's first drift and yaw rate
        # peak depend on it.
        straight = int(rng.uniform(*((600, 1000) if turning and not first else (150, 400)))
                       * per_second)
        rudder[k:k + straight] = 0.0
        j = k + straight
        if turning:
            turn_side = -turn_side
            turn = int(rng.uniform(*((900, 1200) if first else (300, 900))) * per_second)
            reversal = int(rng.uniform(30, 150) * per_second)
            rudder[j:j + turn] = turn_side * hard_over
            rudder[j + turn:j + turn + reversal] = -turn_side * hard_over
            length = max(length, straight + turn + reversal)
            j += turn + reversal
            side = turn_side
        shaft[k:k + length] = shaft_speed
        depth[k:k + length] = DEEP_WATER if deep else draft * (1.0 + 1.0 / z)
        while j < k + length:
            hold = int(rng.uniform(15, 150) * per_second)
            side = -side
            level = hard_over if rng.random() < hard_over_fraction else rng.uniform(0.0, hard_over)
            rudder[j:min(j + hold, k + length)] = side * level
            j += hold
        k += length
        episode += 1
        if episode == 1 and opening_turns:
            second_run = k
    levels = draft / (depth - draft)
    ramped = _ramped(levels, max(1, int(120 * per_second)))
    settled = np.isclose(ramped, levels, rtol=1e-12, atol=0.0)  # keep the drawn depth exactly
    commands = np.column_stack([rudder, shaft,
                                np.where(settled, depth, draft * (1.0 + 1.0 / ramped))])
    if second_run >= samples:
        return commands
    # The second episode is a run of its own from the approach equilibrium (a row of NaN
    # separates runs): after the first turn the ship would need over an hour to regain speed.
    return np.insert(commands, second_run, np.nan, axis=0)


def _turn_strata(rng, shaft_speed_range, z_range, shallow: bool):
    """Endless (shaft speed, z or None for deep water) of the recipe's turns, a Latin square of
    the thirds of ``shaft_speed_range`` (the top third's speed the maximum with probability 1/2)
    and, where ``shallow``, deep water and the deeper and shallower halves of ``z_range``: in
    each three turns every speed third and every depth once, in random order, speed third s with
    depth (s - k) mod 3 in the k-th three, so that three threes hold every pairing and the first
    holds the fast turn in the shallowest water (the opening turns are fast and deep)."""
    low, high = shaft_speed_range
    z_low, z_high = z_range
    for cycle in itertools.count():
        for speed in rng.permutation(3):
            depth = (speed - cycle) % 3
            if speed == 2 and rng.random() < 0.5:
                shaft_speed = high
            else:
                shaft_speed = rng.uniform(low + (high - low) * speed / 3,
                                          low + (high - low) * (speed + 1) / 3)
            z = None if depth == 0 or not shallow else rng.uniform(
                z_low + (z_high - z_low) * (depth - 1) / 2, z_low + (z_high - z_low) * depth / 2)
            yield shaft_speed, z


def prbs_commands(samples: int = 3000, sample_time: float = 1.0, seed: int = 0,
                  amplitude_deg: float = 20.0, clock_period: float = 20.0,
                  shaft_speed: float = 80.0, water_depth: float = DEEP_WATER) -> np.ndarray:
    """Maximum-length PRBS rudder (7-bit LFSR, x^7 + x^6 + 1, period 127 clocks), +-amplitude.

    One clock is ``clock_period`` seconds; ``seed`` shifts the phase of the sequence.
    """
    register, bits = 1, []
    for _ in range(127):
        bits.append(register & 1)
        feedback = ((register >> 6) ^ (register >> 5)) & 1
        register = ((register << 1) | feedback) & 0x7F
    bits = np.roll(np.array(bits), -(seed * 37) % 127)
    clock = max(1, int(round(clock_period / sample_time)))
    sequence = np.resize(np.repeat(bits * 2.0 - 1.0, clock), samples)
    return np.column_stack([amplitude_deg * DEG * sequence, np.full(samples, shaft_speed),
                            np.full(samples, water_depth)])


def _levels(rng, samples: int, sample_time: float, low, high, hold: tuple[float, float],
            extremes: float = 0.0):
    """Random levels uniform in [low, high] held for ``hold`` seconds (uniform) each; a
    fraction ``extremes`` of the levels is at low or high itself (so the limits are in the
    data)."""
    column, k = np.empty(samples), 0
    while k < samples:
        length = max(1, int(rng.uniform(*hold) / sample_time))
        column[k:k + length] = (rng.choice((low, high)) if rng.random() < extremes
                                else rng.uniform(low, high))
        k += length
    return column


def usv_random_commands(samples: int = 30000, sample_time: float = 0.1, seed: int = 0,
                        common_fraction: float = 0.33, current_fraction: float = 0.33,
                        current_max: float = 0.3, ahead: float | None = None,
                        astern: float | None = None) -> np.ndarray:
    """USV: multi-level random thruster commands over their whole range [-astern, ahead] rpm
    (the plant's limits by default), holds of 2-10 s, both thrusters on one level in a fraction
    ``common_fraction`` of the holds (so straight runs at full ahead and astern are in the data);
    episodes of 300 s with a constant current in a fraction ``current_fraction`` of them (speed
    uniform up to ``current_max`` m/s, any direction), still water otherwise."""
    params = USV.default_parameters
    ahead = params.thruster_speed_limit if ahead is None else ahead
    astern = params.thruster_astern_limit if astern is None else astern
    rng = np.random.default_rng(seed)
    levels, k = np.empty((samples, 2)), 0
    while k < samples:
        hold = max(1, int(rng.uniform(2.0, 10.0) / sample_time))
        levels[k:k + hold] = (rng.uniform(-astern, ahead) if rng.random() < common_fraction
                              else rng.uniform(-astern, ahead, 2))
        k += hold
    current = np.zeros((samples, 2))
    episode = max(1, int(300.0 / sample_time))
    for start in range(0, samples, episode):
        if start > 0 and rng.random() < current_fraction:
            current[start:start + episode] = (rng.uniform(0.0, current_max),
                                              rng.uniform(-math.pi, math.pi))
    return np.column_stack([levels, current])


def auv_random_levels(samples: int = 20000, sample_time: float = 0.1, seed: int = 0,
                      thrust_range=(5.0, None), deflection_deg: float | None = None) -> np.ndarray:
    """AUV (seed 003's excitation): random thrust levels in ``thrust_range`` N (up to the
    plant's limit), holds of 5-30 s; yaw and pitch deflection levels within +-``deflection_deg``
    (the plant's limit by default), holds of 2-10 s, a fifth of the yaw levels hard over. The
    pitch level is trimmed by the pitch angle when applied (:func:`auv_pitch_trim`), so the
    vehicle does not loop."""
    params = AUV.default_parameters
    rng = np.random.default_rng(seed)
    limit = params.deflection_limit if deflection_deg is None else deflection_deg * DEG
    high = params.thrust_limit if thrust_range[1] is None else thrust_range[1]
    return np.column_stack([_levels(rng, samples, sample_time, thrust_range[0], high, (5, 30)),
                            _levels(rng, samples, sample_time, -limit, limit, (2, 10), 0.2),
                            _levels(rng, samples, sample_time, -limit, limit, (2, 10))])


def auv_pitch_trim(levels: np.ndarray, state: dict) -> np.ndarray:
    """The inputs applied for one row of levels: pitch command = level - theta (seed 003)."""
    return np.array([levels[0], levels[1], levels[2] - state["theta"]])


def ship_time_scale(plant: Plant) -> float:
    """sqrt(L / L_tanker): the factor on the tanker recipes' durations that gives another ship
    the same manoeuvres in Froude-scaled time (t sqrt(g / L) kept)."""
    return math.sqrt(plant.default_parameters.length / TANKER.default_parameters.length)


def _random_ship_defaults(plant: Plant) -> dict:
    """The ship's draft, its shaft speeds (3/8 of the approach speed up to it, 30-80 rpm on the
    tanker), Froude-scaled time, and deep water only when the plant has no shallow range."""
    params = plant.default_parameters
    scale = ship_time_scale(plant)
    approach = plant.input_start("shaft_speed_command")
    defaults = {"sample_time": scale, "time_scale": scale, "draft": params.draft,
                "shaft_speed_range": (0.375 * approach, approach)}
    if params.minimum_water_depth / params.draft >= DEPTH_RATIO_RANGE[1]:
        defaults["deep_fraction"] = 1.0
    return defaults


def _prbs_ship_defaults(plant: Plant) -> dict:
    scale = ship_time_scale(plant)
    return {"sample_time": scale, "clock_period": 20.0 * scale,
            "shaft_speed": plant.input_start("shaft_speed_command")}


@dataclass(frozen=True)
class Recipe:
    """A command generator, the kinds of vehicle it is made for (and, when it is one plant's
    experiment, that plant), its settings for a plant (``defaults(plant) -> dict``, at least the
    sample time [s]) and an optional feedback (levels row, state by name) -> inputs applied at
    each sample."""

    generator: object
    kinds: tuple[str, ...]
    defaults: object
    feedback: object = None
    plant: str | None = None

    def serves(self, plant: Plant) -> bool:
        return plant.kind in self.kinds and self.plant in (None, plant.name)


RECIPES = {"seed000": Recipe(seed000_commands, (SHIP,), lambda _: {"sample_time": 1.0},
                             plant=TANKER.name),
           "random": Recipe(random_commands, (SHIP,), _random_ship_defaults),
           "prbs": Recipe(prbs_commands, (SHIP,), _prbs_ship_defaults),
           "usv-random": Recipe(usv_random_commands, (TWIN_THRUSTER,),
                                lambda _: {"sample_time": 0.1}),
           "auv-random": Recipe(auv_random_levels, (VECTORED_THRUST,),
                                lambda _: {"sample_time": 0.1}, auv_pitch_trim)}
# "random" names each kind's random excitation.
RANDOM = {SHIP: "random", TWIN_THRUSTER: "usv-random", VECTORED_THRUST: "auv-random"}


def default_recipe(plant: Plant) -> str:
    """The recipe ``train`` uses when none is given: an experiment made for this very plant
    (seed 000's, on the tanker), else its kind's random excitation."""
    return next((name for name, recipe in RECIPES.items() if recipe.plant == plant.name),
                "random")


def recipe_for(name: str, plant: Plant) -> tuple[str, Recipe]:
    """(full name, recipe) of recipe ``name`` for ``plant`` ("random" is its kind's own)."""
    name = RANDOM[plant.kind] if name == "random" else name
    recipe = RECIPES.get(name)
    if recipe is None:
        raise ConfigurationError(f"unknown recipe '{name}'; allowed: {', '.join(RECIPES)}")
    if not recipe.serves(plant):
        allowed = [n for n, r in RECIPES.items() if r.serves(plant)]
        made_for = recipe.plant or " and ".join(f"{k} plants" for k in recipe.kinds)
        raise ConfigurationError(f"recipe '{name}' is for {made_for}, not '{plant.name}'; "
                                 f"allowed for {plant.name}: {', '.join(allowed)}"
                                 + ("" if "random" in allowed else " (or random)"))
    return name, recipe


def _generate(name: str, recipe: Recipe, settings: dict) -> np.ndarray:
    try:
        return recipe.generator(**settings)
    except TypeError as error:
        raise ConfigurationError(f"bad settings for recipe '{name}': {error}") from None


def recipe_commands(name: str, plant: Plant | str = "tanker", **settings) -> np.ndarray:
    """The command (or level) history (samples, n_inputs) of recipe ``name`` on ``plant``: its
    defaults for the plant, updated by ``settings``."""
    plant = plants.as_plant(plant)
    name, recipe = recipe_for(name, plant)
    return _generate(name, recipe, {**recipe.defaults(plant), **settings})


# --------------------------------------------------------------------------- executors
def run_on_plant(plant: Plant, levels: np.ndarray, sample_time: float, feedback=None,
                 max_step: float = 0.1, parameters: dict | None = None):
    """(states (samples, n_states), applied inputs (samples, n_inputs), state rates (samples,
    n_states)) of the Python plant; row 0 is the start, the rate of row k is the plant's under
    the inputs applied from it. ``feedback`` turns each row of levels into the inputs applied."""
    params = plants.base.replace_parameters(plant.default_parameters, parameters or {})
    names = plant.state_names
    applied = np.array(levels, dtype=float)
    state = plant.initial_state(applied[0], params, {})
    if feedback is None:
        states = simulate(plant, params, state, applied[:-1], sample_time, max_step)
    else:
        states = np.empty((len(levels), len(names)))
        for k in range(len(levels)):
            states[k] = state
            applied[k] = feedback(levels[k], dict(zip(names, state)))
            if k + 1 < len(levels):
                state = advance(plant, params, state, applied[k], sample_time, max_step)
    rates = np.array([plant.derivatives(x, u, params) for x, u in zip(states, applied)])
    return states, applied, rates


def run_on_fmu(fmu_path, levels: np.ndarray, sample_time: float, plant: Plant, feedback=None):
    """(states, applied inputs) of a plant FMU with ``plant``'s interface under the recipe,
    through fmpy."""
    with FmuFile(fmu_path) as fmu_file:
        missing = [n for n in plant.state_names + plant.input_names
                   if n not in fmu_file.references]
        if missing:
            raise ConfigurationError(f"FMU {fmu_path} lacks the {plant.name} variables "
                                     f"{', '.join(missing)}")
        outputs, inputs = fmu_file.refs(plant.state_names), fmu_file.refs(plant.input_names)
        states = np.empty((len(levels), len(outputs)))
        applied = np.array(levels, dtype=float)
        with fmu_file.instance("dataset", logging=False) as instance:
            fmu = instance.fmu
            instance.initialise(dict(zip(plant.input_names, applied[0])))
            for k in range(len(levels)):
                states[k] = fmu.getReal(outputs)
                if feedback is not None:
                    applied[k] = feedback(levels[k], dict(zip(plant.state_names, states[k])))
                if k + 1 < len(levels):
                    fmu.setReal(inputs, list(applied[k]))
                    fmu.doStep(currentCommunicationPoint=k * sample_time,
                               communicationStepSize=sample_time)
    return states, applied


def make_dataset(recipe: str, plant: Plant | str = "tanker", fmu=None,
                 sample_time: float | None = None, **settings) -> Dataset:
    """Run recipe ``recipe`` on the Python plant ``plant``, or on the plant FMU ``fmu`` (with
    ``plant``'s interface); ``sample_time`` defaults to the recipe's."""
    plant = plants.as_plant(plant)
    name, spec = recipe_for(recipe, plant)
    settings = {**spec.defaults(plant), **settings}
    if sample_time is not None:
        settings["sample_time"] = sample_time
    sample_time = settings["sample_time"]
    levels = _generate(name, spec, settings)
    separators = np.flatnonzero(np.all(np.isnan(levels), axis=1))
    runs = [run for run in np.split(levels, separators) if len(run)]
    runs = [runs[0]] + [run[1:] for run in runs[1:]]  # each later run begins with its separator
    parts = []
    for run in runs:
        if fmu is not None:
            parts.append(run_on_fmu(fmu, run, sample_time, plant, spec.feedback))
        else:
            parts.append(run_on_plant(plant, run, sample_time, spec.feedback))
    source = {"fmu": Path(fmu).name} if fmu is not None else {"plant": plant.name}
    states = np.concatenate([p[0] for p in parts])
    applied = np.concatenate([p[1] for p in parts])
    rates = np.concatenate([p[2] for p in parts]) if fmu is None else None
    run_starts = tuple(int(v) for v in np.cumsum([0] + [len(r) for r in runs[:-1]]))
    names = plant.input_names
    return Dataset(time=np.arange(len(states)) * sample_time, states=states,
                   water_depth=applied[:, names.index("water_depth")].copy()
                   if "water_depth" in names else None, sample_time=sample_time,
                   recipe={"name": name, **settings, **source},
                   commands=applied, state_names=plant.state_names, run_starts=run_starts,
                   state_rates=rates)
