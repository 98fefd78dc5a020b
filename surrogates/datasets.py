"""Identification datasets: recipes run on a plant (Python or FMU), recorded trials from CSV.

A :class:`Dataset` holds samples at a constant sample time. Alignment, for every source: row k
is the vessel's state measured at t_k = k * sample_time (u, v, r, x, y, psi, rudder_angle,
shaft_speed, water depth); for recipes, ``commands[k]`` (rudder_command, shaft_speed_command,
water_depth) is held constant over [t_k, t_k+1). Recorded trials have no commands: a surrogate is
identified from the measured actuator states, which is all it needs (the actuator dynamics are
modelled explicitly, see :mod:`surrogates.dynamics`).

Recipes (all start from the straight-line equilibrium of their first commands):

* ``seed000``: seed 000's experiment: rudder command A sin(omega t), A = 35 deg,
  omega = 9 deg/s, through the plant's servo (rate limit 2.33 deg/s, limit 35 deg), constant
  80 rpm, deep water (1000 m), 3000 samples at 1 s.
* ``random``: episodes of 400-1000 s, each at one shaft speed (80 rpm in three of five, else
  30-80 rpm: about 6-16 kn) and one depth (deep in one of three, else h/T 1.15-4 with the
  shallow-water parameter T / (h - T) uniform, so h/T = 1.2 lies inside the range; changed over
  120 s ramps): a straight run of 150-400 s, then multi-level rudder alternately to port and
  starboard (0-35 deg, holds 15-150 s).
* ``prbs``: a maximum-length pseudo-random binary rudder sequence (+-20 deg, 20 s clock,
  127 clocks), constant shaft speed and depth.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import plants
from plants import ConfigurationError
from plants.atomic import write_bytes
from plants.integrators import simulate

STATE_NAMES = ("u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed")
STATE_UNITS = ("m/s", "m/s", "rad/s", "m", "m", "rad", "rad", "rpm")
COMMAND_NAMES = ("rudder_command", "shaft_speed_command", "water_depth")
COMMAND_UNITS = ("rad", "rpm", "m")
DEEP_WATER = 1000.0
ALIGNMENT = ("row k: state at t_k = k * sample_time; commands[k] held over [t_k, t_k+1); "
             "water depth at t_k")
DEG = math.pi / 180.0


@dataclass(frozen=True)
class Dataset:
    """Samples of one run at a constant ``sample_time`` [s]; see the module docstring."""

    time: np.ndarray
    states: np.ndarray
    water_depth: np.ndarray
    sample_time: float
    recipe: dict
    commands: np.ndarray | None = None
    alignment: str = field(default=ALIGNMENT)

    def __post_init__(self):
        n = len(self.time)
        if n < 2:
            raise ConfigurationError(f"a dataset needs at least 2 samples, got {n}")
        if self.states.shape != (n, len(STATE_NAMES)):
            raise ConfigurationError(f"states must have shape ({n}, {len(STATE_NAMES)}) for "
                                     f"{', '.join(STATE_NAMES)}, got {self.states.shape}")
        if self.water_depth.shape != (n,):
            raise ConfigurationError(f"water_depth must have shape ({n},)")
        for name, values in (("time", self.time), ("states", self.states),
                             ("water_depth", self.water_depth)):
            if not np.all(np.isfinite(values)):
                raise ConfigurationError(f"{name} contains NaN or infinite values")
        if not (self.sample_time > 0 and math.isfinite(self.sample_time)):
            raise ConfigurationError(f"sample_time must be > 0 s, got {self.sample_time}")

    def __len__(self) -> int:
        return len(self.time)

    def column(self, name: str) -> np.ndarray:
        if name == "water_depth":
            return self.water_depth
        return self.states[:, STATE_NAMES.index(name)]

    def sha256(self) -> str:
        """Hash of the samples (time, states, depth) and the sample time."""
        digest = hashlib.sha256()
        for array in (self.time, self.states, self.water_depth):
            digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
        digest.update(repr(float(self.sample_time)).encode())
        return digest.hexdigest()

    def segment(self, start: int, stop: int) -> "Dataset":
        """Samples [start, stop) as a dataset of their own."""
        return Dataset(time=self.time[start:stop], states=self.states[start:stop],
                       water_depth=self.water_depth[start:stop], sample_time=self.sample_time,
                       recipe=self.recipe,
                       commands=None if self.commands is None else self.commands[start:stop])


def split_segments(count: int, segments: int = 20, gap: int = 10):
    """Contiguous index ranges for training, validation and test (80/10/10 by samples).

    The run is cut into ``segments`` equal pieces; every tenth piece (the 5th, 15th, ...) is
    validation, every tenth (the 10th, 20th, ...) test, the rest training. ``gap`` samples at each
    boundary between pieces of different splits are dropped, so no neighbouring samples are
    shared across splits. Adjacent training pieces are merged.
    """
    if count < segments * (2 * gap + 2):
        raise ConfigurationError(f"{count} samples are too few to split into {segments} "
                                 f"segments with {gap}-sample gaps")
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


def split(dataset: Dataset, segments: int = 20, gap: int = 10) -> dict[str, list[Dataset]]:
    """The dataset's training, validation and test segments (see :func:`split_segments`)."""
    return {role: [dataset.segment(a, b) for a, b in pieces]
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


def random_commands(samples: int = 3000, sample_time: float = 1.0, seed: int = 0,
                    rudder_max_deg: float = 35.0, shaft_speed_range=(30.0, 80.0),
                    depth_ratio_range=(1.15, 4.0), deep_fraction: float = 0.35,
                    full_fraction: float = 0.6, draft: float = 18.46) -> np.ndarray:
    """Episodes of random conditions and rudder (see the module docstring).

    Each episode (400-1000 s) draws a shaft speed (the maximum with probability
    ``full_fraction``, else uniform in ``shaft_speed_range``) and a depth (deep with probability
    ``deep_fraction``, else h/T in ``depth_ratio_range`` drawn so that z = T / (h - T), the
    shallow-water parameter the hydrodynamics depend on, is uniform; changed over a 120 s ramp),
    runs straight for 150-400 s so the ship settles near its approach speed, then steers with
    rudder levels alternately to port and starboard (0-``rudder_max_deg``, held 15-150 s).
    The first episode is at full shaft speed in deep water.
    """
    rng = np.random.default_rng(seed)
    per_second = 1.0 / sample_time
    rudder, shaft, depth = (np.empty(samples) for _ in range(3))
    k, side, first = 0, 1.0, True
    while k < samples:
        length = int(rng.uniform(400, 1000) * per_second)
        full = first or rng.random() < full_fraction
        deep = first or rng.random() < deep_fraction
        shaft[k:k + length] = shaft_speed_range[1] if full else rng.uniform(*shaft_speed_range)
        z = rng.uniform(*sorted(1.0 / (ratio - 1.0) for ratio in depth_ratio_range))
        depth[k:k + length] = DEEP_WATER if deep else draft * (1.0 + 1.0 / z)
        straight = int(rng.uniform(150, 400) * per_second)
        rudder[k:k + straight] = 0.0
        j = k + straight
        while j < k + length:
            hold = int(rng.uniform(15, 150) * per_second)
            side = -side
            rudder[j:min(j + hold, k + length)] = side * rng.uniform(0.0, rudder_max_deg) * DEG
            j += hold
        k += length
        first = False
    return np.column_stack([rudder, shaft, _ramped(depth, max(1, int(120 * per_second)))])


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


RECIPES = {"seed000": seed000_commands, "random": random_commands, "prbs": prbs_commands}


def recipe_commands(name: str, **settings) -> np.ndarray:
    """The command history (samples, 3) of recipe ``name``."""
    try:
        generator = RECIPES[name]
    except KeyError:
        raise ConfigurationError(f"unknown recipe '{name}'; allowed: {', '.join(RECIPES)}") \
            from None
    try:
        return generator(**settings)
    except TypeError as error:
        raise ConfigurationError(f"bad settings for recipe '{name}': {error}") from None


# --------------------------------------------------------------------------- executors
def run_on_plant(plant_name: str, commands: np.ndarray, sample_time: float,
                 max_step: float = 0.1, parameters: dict | None = None) -> np.ndarray:
    """States (samples, 8) of the Python plant under ``commands``; row 0 is the start."""
    plant = plants.get_plant(plant_name)
    params = plants.base.replace_parameters(plant.default_parameters, parameters or {})
    if plant.state_names != STATE_NAMES:
        raise ConfigurationError(f"plant '{plant_name}' has not the surface-vessel states")
    start = plant.initial_state(commands[0], params, {})
    return simulate(plant, params, start, commands[:-1], sample_time, max_step)


def run_on_fmu(fmu_path, commands: np.ndarray, sample_time: float) -> np.ndarray:
    """States (samples, 8) of a surface-vessel plant FMU under ``commands``, through fmpy."""
    description = read_model_description(str(fmu_path))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    missing = [n for n in STATE_NAMES + COMMAND_NAMES if n not in refs]
    if missing:
        raise ConfigurationError(f"FMU {fmu_path} lacks the surface-vessel variables "
                                 f"{', '.join(missing)}")
    unzipdir = extract(str(fmu_path), tempfile.mkdtemp(prefix="vesselfmu-data-"))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzipdir,
                    modelIdentifier=description.coSimulation.modelIdentifier,
                    instanceName="dataset")
    outputs = [refs[n] for n in STATE_NAMES]
    inputs = [refs[n] for n in COMMAND_NAMES]
    states = np.empty((len(commands), len(STATE_NAMES)))
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal(inputs, [0.0, *commands[0, 1:]])
        fmu.exitInitializationMode()
        states[0] = fmu.getReal(outputs)
        for k in range(len(commands) - 1):
            fmu.setReal(inputs, list(commands[k]))
            fmu.doStep(currentCommunicationPoint=k * sample_time, communicationStepSize=sample_time)
            states[k + 1] = fmu.getReal(outputs)
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return states


def make_dataset(recipe: str, plant: str = "tanker", fmu=None, sample_time: float = 1.0,
                 **settings) -> Dataset:
    """Run recipe ``recipe`` on the Python plant ``plant``, or on the plant FMU ``fmu``."""
    commands = recipe_commands(recipe, sample_time=sample_time, **settings)
    if fmu is not None:
        states = run_on_fmu(fmu, commands, sample_time)
        source = {"fmu": Path(fmu).name}
    else:
        states = run_on_plant(plant, commands, sample_time)
        source = {"plant": plant}
    return Dataset(time=np.arange(len(commands)) * sample_time, states=states,
                   water_depth=commands[:, 2].copy(), sample_time=sample_time,
                   recipe={"name": recipe, "sample_time": sample_time, **settings, **source},
                   commands=commands)


# --------------------------------------------------------------------------- recorded trials
TRIAL_COLUMNS = ("time",) + STATE_NAMES
TRIAL_UNITS = dict(zip(TRIAL_COLUMNS + ("water_depth",), ("s",) + STATE_UNITS + ("m",)))


def load_trial_csv(path, water_depth: float | None = None) -> Dataset:
    """A recorded trial from CSV: header ``time,u,v,r,x,y,psi,rudder_angle,shaft_speed``
    (optionally ``water_depth``), units as in :data:`TRIAL_UNITS` (SI; rad; rpm).

    Without a water_depth column, ``water_depth`` [m] must be given. Time must increase with a
    constant step (within 1e-6 relative); values must be finite.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigurationError(f"cannot read trial {path}: {error}") from None
    reader = csv.DictReader(io.StringIO(text))
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in TRIAL_COLUMNS if c not in header]
    if missing:
        raise ConfigurationError(f"trial {path} lacks column(s) {', '.join(missing)}; required: "
                                 f"{', '.join(TRIAL_COLUMNS)} (units {TRIAL_UNITS}), optional "
                                 "water_depth")
    rows = []
    for line, row in enumerate(reader, start=2):
        row = {k.strip(): v for k, v in row.items() if k is not None}
        try:
            rows.append([float(row[c]) for c in header])
        except (TypeError, ValueError):
            raise ConfigurationError(f"trial {path} line {line}: every value must be a number") \
                from None
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    if len(data) < 2:
        raise ConfigurationError(f"trial {path} has fewer than 2 samples")
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        line, col = bad[0]
        raise ConfigurationError(f"trial {path} line {line + 2}: {header[col]} is NaN or infinite")
    time = data[:, header.index("time")]
    steps = np.diff(time)
    if np.any(steps <= 0):
        line = int(np.argmax(steps <= 0)) + 3
        raise ConfigurationError(f"trial {path} line {line}: time does not increase")
    sample_time = float(np.median(steps))
    if np.max(np.abs(steps - sample_time)) > 1e-6 * sample_time:
        raise ConfigurationError(f"trial {path}: time steps vary ({steps.min():g} to "
                                 f"{steps.max():g} s); resample to a constant step first")
    if "water_depth" in header:
        depth = data[:, header.index("water_depth")]
    elif water_depth is not None and water_depth > 0:
        depth = np.full(len(data), float(water_depth))
    else:
        raise ConfigurationError(f"trial {path} has no water_depth column: give water_depth [m]")
    states = np.column_stack([data[:, header.index(c)] for c in STATE_NAMES])
    return Dataset(time=time - time[0], states=states, water_depth=depth,
                   sample_time=sample_time, recipe={"name": "trial", "file": path.name})


def write_trial_csv(dataset: Dataset, path) -> Path:
    """Write a dataset in the trial schema (atomically)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(TRIAL_COLUMNS + ("water_depth",))
    for t, state, depth in zip(dataset.time, dataset.states, dataset.water_depth):
        writer.writerow([repr(float(t)), *(repr(float(s)) for s in state), repr(float(depth))])
    return write_bytes(path, buffer.getvalue().encode())

