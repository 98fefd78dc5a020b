"""Equivalent coefficient error: a surrogate's y error on a zig-zag as the change of its plant's
own coefficient that gives the plant the same y error.

A zig-zag of a course-unstable ship amplifies small errors in the yaw moment, so a replay error
in percent says little about how close the model is. The yardstick: replay the plant's run on
the plant's own equations (:func:`vesselfmu.plants.integrators.simulate`, same start, same
command history, free run) with its linear yaw-sway coefficient
(:attr:`vesselfmu.plants.base.Plant.yaw_sway_coefficients`, every parameter of it at the run's
depth) changed by :data:`CHANGE`; the surrogate's y error divided by that replay's y error, times
the change, is its equivalent coefficient error [%]. The y error is linear in such small changes
(benchmarks/bench_zigzag_sensitivity.py: 1 % gives ten times 0.1 %'s).
"""

from __future__ import annotations

import math

from vesselfmu.plants.base import replace_parameters
from vesselfmu.plants.integrators import simulate
from vesselfmu.surrogates.datasets import STATE_NAMES

from .accuracy import start_and_commands
from .metrics import error_metrics

CHANGE = 0.001


def replay_errors(plant, params, run, channels=("y", "psi")) -> dict:
    """max|e|/max|y| [%] per channel of ``params``' plant replaying ``run`` (a Result flown on
    the plant FMU) from its start."""
    trajectory = simulate(plant, params, *start_and_commands(run), run.step, run.step)
    return {c: error_metrics(run.series[c],
                             trajectory[:, STATE_NAMES.index(c)])["max_relative_error"]
            for c in channels}


def changed_parameters(params, names, change: float):
    """``params`` with every field in ``names`` multiplied by 1 + ``change``."""
    return replace_parameters(params, {n: getattr(params, n) * (1.0 + change) for n in names})


def is_zigzag(comparison) -> bool:
    return comparison["scenario"].startswith("zigzag")


def run_label(comparison) -> str:
    """A compared run's label, its scenario and depth: "zigzag10_10_starboard h/T=2"."""
    return f"{comparison['scenario']} {comparison['depth_label']}"


def coefficient_sensitivities(plant, params, comparisons) -> dict:
    """The plant's y error [%] on each zig-zag of ``comparisons`` (their plant runs) with its
    yaw-sway coefficient changed by :data:`CHANGE` (run label -> percent); empty for a plant
    without one (a craft steered by thrust)."""
    if not plant.yaw_sway_coefficients:
        return {}
    changed = changed_parameters(params, plant.yaw_sway_coefficients, CHANGE)
    return {run_label(c): replay_errors(plant, changed, c["reference"], ("y",))["y"]
            for c in comparisons if is_zigzag(c)}


def equivalent_errors(comparisons, sensitivities: dict) -> dict:
    """Each zig-zag's equivalent coefficient error [%] (run label -> percent; a diverged replay
    is infinite) from :func:`coefficient_sensitivities` of the same runs."""
    equivalent = {}
    for c in comparisons:
        label = run_label(c)
        if label not in sensitivities or sensitivities[label] <= 0.0:
            continue
        error = (math.inf if c["failures"]["replay"]
                 else c["series_errors"]["y"]["max_relative_error"])
        equivalent[label] = 100.0 * CHANGE * error / sensitivities[label]
    return equivalent
