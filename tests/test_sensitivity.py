"""The equivalent coefficient error: a stand-in surrogate whose only error is a known change of
the tanker's yaw-sway coefficients must be rated at that change.

The stand-in is the tanker's own equations with N_uv and N_uvz (or N_uv alone) changed by 0.3 %,
replaying zig-zags flown on the plant FMU. Changed together, the rating is 0.3 % at every depth.
Changed alone, N_uv is only part of the linear yaw-sway coefficient N_uv + N_uvz z at depth
(z = T / (h - T), from the published coefficients), so the rating is 0.3 % times that part:
the whole in deep water, about a quarter at h/T 1.2.
"""

from __future__ import annotations

import numpy as np
import pytest

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.plants.base import replace_parameters
from vesselfmu.plants.integrators import simulate
from vesselfmu.validation.accuracy import reference_runs
from vesselfmu.validation.sensitivity import coefficient_sensitivities, equivalent_errors

TANKER = get_plant("tanker")
P = TANKER.default_parameters
CHANGE = 0.003
Y = 4  # y's column in the state (u, v, r, x, y, psi, delta, n)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    fmu = build_plant_fmu("tanker", tmp_path_factory.mktemp("plant") / "tanker.fmu")
    return reference_runs(fmu, P, depth_ratios=(None, 1.2), manoeuvres=("zigzag10_10",))


def stand_in(runs, names) -> list[dict]:
    """Comparisons of the runs with the tanker changed by CHANGE in ``names`` replaying them."""
    changed = replace_parameters(P, {n: getattr(P, n) * (1 + CHANGE) for n in names})
    comparisons = []
    for ratio, run in runs:
        start = np.array([run.series[n][0] for n in ("u", "v", "r", "x", "y", "psi",
                                                     "rudder_angle", "shaft_speed")])
        commands = np.column_stack([run.series[n] for n in (
            "rudder_command", "shaft_speed_command", "water_depth")])[:-1]
        y = simulate(TANKER, changed, start, commands, run.step, run.step)[:, Y]
        recorded = run.series["y"]
        comparisons.append({
            "scenario": run.scenario.name,
            "depth_label": "deep" if ratio is None else f"h/T={ratio:g}",
            "depth_ratio": ratio, "reference": run, "failures": {"replay": None},
            "series_errors": {"y": {"max_relative_error": 100 * np.max(np.abs(y - recorded))
                                    / np.max(np.abs(recorded))}}})
    return comparisons


def share_of_nuv(ratio) -> float:
    """N_uv's part of N_uv + N_uvz z at depth ratio h/T (deep: z = 0)."""
    z = 0.0 if ratio is None else 1.0 / (ratio - 1.0)
    return P.Nuv / (P.Nuv + P.Nuvz * z)


def test_a_known_change_of_the_yaw_sway_coefficient_is_rated_at_that_change(runs):
    assert TANKER.yaw_sway_coefficients == ("Nuv", "Nuvz")
    together = stand_in(runs, ("Nuv", "Nuvz"))
    sensitivities = coefficient_sensitivities(TANKER, P, together)
    assert len(sensitivities) == 4
    rated = equivalent_errors(together, sensitivities)
    for c in together:
        label = f"{c['scenario']} {c['depth_label']}"
        assert rated[label] == pytest.approx(100 * CHANGE, rel=0.05), label
    alone = stand_in(runs, ("Nuv",))
    rated = equivalent_errors(alone, sensitivities)
    for c in alone:
        label = f"{c['scenario']} {c['depth_label']}"
        assert rated[label] == pytest.approx(100 * CHANGE * share_of_nuv(c["depth_ratio"]),
                                             rel=0.1), label
    assert share_of_nuv(1.2) < 0.3


def test_a_diverged_replay_is_rated_infinite_and_turns_are_not_rated(runs):
    comparisons = stand_in(runs[:1], ("Nuv", "Nuvz"))
    sensitivities = coefficient_sensitivities(TANKER, P, comparisons)
    comparisons[0]["failures"]["replay"] = "non-finite state"
    assert equivalent_errors(comparisons, sensitivities) == {
        f"{comparisons[0]['scenario']} {comparisons[0]['depth_label']}": np.inf}
    comparisons[0]["scenario"] = "turn35_starboard"
    assert coefficient_sensitivities(TANKER, P, comparisons) == {}
