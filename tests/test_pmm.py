"""Captive (PMM) tests: prescribed motions, the captive FMU, Fourier derivatives, force
surrogates."""

from __future__ import annotations

import math
import zipfile
from xml.etree import ElementTree

import numpy as np
import onnxruntime as ort
import pytest
from fmpy.validation import validate_fmu

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.plants import get_plant
from vesselfmu.plants.tanker import straight_line_speed
from vesselfmu.surrogates.captive import ForceSurrogate
from vesselfmu.surrogates.identifiers import make_identifier
from vesselfmu.surrogates.model_metadata import CAPTIVE, SurrogateMetadata
from vesselfmu.validation.pmm import (KNOT, PMMRun, fly_captive, linear_derivatives, run_inputs,
                            seed001_matrix, self_propulsion_speed, split_runs, stack)

TANKER = get_plant("tanker")
P = TANKER.default_parameters


@pytest.fixture(scope="module")
def captive_fmu(tmp_path_factory):
    return build_plant_fmu("tanker", tmp_path_factory.mktemp("captive") / "captive.fmu",
                           captive=True)


def test_prescribed_motions_follow_their_definitions():
    U = 16 * KNOT
    t, sway = PMMRun("pure_sway", U, 2.0, amplitude=10, frequency=0.4).kinematics(P.length)
    w = 0.4 * U / P.length
    assert np.max(sway["v"]) == pytest.approx(U * math.tan(math.radians(10)), rel=1e-3)
    np.testing.assert_allclose(sway["v_dot"], -w * w * (U * math.tan(math.radians(10)) / w)
                               * np.sin(w * t), atol=1e-12)
    t, yaw = PMMRun("pure_yaw", U, 2.0, amplitude=15, frequency=0.8).kinematics(P.length)
    w = 0.8 * U / P.length
    np.testing.assert_allclose(yaw["r"], -math.radians(15) * w * np.sin(w * t), atol=1e-15)
    assert np.all(yaw["v"] == 0.0)
    _, drift = PMMRun("static_drift", U, 1.2, drift=10).kinematics(P.length)
    assert drift["v"][0] == pytest.approx(-U * math.sin(math.radians(10)))
    assert len(seed001_matrix()) == 126



def test_course_over_ground_is_the_direction_of_the_path():
    """Static drift: heading at the drift angle, course along the carriage; pure sway: the
    course is the slope of the swaying path (atan of dy/dt over U); pure yaw: ship tangent to
    its path, course = heading."""
    U = 11 * KNOT
    drift = PMMRun("static_drift", U, 2.0, drift=-5).carriage_path(P.length)
    np.testing.assert_allclose(drift["psi"], math.radians(-5), atol=1e-15)
    np.testing.assert_allclose(drift["course"], 0.0, atol=1e-15)
    sway = PMMRun("pure_sway", U, 2.0, amplitude=10, frequency=0.8)
    t, _ = sway.kinematics(P.length)
    path = sway.carriage_path(P.length)
    slope = np.gradient(path["y"], t, edge_order=2) / U
    np.testing.assert_allclose(path["course"], np.arctan(slope), atol=2e-3)
    assert np.max(path["course"]) == pytest.approx(math.radians(10), rel=1e-6)
    yaw = PMMRun("pure_yaw", U, 1.2, amplitude=15, frequency=0.4).carriage_path(P.length)
    np.testing.assert_allclose(yaw["course"], yaw["psi"], atol=1e-15)

def test_self_propulsion_speed_inverts_the_straight_line_speed():
    assert self_propulsion_speed(straight_line_speed(80.0, 1000.0, P), 1000.0, P) == \
        pytest.approx(80.0, abs=1e-6)
    rpm = self_propulsion_speed(4.0, 1.2 * P.draft, P)
    assert straight_line_speed(rpm, 1.2 * P.draft, P) == pytest.approx(4.0, rel=1e-9)
    assert self_propulsion_speed(20.0, 1000.0, P) == P.shaft_speed_limit


def test_captive_fmu_validates_with_direct_feedthrough_and_equals_the_plant(captive_fmu):
    assert validate_fmu(str(captive_fmu)) == []
    with zipfile.ZipFile(captive_fmu) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    assert all(u.get("dependencies") for u in root.find("ModelStructure").find("Outputs"))
    runs = [PMMRun("pure_yaw", 11 * KNOT, 1.2, amplitude=10, frequency=0.8),
            PMMRun("yaw_drift", 6 * KNOT, 2.0, drift=-5, amplitude=10, frequency=0.4)]
    for result in fly_captive(captive_fmu, runs, TANKER):
        expected = [TANKER.hydrodynamic_forces(row[:6], row[6], row[7], row[8], P)
                    for row in result["inputs"]]
        np.testing.assert_allclose(result["forces"], expected, rtol=1e-12)


def test_fourier_derivatives_recover_the_added_mass_of_the_model(captive_fmu):
    runs = [PMMRun("pure_sway", 16 * KNOT, ratio, amplitude=5, frequency=0.4)
            for ratio in (2.0, 1.2)]
    derivatives = linear_derivatives(fly_captive(captive_fmu, runs, TANKER), P.length)
    for ratio in (2.0, 1.2):
        z = 1.0 / (ratio - 1.0)
        added = (1.0 - (P.m22 - P.Yvdotz * z)) * P.mass / P.length ** 3
        assert derivatives[f"hT{ratio:g}_U16kn"]["Y_vdot"] == pytest.approx(added, rel=5e-3)
    assert derivatives["hT1.2_U16kn"]["Y_v"] < 2 * derivatives["hT2_U16kn"]["Y_v"] < 0


def test_force_surrogate_onnx_and_fmu_equal_predict(captive_fmu, tmp_path):
    runs = [r for r in seed001_matrix(speeds_kn=(11.0,), depth_ratios=(2.0,))]
    flown = fly_captive(captive_fmu, runs, TANKER)
    roles = split_runs(flown)
    surrogate = ForceSurrogate(make_identifier("linear"), P.length, P.draft)
    surrogate.fit(*stack(roles["train"]))
    x, _ = stack(roles["test"])
    model = surrogate.to_onnx(SurrogateMetadata(
        kind=CAPTIVE, plant="tanker", identifier={"name": "linear"}, inputs={}, outputs={},
        units={}, envelope=surrogate.envelope_, recipe={}, dataset_sha256="", metrics={},
        draft=P.draft))
    session = ort.InferenceSession(model, providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(session.run(None, {"kinematics": x})[0], surrogate.predict(x),
                               rtol=1e-10)
    (tmp_path / "force.onnx").write_bytes(model)
    fmu = build_surrogate_fmu(tmp_path / "force.onnx", tmp_path / "force.fmu")
    assert validate_fmu(str(fmu)) == []
    predicted = fly_captive(fmu, [r["run"] for r in roles["test"]], TANKER)
    np.testing.assert_allclose(np.concatenate([p["forces"] for p in predicted]),
                               surrogate.predict(x), rtol=1e-10)
    t, rows = run_inputs(roles["test"][0]["run"], TANKER)
    assert rows.shape == (len(t), 9)
