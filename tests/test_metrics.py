"""Manoeuvre metrics and IMO criteria on synthetic tracks with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vesselfmu.validation import criteria
from vesselfmu.validation.metrics import (crossing, depth_metrics, extremum, fit_circle,
                                          spiral_metrics, turning_circle_metrics, zigzag_metrics)


def circle_track(radius, speed, side, heading0=0.3, duration=None, dt=0.7):
    """A ship entering a circle of ``radius`` at once from (100, -50), heading ``heading0``."""
    rate = speed / radius
    duration = duration or 2.2 * 2 * math.pi / rate
    t = np.arange(0.0, duration, dt)
    theta = rate * t
    along, across = radius * np.sin(theta), side * radius * (1 - np.cos(theta))
    c, s = math.cos(heading0), math.sin(heading0)
    x = 100 + along * c - across * s
    y = -50 + along * s + across * c
    names = "time,x,y,psi,r,speed"
    return np.rec.fromarrays([t, x, y, heading0 + side * theta, side * rate * np.ones_like(t),
                              speed * np.ones_like(t)], names=names)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_circle_gives_advance_transfer_and_diameters_of_the_circle(side):
    track = circle_track(radius=400.0, speed=4.0, side=side)
    m = turning_circle_metrics(track, length=200.0, side_sign=side)
    # Linear interpolation of a sampled circle: tolerance well below a sample spacing (2.8 m).
    assert m["advance"] == pytest.approx(400.0, abs=0.5)
    assert m["transfer"] == pytest.approx(400.0, abs=0.5)
    assert m["tactical_diameter"] == pytest.approx(800.0, abs=0.5)
    assert m["tactical_diameter_per_length"] == pytest.approx(4.0, abs=0.003)
    assert m["steady_turning_diameter"] == pytest.approx(800.0, rel=1e-9)
    assert m["steady_speed_ratio"] == pytest.approx(1.0)
    assert m["time_to_90"] == pytest.approx(0.5 * math.pi * 100.0, rel=1e-3)
    assert m["steady_yaw_rate"] == pytest.approx(math.degrees(0.01))


def test_short_turn_has_no_steady_values():
    track = circle_track(radius=400.0, speed=4.0, side=1.0, duration=250.0)  # 143 deg
    m = turning_circle_metrics(track, length=200.0, side_sign=1.0)
    assert m["tactical_diameter"] is None and m["steady_turning_diameter"] is None
    assert m["advance"] == pytest.approx(400.0, abs=0.5)


def test_fit_circle_recovers_centre_and_radius():
    angle = np.linspace(0.0, 1.5 * math.pi, 50)
    assert fit_circle(3 + 7 * np.cos(angle), -2 + 7 * np.sin(angle)) == pytest.approx((3, -2, 7))


def test_crossing_and_extremum_are_interpolated_between_samples():
    t = np.arange(0.0, 10.0, 1.0)
    assert crossing(t, 2.0 * t, 5.0) == (2.5, 2.5)
    assert crossing(t, 2.0 * t, 50.0) is None
    signal = -(t - 4.3) ** 2 + 9.0
    when, value = extremum(t, signal, 0, len(t), 1.0)
    assert (when, value) == pytest.approx((4.3, 9.0))


@pytest.mark.parametrize("first_sign", [1.0, -1.0])
def test_sinusoidal_heading_gives_its_overshoots_and_period(first_sign):
    """Heading change A sin(w t) (deg), executed when it crosses +-trigger: overshoot is
    A - trigger."""
    amplitude, trigger, omega, dt = 17.0, 10.0, 2 * math.pi / 400.0, 0.1
    t = np.arange(0.0, 1200.0, dt)
    change = first_sign * amplitude * np.sin(omega * t)
    speed = 5.0 * np.ones_like(t)
    series = np.rec.fromarrays([t, np.radians(change), speed], names="time,psi,speed")
    crossing_time = math.asin(trigger / amplitude) / omega
    executes = [(0.0, first_sign)]
    for k in range(4):  # execute at the first sample past each trigger crossing
        exact = crossing_time + k * 200.0
        executes.append((math.ceil(exact / dt) * dt, first_sign * (-1) ** (k + 1)))
    m = zigzag_metrics(series, executes, trigger, first_sign)
    assert m["first_overshoot"] == pytest.approx(amplitude - trigger, abs=1e-6)
    assert m["second_overshoot"] == pytest.approx(amplitude - trigger, abs=1e-6)
    assert len(m["overshoots"]) == 4
    assert m["initial_turning_time"] == pytest.approx(crossing_time, abs=1e-3)
    assert m["initial_turning_distance"] == pytest.approx(5.0 * crossing_time, abs=1e-2)
    assert m["period"] == pytest.approx(400.0, abs=1e-3)
    assert m["time_to_check_yaw"] == pytest.approx(100.0 - executes[1][0], abs=1e-3)


def test_imo_overshoot_limits_follow_l_over_v():
    assert criteria.zigzag_10_first_overshoot_limit(100.0, 20.0) == 10.0   # L/V = 5 s
    assert criteria.zigzag_10_first_overshoot_limit(200.0, 10.0) == 15.0   # L/V = 20 s
    assert criteria.zigzag_10_first_overshoot_limit(304.8, 8.2) == 20.0    # L/V = 37 s
    assert criteria.zigzag_10_second_overshoot_limit(100.0, 20.0) == 25.0
    assert criteria.zigzag_10_second_overshoot_limit(200.0, 10.0) == 32.5
    assert criteria.zigzag_10_second_overshoot_limit(304.8, 8.2) == 40.0


def test_criteria_pass_and_fail():
    metrics = {"advance_per_length": 4.6, "tactical_diameter_per_length": 3.0}
    advance, tactical = criteria.evaluate("turning_circle", metrics, 300.0, 8.0, deep=True)
    assert advance.passed is False and tactical.passed is True
    first, = criteria.evaluate("zigzag20", {"first_overshoot": 24.9}, 300.0, 8.0, deep=False)
    assert first.passed is True and first.applies is False


def test_a_zigzag_that_failed_at_its_first_step_has_no_metrics():
    series = np.rec.fromarrays([np.zeros(1), np.zeros(1), np.full(1, 5.0)],
                               names="time,psi,speed")
    m = zigzag_metrics(series, [(0.0, 1.0)], 10.0, 1.0)
    assert m["first_overshoot"] is None and m["overshoots"] == [] and m["period"] is None


def test_spiral_takes_the_mean_of_each_hold_s_last_quarter_and_measures_the_loop():
    levels, hold = (40.0, 0.0, -40.0, 0.0, 40.0), 20.0
    t = np.arange(0.0, hold * len(levels) + 1e-9, 0.5)
    # The output at the end of a hold is the response to that hold's level (inputs are held
    # over [t_k, t_k+1)).
    step = np.clip(np.ceil(t / hold).astype(int) - 1, 0, len(levels) - 1)
    steady = np.array([4.0, 0.5, -4.0, -0.5, 4.0])[step]  # deg/s: a loop of 1 deg/s at 0
    settling = np.exp(-(t - step * hold) / 2.0)  # each hold starts away from its steady rate
    r = np.radians(steady + 3.0 * settling)
    series = np.rec.fromarrays([t, r], names="time,r")
    metrics = spiral_metrics(series, levels, hold)
    assert metrics["steady_yaw_rates"] == pytest.approx(
        [4.0, 0.5, -4.0, -0.5, 4.0], abs=3.0 * math.exp(-7.5))
    assert metrics["loop_width"] == pytest.approx(1.0, abs=0.01)


def test_depth_metrics_give_the_final_and_the_largest_change_with_their_sign():
    z = 20.0 + np.array([0.0, 0.5, 1.5, -2.5, -1.0])
    metrics = depth_metrics(np.rec.fromarrays([z], names="z"))
    assert metrics == {"depth_change": -1.0, "largest_depth_change": -2.5}


def test_reports_print_absurd_relative_errors_as_beyond_1000_percent_and_small_ones_nonzero():
    from vesselfmu.validation.report.common import fmt_percent
    assert fmt_percent(1.4e94) == "> 1000" and fmt_percent(-2.5e3) == "< -1000"
    assert fmt_percent(999.994) == "999.99" and fmt_percent(-12.345) == "-12.35"
    assert fmt_percent(None) == "n/a" and fmt_percent(math.inf) == "n/a"
    # and never a non-zero error as zero
    assert fmt_percent(0.0027) == "2.7e-03" and fmt_percent(0.0) == "0.00"
    assert fmt_percent(0.005) == "0.01" and fmt_percent(-4e-7, 3) == "-4.0e-07"
