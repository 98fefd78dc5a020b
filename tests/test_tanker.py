"""Physics of the Esso 190k dwt tanker plant (Python model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plants import ConfigurationError, PlantDomainError, get_plant
from plants.base import replace_parameters
from plants.integrators import simulate
from plants.reference import simulate_reference
from plants.tanker import straight_line_speed
from validation.metrics import turning_circle_metrics

TANKER = get_plant("tanker")
P = TANKER.default_parameters
DEG = math.pi / 180


def fly(rudder_deg, depth, duration, step=1.0, shaft=80.0):
    x0 = TANKER.initial_state(np.array([0.0, shaft, depth]), P, {})
    inputs = np.tile([rudder_deg * DEG, shaft, depth], (int(duration / step), 1))
    trajectory = simulate(TANKER, P, x0, inputs, step, max_step=0.1)
    time = np.arange(len(trajectory)) * step
    names = ("time",) + TANKER.state_names + ("speed",)
    speed = np.hypot(trajectory[:, 0], trajectory[:, 1])
    return np.rec.fromarrays([time, *trajectory.T, speed], names=",".join(names))


def test_straight_line_equilibrium_speed_at_80_rpm_deep_water_is_8_2_m_s():
    speed = straight_line_speed(80.0, 1000.0, P)
    assert speed == pytest.approx(8.2, rel=0.01)
    # It is an equilibrium: surge acceleration vanishes there, and the shaft holds 80 rpm.
    state = TANKER.initial_state(np.array([0.0, 80.0, 1000.0]), P, {})
    rates = TANKER.derivatives(state, np.array([0.0, 80.0, 1000.0]), P)
    assert state[0] == pytest.approx(speed, rel=1e-12)
    assert abs(rates[0]) < 1e-10
    assert rates[7] == 0.0


def test_rk4_at_0_1_s_matches_scipy_reference_over_a_35_deg_turn():
    x0 = TANKER.initial_state(np.array([0.0, 80.0, 1000.0]), P, {})
    inputs = np.tile([35 * DEG, 80.0, 1000.0], (300, 1))  # 300 s of 1 s steps: rudder and turn
    rk4 = simulate(TANKER, P, x0, inputs, 1.0, max_step=0.1)
    reference = simulate_reference(TANKER, P, x0, inputs, 1.0)
    assert rk4[-1, 5] > math.pi / 2  # well into the turn
    scale = np.max(np.abs(reference), axis=0)
    relative = np.max(np.abs(rk4 - reference), axis=0) / scale
    assert np.all(relative < 1e-4), dict(zip(TANKER.state_names, relative))


def test_positive_rudder_turns_to_starboard():
    run = fly(10.0, 1000.0, 60.0)
    assert run["rudder_angle"][-1] > 0
    assert run["r"][-1] > 0 and run["psi"][-1] > 0 and run["y"][-1] > 0


def test_shallow_water_slows_the_ship_and_widens_the_turn():
    deep, shallow = 1000.0, 1.2 * P.draft
    assert straight_line_speed(80.0, shallow, P) < straight_line_speed(80.0, 2.0 * P.draft, P) \
        < straight_line_speed(80.0, deep, P)
    deep_turn = turning_circle_metrics(fly(35.0, deep, 900.0), P.length, 1.0)
    shallow_turn = turning_circle_metrics(fly(35.0, shallow, 900.0), P.length, 1.0)
    assert shallow_turn["tactical_diameter"] > 1.2 * deep_turn["tactical_diameter"]
    assert 2.0 < deep_turn["tactical_diameter_per_length"] < 5.0


def test_port_and_starboard_turns_differ_because_of_the_propeller_terms():
    starboard = turning_circle_metrics(fly(35.0, 1000.0, 900.0), P.length, 1.0)
    port = turning_circle_metrics(fly(-35.0, 1000.0, 900.0), P.length, -1.0)
    # Same order of size, but not mirror images (Y_T, N_T act in straight running too).
    assert port["tactical_diameter"] == pytest.approx(starboard["tactical_diameter"], rel=0.1)
    assert abs(port["tactical_diameter"] - starboard["tactical_diameter"]) > 1.0
    no_propeller = replace_parameters(P, {"YT": 0.0, "NT": 0.0})
    state = TANKER.initial_state(np.array([0.0, 80.0, 1000.0]), no_propeller, {})
    rates = TANKER.derivatives(state, np.array([0.0, 80.0, 1000.0]), no_propeller)
    assert rates[1] == 0.0 and rates[2] == 0.0
    rates = TANKER.derivatives(state, np.array([0.0, 80.0, 1000.0]), P)
    assert rates[2] != 0.0


def test_rudder_servo_is_rate_and_angle_limited():
    run = fly(90.0, 1000.0, 30.0, step=0.1)
    rate = np.diff(run["rudder_angle"]) / 0.1
    assert np.max(rate) == pytest.approx(2.33 * DEG, rel=1e-9)
    assert run["rudder_angle"][-1] <= 35 * DEG + 1e-12
    limited = replace_parameters(P, {"rudder_limit": 10 * DEG, "rudder_rate_limit": 5 * DEG})
    x0 = TANKER.initial_state(np.array([0.0, 80.0, 1000.0]), limited, {})
    trajectory = simulate(TANKER, limited, x0, np.tile([35 * DEG, 80.0, 1000.0], (100, 1)), 0.1)
    assert np.max(trajectory[:, 6]) <= 10 * DEG
    assert trajectory[-1, 6] == pytest.approx(10 * DEG, abs=1e-3 * DEG)  # 1 s lag at the end


def test_shaft_speed_follows_its_command_with_a_50_s_time_constant():
    x0 = TANKER.initial_state(np.array([0.0, 40.0, 1000.0]), P, {})
    trajectory = simulate(TANKER, P, x0, np.tile([0.0, 80.0, 1000.0], (50, 1)), 1.0)
    assert trajectory[-1, 7] == pytest.approx(80.0 - 40.0 * math.exp(-1.0), rel=1e-6)


@pytest.mark.parametrize("depth", [18.5, 18.46, 10.0, -5.0, math.nan])
def test_depth_at_or_below_18_5_m_is_refused(depth):
    state = TANKER.initial_state(np.array([0.0, 80.0, 1000.0]), P, {})
    with pytest.raises(PlantDomainError, match="water_depth"):
        TANKER.derivatives(state, np.array([0.0, 80.0, depth]), P)
    with pytest.raises(PlantDomainError, match="18.5 m"):
        straight_line_speed(80.0, depth, P)


@pytest.mark.parametrize("surge", [0.0, -1.0])
def test_non_positive_surge_speed_is_refused(surge):
    state = np.array([surge, 0, 0, 0, 0, 0, 0, 80.0])
    with pytest.raises(PlantDomainError, match="u > 0"):
        TANKER.derivatives(state, np.array([0.0, 80.0, 1000.0]), P)


@pytest.mark.parametrize("changes", [{"rudder_limit": 0.0}, {"rudder_rate_limit": -1.0},
                                     {"shaft_speed_limit": math.inf}, {"no_such_thing": 1.0}])
def test_impossible_parameters_are_refused(changes):
    with pytest.raises(ConfigurationError):
        replace_parameters(P, changes)


def test_captive_forces_satisfy_the_rigid_body_equations_in_free_motion():
    run = fly(20.0, 1.2 * P.draft, 120.0)
    state = np.array([run[name][-1] for name in TANKER.state_names])
    inputs = np.array([20 * DEG, 80.0, 1.2 * P.draft])
    u_dot, v_dot, r_dot = TANKER.derivatives(state, inputs, P)[:3]
    u, v, r = state[:3]
    x, y, n = TANKER.hydrodynamic_forces((u, v, r, u_dot, v_dot, r_dot), state[6], state[7],
                                         inputs[2], P)
    iz = P.mass * (P.yaw_radius_of_gyration * P.length) ** 2
    assert x == pytest.approx(P.mass * (u_dot - v * r), rel=1e-9)
    assert y == pytest.approx(P.mass * (v_dot + u * r), rel=1e-9)
    assert n == pytest.approx(iz * r_dot, rel=1e-9)
