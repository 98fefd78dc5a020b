"""Identification datasets: recipes, alignment, FMU equality, splits, recorded trials."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vesselfmu.plants import ConfigurationError, get_plant
from vesselfmu.plants import tanker
from vesselfmu.plants.integrators import advance
from vesselfmu.surrogates import datasets
from vesselfmu.surrogates.datasets import make_dataset, split_segments
from vesselfmu.surrogates.trials import read_trial_csv, write_trial_csv
from vesselfmu.surrogates.dynamics import midpoint_pairs
from vesselfmu.surrogates.vehicles import vehicle_of

DEG = math.pi / 180
TANKER = get_plant("tanker")


def test_seed000_recipe_is_seed_000s_experiment():
    data = make_dataset("seed000")
    assert len(data) == 3000 and data.sample_time == 1.0
    t = data.time
    np.testing.assert_allclose(data.commands[:, 0], 35 * DEG * np.sin(9 * DEG * t))
    rudder = data.column("rudder_angle")
    assert np.max(np.abs(rudder)) <= 35 * DEG
    assert np.max(np.abs(np.diff(rudder))) <= 2.33 * DEG * 1.0 + 1e-12  # rate-limited
    assert np.max(np.abs(np.diff(rudder))) > 2.3 * DEG  # and the limit is reached
    assert np.all(data.column("shaft_speed") == 80.0) and np.all(data.water_depth == 1000.0)
    assert data.states[0, 0] == pytest.approx(8.2, rel=0.01)


def test_row_k_plus_1_is_row_k_advanced_under_command_k():
    data = make_dataset("random", samples=400, seed=5)
    params = TANKER.default_parameters
    for k in (0, 17, 250, 398):
        nxt = advance(TANKER, params, data.states[k], data.commands[k], 1.0, 0.1)
        np.testing.assert_allclose(nxt, data.states[k + 1], rtol=1e-12)
    assert "held over [t_k, t_k+1)" in data.alignment


def test_random_recipe_spans_speeds_depths_and_both_rudder_sides():
    data = make_dataset("random", samples=12000, seed=0)
    depth_ratio = data.water_depth / TANKER.default_parameters.draft
    assert depth_ratio.min() < 1.6 and depth_ratio.max() > 50
    rudder = data.column("rudder_angle")
    assert rudder.min() < -25 * DEG and rudder.max() > 25 * DEG
    assert data.column("u").max() > 7.0 and data.column("u").min() < 4.0
    # depth changes ramp linearly in z = T / (h - T) over 120 s (not in h, whose ramp from
    # 1000 m would cross the shallow end within seconds)
    draft = TANKER.default_parameters.draft
    z = draft / (data.water_depth - draft)
    assert np.ptp(z) > 3.0
    assert np.max(np.abs(np.diff(z))) <= np.ptp(z) / 120 + 1e-12
    assert make_dataset("random", samples=300, seed=1).sha256() != \
        make_dataset("random", samples=300, seed=2).sha256()
    assert make_dataset("random", samples=300, seed=1).sha256() == \
        make_dataset("random", samples=300, seed=1).sha256()


def _hard_over_turns(commands, seconds=250):
    """(start, side, shaft speed, h/T) of each hard-over rudder command held >= ``seconds``."""
    rudder = commands[:, 0]
    hard = np.abs(rudder) > 34.9 * DEG
    edges = np.flatnonzero(np.diff(np.r_[0, hard.astype(int) * np.sign(rudder), 0]))
    return [(a, np.sign(rudder[a]), commands[a, 1], commands[a, 2] / 18.46)
            for a, b in zip(edges[:-1], edges[1:]) if hard[a] and b - a >= seconds]


@pytest.mark.parametrize("seed", range(6))
def test_random_recipe_turns_reach_the_slow_and_the_shallow_end_in_every_draw(seed):
    """Issue 19's envelope: every draw of the main job's data (30,000 s) holds hard-over turns,
    after the two opening ones, in each third of the 30-80 rpm range, in deep water and in the
    deeper and the shallower half of the depth parameter z = T/(h - T) (h/T 4 to 1.15: halves
    at h/T 1.29), to both sides, and a fast one in the shallower half: a draw left to
    independent chances may have no slow turn, the one that loses the most speed, or no fast
    turn in very shallow water (the campaign's h/T 1.2 turn at 80 rpm)."""
    commands = datasets.recipe_commands("random", "tanker", samples=30000, seed=seed)
    turns = _hard_over_turns(commands[~np.isnan(commands[:, 0])])[2:]
    assert len(turns) >= 6
    speeds = np.array([t[2] for t in turns])
    depths = np.array([t[3] for t in turns])
    third = 50.0 / 3
    assert np.any(speeds < 30 + third) and np.any((speeds >= 30 + third) & (speeds < 80 - third))
    assert np.any(speeds >= 80 - third)
    z = 1.0 / (depths - 1.0)
    assert np.any(depths > 50) and np.any(z > 3.5) and np.any((z <= 3.5) & (depths < 50))
    assert np.any((speeds >= 80 - third) & (z > 3.5))
    assert {t[1] for t in turns} == {-1.0, 1.0}


def test_random_recipe_midpoint_targets_are_the_plants_accelerations():
    """The training targets (mean accelerations between 1 s samples at the mean state) agree
    with the tanker's own equations of motion at that state to within 1 % of each channel's
    largest acceleration, through depth changes and rudder steps (a depth ramp linear in h put
    errors of 10-22 % there)."""
    data = make_dataset("random", samples=8000, seed=3)
    assert len(data.run_starts) == 2  # the opening port turn is a run of its own
    vehicle = vehicle_of(get_plant("tanker"))
    _, targets = midpoint_pairs(data, vehicle)
    params = TANKER.default_parameters
    exact = []
    for run in data.runs():  # no pair across the start of a run
        middle = 0.5 * (run.states[1:] + run.states[:-1])
        depth = 0.5 * (run.water_depth[1:] + run.water_depth[:-1])
        exact += [tanker.derivatives(state, np.array([0.0, 0.0, h]), params)[:3]
                  for state, h in zip(middle, depth)]
    exact = np.array(exact)
    worst = np.max(np.abs(targets - exact), axis=0) / np.max(np.abs(exact), axis=0)
    assert np.all(worst < 0.01), worst


def test_random_recipe_records_the_plants_state_rates_at_the_samples():
    """Row k of the recorded state rates is the plant's rate at sample k: against the samples'
    own central differences, where the commands stay constant over both intervals and no run
    starts, the median error is below 1e-3 of each channel's largest rate (rows shifted by one
    sample err by ten times that on the velocities)."""
    data = make_dataset("random", samples=3000, seed=3)
    rates, states, dt = data.state_rates, data.states, data.sample_time
    assert rates.shape == states.shape
    k = np.arange(1, len(states) - 1)
    steady = (np.all(data.commands[k - 1] == data.commands[k], axis=1)
              & np.all(data.commands[k + 1] == data.commands[k], axis=1)
              & ~np.isin(k, data.run_starts) & ~np.isin(k + 1, data.run_starts))
    central = (states[k + 1] - states[k - 1]) / (2 * dt)
    scale = np.max(np.abs(rates), axis=0) + 1e-300
    error = np.median(np.abs(central - rates[k])[steady] / scale, axis=0)
    shifted = np.median(np.abs(central - rates[k + 1])[steady] / scale, axis=0)
    assert np.all(error < 1e-3), error
    assert np.all(shifted[:3] > 10 * error[:3]), (shifted, error)


def test_prbs_rudder_is_binary():
    data = make_dataset("prbs", samples=1000)
    assert set(np.round(np.abs(data.commands[:, 0]) / DEG, 9)) == {20.0}
    assert 0.3 < np.mean(data.commands[:, 0] > 0) < 0.7


def test_recipe_on_a_plant_fmu_equals_the_python_plant(tanker_fmu):
    on_fmu = make_dataset("prbs", samples=300, fmu=tanker_fmu)
    on_python = make_dataset("prbs", samples=300)
    np.testing.assert_allclose(on_fmu.states, on_python.states, rtol=1e-9, atol=1e-12)


def test_unknown_recipe_and_bad_settings_are_refused():
    with pytest.raises(ConfigurationError, match="unknown recipe 'sine'; allowed: seed000"):
        make_dataset("sine")
    with pytest.raises(ConfigurationError, match="bad settings"):
        make_dataset("prbs", amplitude=3)


def test_splits_are_contiguous_80_10_10_with_gaps():
    ranges = split_segments(3000, segments=20, gap=10)
    taken = {role: sum(b - a for a, b in pieces) for role, pieces in ranges.items()}
    total = sum(taken.values())
    assert taken["train"] / total == pytest.approx(0.8, abs=0.02)
    assert taken["validation"] / total == pytest.approx(0.1, abs=0.01)
    intervals = sorted((a, b, role) for role, pieces in ranges.items() for a, b in pieces)
    for (a0, b0, r0), (a1, b1, r1) in zip(intervals, intervals[1:]):
        assert b0 <= a1  # no overlap
        if r0 != r1:
            assert a1 - b0 >= 20  # a gap of at least 2 x 10 samples between splits
    with pytest.raises(ConfigurationError, match="too few"):
        split_segments(100)


def test_trial_csv_round_trip_and_schema_errors(tmp_path):
    data = make_dataset("prbs", samples=200)
    path = write_trial_csv(data, tmp_path / "trial.csv")
    loaded = read_trial_csv(path)
    np.testing.assert_array_equal(loaded.states, data.states)
    assert loaded.sample_time == 1.0 and loaded.commands is None
    lines = path.read_text().splitlines()
    header = lines[0].split(",")

    def write(text):
        target = tmp_path / "bad.csv"
        target.write_text(text)
        return target

    no_r = [",".join(v for i, v in enumerate(line.split(",")) if header[i] != "r")
            for line in lines]
    with pytest.raises(ConfigurationError, match=r"lacks column\(s\) r; required"):
        read_trial_csv(write("\n".join(no_r)))
    swapped = [lines[0], lines[1], lines[3], lines[2]] + lines[4:]
    with pytest.raises(ConfigurationError, match="line 4: time does not increase"):
        read_trial_csv(write("\n".join(swapped)))
    with_nan = lines[:5] + [lines[5].replace(lines[5].split(",")[2], "nan", 1)] + lines[6:]
    with pytest.raises(ConfigurationError, match="line 6: v is NaN"):
        read_trial_csv(write("\n".join(with_nan)))
    no_depth = [",".join(line.split(",")[:-1]) for line in lines]
    with pytest.raises(ConfigurationError, match="has no water_depth column: give the depth"):
        read_trial_csv(write("\n".join(no_depth)))
    assert np.all(read_trial_csv(write("\n".join(no_depth)), water_depth=50.0).water_depth == 50)


def test_dataset_rejects_nan_and_wrong_shapes():
    good = make_dataset("prbs", samples=50)
    states = good.states.copy()
    states[3, 2] = np.nan
    with pytest.raises(ConfigurationError, match="NaN"):
        datasets.Dataset(good.time, states, good.water_depth, 1.0, {})
    with pytest.raises(ConfigurationError, match="shape"):
        datasets.Dataset(good.time, good.states[:, :5], good.water_depth, 1.0, {})


def test_ship_recipes_are_froude_scaled_to_kvlcc2():
    """KVLCC2's random recipe is the tanker's in Froude-scaled time (the same draws, durations
    times sqrt(L / L_tanker), at its own approach shaft speed), in deep water only: its model is
    refused below h/T = 4."""
    tanker = make_dataset("random", samples=3000, seed=4)
    kvlcc2 = make_dataset("random", plant="kvlcc2", samples=3000, seed=4)
    scale = math.sqrt(7.0 / 304.8)
    assert kvlcc2.sample_time == pytest.approx(scale, rel=1e-12)
    np.testing.assert_array_equal(kvlcc2.commands[:, 0], tanker.commands[:, 0])
    approach = next(s.start for s in get_plant("kvlcc2").inputs
                    if s.name == "shaft_speed_command")
    np.testing.assert_allclose(kvlcc2.commands[:, 1], tanker.commands[:, 1] * approach / 80.0,
                               rtol=1e-12)
    np.testing.assert_allclose(kvlcc2.water_depth, 1000.0, rtol=1e-12)
    assert kvlcc2.recipe["draft"] == 0.46 and kvlcc2.recipe["plant"] == "kvlcc2"
    with pytest.raises(ConfigurationError, match="recipe 'seed000' is for tanker"):
        make_dataset("seed000", plant="kvlcc2")
