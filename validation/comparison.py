"""Plant FMU against surrogate FMU, side by side in fmpy with the same communication step.

Two modes:

* closed loop: each FMU flies the scenario with its own heading-triggered controller, from the
  plant's approach speed; compared by their manoeuvre metrics and IMO criteria;
* replay: the surrogate FMU is fed exactly the plant's input history (every input of the FMU)
  from the plant's initial state; compared as time series per channel
  (:func:`validation.metrics.error_metrics`).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np

from vesselfmu.fmu_build.runtime.interface import SPREAD_SUFFIX
from vesselfmu.surrogates.vehicles import vehicle_of

from .campaign import measure
from .cosim import ScenarioRunner
from .metrics import error_metrics
from .scenarios import Replay

# Channels compared in replay by default: a surface vessel's (see channels_of).
CHANNELS = ("u", "v", "r", "x", "y", "psi", "speed")
INDICES = ("advance_per_length", "transfer_per_length", "tactical_diameter_per_length",
           "steady_turning_diameter_per_length", "steady_speed_ratio", "first_overshoot",
           "second_overshoot", "initial_turning_time", "time_to_check_yaw", "loop_width",
           "depth_change", "largest_depth_change")


def channels_of(plant) -> tuple[str, ...]:
    """The channels a plant's replays are compared on: its motion states (all but the actuator
    states) and the speed."""
    vehicle = vehicle_of(plant)
    return vehicle.state_names[:vehicle.actuator_slice.start] + ("speed",)


def _index_errors(plant: dict, surrogate: dict) -> dict:
    errors = {}
    for name in INDICES:
        a, b = plant.get(name), surrogate.get(name)
        if a is None or b is None:
            continue
        errors[name] = {"plant": a, "surrogate": b, "error": b - a,
                        "relative_error_percent": 100.0 * (b - a) / abs(a) if a else None}
    return errors


def _padded(values: np.ndarray, length: int) -> np.ndarray:
    """A replay cut short by a refused step, NaN-padded to the reference's length."""
    padded = np.full(length, np.nan)
    padded[:min(length, len(values))] = values[:length]
    return padded


def replay_spreads(reference, replay, channels) -> dict:
    """An ensemble surrogate's uncertainty over a replay, per channel with a ``<channel>_spread``
    output: max spread / max|y| of the reference [percent] (the scale of ``max_relative_error``);
    empty for a single model. A replay that stopped early counts to where it stopped."""
    names = replay.series.dtype.names
    out = {}
    for channel in channels:
        if f"{channel}{SPREAD_SUFFIX}" not in names:
            continue
        peak = float(np.max(np.abs(reference.series[channel])))
        values = replay.series[f"{channel}{SPREAD_SUFFIX}"]
        out[channel] = (100.0 * float(np.max(values)) / peak if peak > 0 and len(values)
                        and np.all(np.isfinite(values)) else math.inf)
    return out


# Initial conditions of an approach -> the channel of a run that holds their value.
START_CHANNELS = {"initial_surge_speed": "u", "initial_sway_speed": "v", "initial_yaw_rate": "r"}


def approach_from(reference, approach):
    """``approach`` starting from the first state of the ``reference`` run: its surge speed,
    and its sway speed and yaw rate too where the approach has them (a surface vessel's; the
    AUV's approach has a surge speed only)."""
    fields = {f.name for f in dataclasses.fields(approach)}
    return dataclasses.replace(approach, **{
        name: float(reference.series[channel][0]) for name, channel in START_CHANNELS.items()
        if name in fields})


def compare_scenario(plant: ScenarioRunner, other: ScenarioRunner, ratio, scenario,
                     length: float, channels=CHANNELS) -> dict:
    """One (depth ratio, scenario) pair of :func:`compare`: the plant's run on ``plant``, the
    surrogate's closed-loop run and replay of it on ``other`` (both runners at the same
    communication step), their metrics, IMO checks and replay errors for ``channels``; ``length``
    [m] scales the indices per ship length."""
    step = plant.step
    reference = plant.run(scenario)
    approach = approach_from(reference, scenario.approach)
    closed = other.run(dataclasses.replace(scenario, approach=approach), tolerate_failure=True)
    replay = other.run(Replay(original=scenario,
                              inputs={n: tuple(reference.series[n]) for n in plant.inputs},
                              step=step, executes=tuple(reference.executes),
                              approach=approach), tolerate_failure=True)
    plant_result = measure(reference, length, ratio)
    closed_result = measure(closed, length, ratio)
    series = {c: error_metrics(reference.series[c], _padded(replay.series[c],
                                                             len(reference.series)))
              for c in channels}
    envelope = (replay.series["in_envelope"] if "in_envelope" in replay.series.dtype.names
                else None)
    return {
        "scenario": scenario.name, "depth_ratio": ratio,
        "depth_label": plant_result.depth_label, "plant": plant_result,
        "surrogate": closed_result, "replay": replay, "reference": reference,
        "series_errors": series,
        "index_errors": ({} if closed.failure else
                         _index_errors(plant_result.metrics, closed_result.metrics)),
        "criteria": [(p, None if closed.failure else s)
                     for p, s in zip(plant_result.criteria, closed_result.criteria)],
        "fraction_in_envelope": None if envelope is None else float(np.mean(envelope)),
        "spread": replay_spreads(reference, replay, channels),
        "failures": {"closed_loop": closed.failure, "replay": replay.failure},
    }


def compare(plant_fmu, surrogate_fmu, pairs, length: float, step: float = 0.1,
            progress=None, channels=CHANNELS) -> list[dict]:
    """Closed-loop and replay comparisons of (depth ratio, scenario) pairs; replay errors for
    ``channels`` (:func:`compare_scenario` for each pair, on one extraction of each FMU)."""
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    comparisons = []
    with (ScenarioRunner(plant_fmu, step=step) as plant,
          ScenarioRunner(surrogate_fmu, step=step) as other):
        for index, (ratio, scenario) in enumerate(pairs, start=1):
            started = time.perf_counter()
            comparisons.append(compare_scenario(plant, other, ratio, scenario, length,
                                                channels))
            progress(f"[{index}/{len(pairs)}] {scenario.name:<26} "
                     f"{comparisons[-1]['depth_label']:<8} compared in "
                     f"{time.perf_counter() - started:5.1f} s")
    return comparisons
