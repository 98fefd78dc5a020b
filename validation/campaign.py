"""A manoeuvring campaign: a set of scenarios flown on one plant FMU, measured and judged.

The standard campaign flies the 35 deg turning circle and the 10/10 and 20/20 zig-zags to both
sides, each in deep water and at the given depth-to-draft ratios, from the straight-line
equilibrium at the approach shaft speed.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import time
from dataclasses import dataclass

from vesselfmu.plants import SHIP, ConfigurationError

from . import criteria, metrics
from .cosim import Run, ScenarioRunner
from .scenarios import DEEP_WATER, SIDES, Approach, TurningCircle, ZigZag
from .thrust_scenarios import thrust_campaign

STANDARD_DEPTH_RATIOS = (None, 2.0, 1.2)  # None: deep water


@dataclass
class Result:
    """One run with its metrics and IMO checks."""

    run: Run
    depth_ratio: float | None
    metrics: dict
    criteria: list

    @property
    def scenario(self):
        return self.run.scenario

    @property
    def series(self):
        return self.run.series

    @property
    def depth_label(self) -> str:
        return "deep" if self.depth_ratio is None else f"h/T={self.depth_ratio:g}"

    def as_dict(self) -> dict:
        scenario = self.scenario
        approach = scenario.approach
        return {
            "scenario": scenario.name, "kind": scenario.kind,
            "side": getattr(scenario, "side", None),
            "rudder_deg": getattr(scenario, "rudder", None),
            "heading_deg": getattr(scenario, "heading", None),
            "water_depth_m": getattr(approach, "water_depth", None),
            "depth_ratio": self.depth_ratio,
            "shaft_speed_rpm": getattr(approach, "shaft_speed", None),
            "approach": dataclasses.asdict(approach),
            "approach_speed_m_s": self.run.approach_speed,
            "duration_s": float(self.run.series["time"][-1]),
            "communication_step_s": self.run.step,
            "metrics": self.metrics,
            "imo_criteria": [c.as_dict() for c in self.criteria],
        }


STANDARD_MANOEUVRES = ("turn35", "zigzag10_10", "zigzag20_20")
# The reduced campaign (vesselfmu run --quick, a sweep's default): each to both sides, in deep
# water and at h/T 1.2 where the plant accepts it.
QUICK_MANOEUVRES = ("turn35", "zigzag10_10")
QUICK_DEPTH_RATIOS = (None, 1.2)
_MANOEUVRE_PATTERN = re.compile(r"^(?:turn(?P<turn>\d+(?:\.\d+)?)|"
                                r"zigzag(?P<rudder>\d+(?:\.\d+)?)_(?P<heading>\d+(?:\.\d+)?))$")


def manoeuvre(name: str, side: str, approach: Approach):
    """The scenario called ``name`` ("turn<rudder deg>", "zigzag<rudder>_<heading>") to ``side``."""
    match = _MANOEUVRE_PATTERN.match(name)
    if not match:
        raise ConfigurationError(f"unknown manoeuvre '{name}'; allowed: turn<rudder deg> (e.g. "
                                 "turn35) or zigzag<rudder deg>_<heading deg> (e.g. zigzag20_20)")
    if match["turn"]:
        return TurningCircle(rudder=float(match["turn"]), side=side, approach=approach)
    return ZigZag(rudder=float(match["rudder"]), heading=float(match["heading"]), side=side,
                  approach=approach)


def accepted_depth_ratios(params, ratios=STANDARD_DEPTH_RATIOS) -> tuple:
    """The depth ratios h/T among ``ratios`` whose depth the plant accepts (deep water always;
    the KVLCC2 MMG model, a deep-water model, takes none of the shallow standard ones)."""
    return tuple(r for r in ratios
                 if r is None or r * params.draft > params.minimum_water_depth)


def standard_scenarios(params, shaft_speed: float = 80.0, depth_ratios=None,
                       manoeuvres=STANDARD_MANOEUVRES):
    """(depth ratio, scenario) pairs: each manoeuvre to both sides at each depth.

    ``shaft_speed`` [rpm] is the approach (the plant's start value of shaft_speed_command).
    A depth ratio h/T (None: deep water, 1000 m) must leave the depth above the plant's
    ``minimum_water_depth``; ``depth_ratios=None`` takes the standard ratios the plant accepts.
    A manoeuvre's rudder angle may not exceed the plant's ``rudder_limit``: it could not be
    flown as named.
    """
    if depth_ratios is None:
        depth_ratios = accepted_depth_ratios(params)
    limit = math.degrees(params.rudder_limit)
    for name in manoeuvres:
        rudder = manoeuvre(name, SIDES[0], Approach()).rudder
        if rudder > limit * (1.0 + 1e-12):
            raise ConfigurationError(f"manoeuvre '{name}' needs {rudder:g} deg of rudder, beyond "
                                     f"the plant's rudder_limit of {limit:.4g} deg; allowed: "
                                     f"rudder angles up to {limit:.4g} deg")
    pairs = []
    for ratio in depth_ratios:
        depth = DEEP_WATER if ratio is None else ratio * params.draft
        if ratio is not None and not depth > params.minimum_water_depth:
            raise ConfigurationError(
                f"depth ratio h/T = {ratio:g} gives {depth:g} m, at or below the shallowest water "
                f"the plant accepts ({params.minimum_water_depth:g} m, h/T = "
                f"{params.minimum_water_depth / params.draft:.4f}); use a larger ratio")
        approach = Approach(shaft_speed=shaft_speed, water_depth=depth)
        for side in SIDES:
            pairs += [(ratio, manoeuvre(name, side, approach)) for name in manoeuvres]
    return pairs


def steered_by_thrust(plant) -> bool:
    """True for a craft steered by its thrusters (USV, AUV): it flies its own campaign."""
    return plant.kind != SHIP


def plant_campaign(plant, params, manoeuvres=None, depth_ratios=None) -> list:
    """(depth ratio, scenario) pairs of ``plant``'s campaign with parameters ``params``: for a
    rudder-steered ship the standard campaign (``manoeuvres``, default
    :data:`STANDARD_MANOEUVRES`, and ``depth_ratios``) from its approach shaft speed; for a
    craft steered by thrust its own campaign, which takes neither."""
    if steered_by_thrust(plant):
        if manoeuvres or depth_ratios:
            raise ConfigurationError(
                f"plant '{plant.name}' is steered by thrust and flies its own campaign "
                f"({', '.join(s.name for _, s in thrust_campaign(plant))}); manoeuvres and "
                "depth ratios apply to rudder-steered ships")
        return thrust_campaign(plant)
    return standard_scenarios(params, plant.input_start("shaft_speed_command"),
                              depth_ratios=depth_ratios,
                              manoeuvres=manoeuvres or STANDARD_MANOEUVRES)


def measure(run: Run, length: float, depth_ratio: float | None) -> Result:
    """Metrics and IMO checks of one run."""
    scenario = run.scenario
    deep = depth_ratio is None or depth_ratio > criteria.DEEP_WATER_DEPTH_RATIO
    speed = run.approach_speed
    imo = getattr(scenario, "imo", True)  # IMO MSC.137(76) is for ships, not small craft
    checks = []
    if scenario.kind == "turning_circle":
        values = metrics.turning_circle_metrics(run.series, length, scenario.side_sign)
        if imo:
            checks = criteria.evaluate("turning_circle", values, length, speed, deep)
    elif scenario.kind == "zigzag":
        values = metrics.zigzag_metrics(run.series, run.executes, scenario.heading,
                                        scenario.side_sign)
        name = {(10.0, 10.0): "zigzag10", (20.0, 20.0): "zigzag20"}.get(
            (scenario.rudder, scenario.heading))
        checks = criteria.evaluate(name, values, length, speed, deep) if name else []
    elif scenario.kind == "vertical_zigzag":
        values = metrics.zigzag_metrics(run.series, run.executes, scenario.pitch,
                                        scenario.side_sign, angle="theta")
    elif scenario.kind == "spiral":
        values = metrics.spiral_metrics(run.series, scenario.levels, scenario.hold)
    else:
        values = {}
    if "z" in run.series.dtype.names:
        values.update(metrics.depth_metrics(run.series))
    return Result(run=run, depth_ratio=depth_ratio, metrics=values, criteria=checks)


def fly(fmu_path, pairs, length: float, step: float = 0.1, progress=None) -> list[Result]:
    """Fly (depth ratio, scenario) pairs on the FMU, printing one progress line per run."""
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    results = []
    with ScenarioRunner(fmu_path, step=step) as runner:
        for index, (ratio, scenario) in enumerate(pairs, start=1):
            started = time.perf_counter()
            run = runner.run(scenario)
            result = measure(run, length, ratio)
            results.append(result)
            steps = len(run.series) - 1
            progress(f"[{index}/{len(pairs)}] {scenario.name:<26} {result.depth_label:<8} "
                     f"{steps:6d} steps of {step:g} s in {time.perf_counter() - started:5.1f} s")
    return results

