"""The vectored-thrust AUV: steady speed, steering signs, roll suppression, FMU through fmpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import PlantDomainError, get_plant
from vesselfmu.plants.auv import hull_model
from vesselfmu.plants.integrators import simulate

PLANT = get_plant("auv")
P = PLANT.default_parameters


def _run(thrust, yaw, pitch, seconds=40.0):
    start = PLANT.initial_state(np.array([thrust, 0.0, 0.0]), P, {"initial_depth": 20.0})
    return start, simulate(PLANT, P, start, np.tile([thrust, yaw, pitch], (int(seconds / 0.1), 1)),
                           0.1, 0.02)


def test_spheroid_mass_and_steady_straight_running():
    model = hull_model(P)
    assert model.mass == pytest.approx(4 / 3 * math.pi * 1026 * 0.8 * 0.095 ** 2, rel=1e-12)
    start, run = _run(20.0, 0.0, 0.0)
    # Steady speed: 20 N equals the frontal drag 1/2 rho U^2 C_D (pi d^2 / 4), C_D = 0.42, plus the
    # low-speed linear damping (m + A_11) / T_surge exp(-3 U) U, recomputed here from the docstring.
    speed = start[0]
    drag = 0.5 * 1026 * speed ** 2 * 0.42 * math.pi * 0.095 ** 2
    damping = (model.rigid[0, 0] + model.added[0, 0]) / 20.0 * math.exp(-3 * speed) * speed
    assert drag + damping == pytest.approx(20.0, rel=1e-9)
    assert abs(run[-1, 0] - start[0]) < 1e-6 and abs(run[-1, 8] - 20.0) < 1e-3
    assert abs(run[-1, 11]) < 1e-6  # no yaw without deflection (the heel couples a trace in)


def test_deflections_steer_in_the_documented_sense():
    _, starboard = _run(20.0, 0.2, 0.0)
    _, port = _run(20.0, -0.2, 0.0)
    assert starboard[-1, 5] > 0.05 and starboard[-1, 11] > 1.0  # yaw rate, heading
    assert port[-1, 5] == pytest.approx(-starboard[-1, 5], rel=0.05)
    _, up = _run(20.0, 0.0, 0.1, seconds=15.0)
    assert up[-1, 10] > 0.1 and up[-1, 8] < 20.0  # nose up, rising (z is down)


def test_roll_is_suppressed_by_the_metacentric_height():
    _, run = _run(40.0, 0.3, 0.0)
    assert 0.0 < np.max(np.abs(run[:, 9])) < 0.2  # thruster torque and turning heel: small


def test_bad_inputs_and_singular_pitch_are_refused():
    with pytest.raises(PlantDomainError, match="finite"):
        PLANT.check_inputs(np.array([math.nan, 0.0, 0.0]), P)
    state = np.zeros(15)
    state[10] = math.pi / 2
    with pytest.raises(PlantDomainError, match="singular"):
        PLANT.derivatives(state, np.array([10.0, 0.0, 0.0]), P)


def test_fmu_validates_and_equals_the_python_plant(tmp_path):
    fmu = build_plant_fmu("auv", tmp_path / "auv.fmu")
    assert validate_fmu(str(fmu)) == []
    signal = np.array([(0.0, 25.0, 0.15, -0.05), (30.0, 25.0, 0.15, -0.05)],
                      dtype=[("time", float), ("thrust_command", float),
                             ("thrust_yaw_command", float), ("thrust_pitch_command", float)])
    names = ["u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi"]
    result = simulate_fmu(str(fmu), stop_time=30.0, output_interval=0.1, input=signal,
                          output=names)
    start = PLANT.initial_state(np.array([25.0, 0.15, -0.05]), P, {})
    python = simulate(PLANT, P, start, np.tile([25.0, 0.15, -0.05], (300, 1)), 0.1, 0.1)
    for i, name in enumerate(names):
        scale = np.max(np.abs(python[:, i])) + 1e-12
        assert np.max(np.abs(result[name] - python[:, i])) / scale < 1e-9, name
