"""KVLCC2 by the MMG standard method: self-propulsion, manoeuvres, and the peer shipmmg.

shipmmg 0.0.11 (pinned in the test extra) is run on identical settings. Where the two
formulations coincide (no wake variation with drift, centre of gravity at midship) they agree to
integration accuracy; with the standard parameter set they differ by about 1 % in the turning
circle, for two documented reasons: shipmmg computes U and beta from v - r x_G although its v
is the midship sway velocity (we use the midship v throughout), and its wake is
w_P0 exp(-4 beta_P^2) where the standard method has (1 - w_P) = (1 - w_P0)(1 + (1 -
exp(-C_1 |beta_P|))(C_2 - 1)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from shipmmg import mmg_3dof as shipmmg

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.plants import PlantDomainError, get_plant
from vesselfmu.plants.base import replace_parameters
from vesselfmu.plants.integrators import simulate
from vesselfmu.plants.kvlcc2 import APPROACH_SPEED, mmg_forces
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation import campaign
from vesselfmu.validation.comparison import compare
from vesselfmu.validation.metrics import turning_circle_metrics

PLANT = get_plant("kvlcc2")
DEG = math.pi / 180


def _shipmmg_run(p, rudder, rpm, u0, dt):
    """shipmmg's simulation of the same ship fed our rudder and shaft histories."""
    length, draft, rho, mass = p.length, p.draft, p.water_density, p.mass
    half = 0.5 * rho * length * length * draft
    t = np.arange(len(rudder)) * dt
    solution = shipmmg.simulate(
        L_pp=length, B=p.beam, d=draft, x_G=p.centre_of_gravity, D_p=p.propeller_diameter,
        m=mass, I_zG=mass * (p.yaw_radius_of_gyration * length) ** 2, A_R=p.rudder_area,
        η=p.propeller_diameter / p.rudder_height, m_x=p.m_x * half, m_y=p.m_y * half,
        J_z=p.J_z * half * length ** 2, f_α=p.f_alpha, ϵ=p.epsilon, t_R=p.t_R,
        x_R=p.x_R * length, a_H=p.a_H, x_H=p.x_H * length, γ_R_minus=p.gamma_R_minus,
        γ_R_plus=p.gamma_R_plus, l_R=p.l_R, κ=p.kappa, t_P=p.t_P, w_P0=p.w_P0, x_P=p.x_P,
        k_0=p.k0, k_1=p.k1, k_2=p.k2, R_0_dash=p.R_0, X_vv_dash=p.X_vv, X_vr_dash=p.X_vr,
        X_rr_dash=p.X_rr, X_vvvv_dash=p.X_vvvv, Y_v_dash=p.Y_v, Y_r_dash=p.Y_r,
        Y_vvv_dash=p.Y_vvv, Y_vvr_dash=p.Y_vvr, Y_vrr_dash=p.Y_vrr, Y_rrr_dash=p.Y_rrr,
        N_v_dash=p.N_v, N_r_dash=p.N_r, N_vvv_dash=p.N_vvv, N_vvr_dash=p.N_vvr,
        N_vrr_dash=p.N_vrr, N_rrr_dash=p.N_rrr, time_list=t, δ_list=rudder,
        nps_list=rpm / 60.0, u0=u0, ρ=rho, method="DOP853", rtol=1e-10, atol=1e-12)
    return solution.sol(t).T


def _turn(overrides, shaft=None, steps=2000, dt=0.1):
    """Our 35 deg starboard turn and shipmmg's replay of its rudder and shaft histories."""
    p = replace_parameters(PLANT.default_parameters, overrides)
    shaft = PLANT.input_start("shaft_speed_command") if shaft is None else shaft
    start = PLANT.initial_state(np.array([0.0, shaft, 1000.0]), p, {})
    ours = simulate(PLANT, p, start, np.tile([35 * DEG, shaft, 1000.0], (steps, 1)), dt, 0.01)
    return p, ours, _shipmmg_run(p, ours[:, 6], ours[:, 7], start[0], dt)


def _turning(states, p, dt=0.1):
    series = np.rec.fromarrays([np.arange(len(states)) * dt, states[:, 3], states[:, 4],
                                states[:, 5], states[:, 2], np.hypot(states[:, 0], states[:, 1])],
                               names="time,x,y,psi,r,speed")
    return turning_circle_metrics(series, p.length, 1.0)


def test_approach_is_the_self_propulsion_point_of_shipmmg_too():
    """shipmmg, fed our approach shaft speed from 1.179 m/s straight ahead, keeps the speed
    (100 s: |du| < 1e-9 m/s); half a percent more or fewer rpm accelerate or slow it by
    millimetres per second, and a peer test's 17.95 rps would drive the model much faster."""
    p = PLANT.default_parameters
    shaft = PLANT.input_start("shaft_speed_command")
    start = PLANT.initial_state(np.array([0.0, shaft, 1000.0]), p, {})
    assert start[0] == pytest.approx(APPROACH_SPEED, rel=1e-10) and APPROACH_SPEED == 1.179

    def speed_change(rpm, steps=1000):
        run = _shipmmg_run(p, np.zeros(steps), np.full(steps, rpm), APPROACH_SPEED, 0.1)
        return run[-1, 0] - APPROACH_SPEED

    assert abs(speed_change(shaft)) < 1e-9
    assert speed_change(1.005 * shaft) > 3e-3 and speed_change(0.995 * shaft) < -3e-3
    assert speed_change(17.95 * 60) > 0.3


def test_agrees_with_shipmmg_where_the_formulations_coincide():
    _, ours, theirs = _turn({"centre_of_gravity": 0.0, "w_P0": 0.0, "wake_C2_plus": 1.0,
                             "wake_C2_minus": 1.0}, shaft=900.0)
    scale = np.max(np.abs(ours[:, :6]), axis=0)
    # What remains (1e-5 of x after 200 s) is shipmmg's cubic spline through the sampled rudder
    # history where ours follows the servo exactly; the documented differences are 1e-2.
    assert np.max(np.abs(ours[:, :6] - theirs[:, :6]) / scale) < 5e-5


@pytest.mark.parametrize("overrides, what, bounds", [
    ({}, "both differences", (0.015, 0.015, 0.035)),
    ({"w_P0": 0.0, "wake_C2_plus": 1.0, "wake_C2_minus": 1.0}, "U and beta from v - r x_G",
     (0.005, 0.005, 0.005)),
    ({"centre_of_gravity": 0.0}, "wake model", (0.015, 0.015, 0.035)),
])
def test_documented_differences_from_shipmmg_stay_small(overrides, what, bounds):
    """Measured (35 deg turn to starboard): advance -1.2 %, tactical diameter +1.2 %, steady
    diameter +3.1 % with both differences; -0.3, -0.4, -0.4 % from U and beta alone. Each
    difference is there (> 0.1 %) and within the bound given here."""
    p, ours, theirs = _turn(overrides)
    mine, peer = _turning(ours, p), _turning(theirs, p)
    for key, bound in zip(("advance", "tactical_diameter", "steady_turning_diameter"), bounds):
        difference = abs(mine[key] - peer[key]) / peer[key]
        assert 1e-3 < difference < bound, (what, key, mine[key], peer[key])


def test_fmu_turning_circle_and_zigzags(tmp_path):
    fmu = build_plant_fmu("kvlcc2", tmp_path / "kvlcc2.fmu")
    assert validate_fmu(str(fmu)) == []
    params = PLANT.default_parameters
    pairs = campaign.standard_scenarios(params, PLANT.input_start("shaft_speed_command"))
    assert {ratio for ratio, _ in pairs} == {None}  # a deep-water model: no shallow cases
    results = {(r.scenario.name): r.metrics for r in campaign.fly(fmu, pairs, params.length,
                                                                 progress=lambda text: None)}
    turn = results["turn35_starboard"]
    # Yasukawa & Yoshimura (2015): KVLCC2 35 deg turn, advance and tactical diameter about 3 L.
    assert 2.8 < turn["advance_per_length"] < 3.4
    assert 2.8 < turn["tactical_diameter_per_length"] < 3.5
    assert turn["steady_speed_ratio"] < 0.5
    for side in ("starboard", "port"):
        first = results[f"zigzag10_10_{side}"]["first_overshoot"]
        assert 3.0 < first < 10.0
        assert results[f"zigzag20_20_{side}"]["first_overshoot"] > first


def test_shallow_water_and_astern_motion_are_refused():
    p = PLANT.default_parameters
    with pytest.raises(PlantDomainError, match="deep-water model"):
        PLANT.derivatives(np.array([1.0, 0, 0, 0, 0, 0, 0, 700.0]), np.array([0, 700.0, 1.0]), p)
    with pytest.raises(PlantDomainError, match="ahead motion only"):
        mmg_forces(-0.1, 0.0, 0.0, 0.0, 700.0, p)


def test_a_surrogate_of_kvlcc2_flies_its_zigzags_like_the_plant(tmp_path):
    """The ship recipes Froude-scaled to the 7 m model, the prime-system surrogate, its FMU
    against the plant FMU in closed loop (own controllers) on 10/10 and 20/20 zig-zags."""
    trained = train_surrogate("mlp-lbfgs", make_dataset("random", plant="kvlcc2", samples=30000,
                                                        seed=1),
                              plant="kvlcc2", hyper_parameters={"hidden": (32, 32),
                                                                "max_epochs": 40})
    save(trained, tmp_path / "kvlcc2.onnx")
    surrogate = build_surrogate_fmu(tmp_path / "kvlcc2.onnx", tmp_path / "surrogate.fmu")
    plant = build_plant_fmu("kvlcc2", tmp_path / "kvlcc2.fmu")
    params = PLANT.default_parameters
    pairs = campaign.standard_scenarios(params, PLANT.input_start("shaft_speed_command"),
                                        manoeuvres=("zigzag10_10", "zigzag20_20"))
    for c in compare(plant, surrogate, pairs, params.length, progress=lambda text: None):
        assert c["failures"] == {"closed_loop": None, "replay": None}
        assert c["fraction_in_envelope"] == 1.0, c["scenario"]  # deep water: z constant
        for name in ("first_overshoot", "second_overshoot"):
            assert abs(c["index_errors"][name]["relative_error_percent"]) < 10.0, \
                (c["scenario"], name, c["index_errors"][name])
