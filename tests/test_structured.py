"""The physics-structured identifiers: ``abkowitz`` recovers a known manoeuvring model's terms
with honest standard errors, and on the tanker it flies as its plant does; ``hybrid`` closes
what the library cannot say."""

from __future__ import annotations

import json
import math

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from vesselfmu.plants import ConfigurationError
from vesselfmu.surrogates.identifiers import make_identifier
from vesselfmu.surrogates.identifiers.abkowitz import INPUTS

NAMES = ("v_over_U", "r_L_over_U", "rudder_angle", "n_L_over_U", "depth_parameter",
         "froude_number")


def _prime_inputs(rng, n):
    v = rng.uniform(-0.3, 0.3, n)
    r = rng.uniform(-0.6, 0.6, n)
    delta = rng.uniform(-0.61, 0.61, n)
    n_prime = rng.uniform(0.8, 1.6, n)
    z = np.where(rng.random(n) < 0.4, 0.0185, rng.uniform(0.0185, 6.0, n))
    froude = rng.uniform(0.05, 0.15, n)
    return np.column_stack([v, r, delta, n_prime, z, froude])


def _known_sparse_model(rng):
    """Prime inputs and the noise-free accelerations of named terms written by hand (not
    through the library's code): (inputs, {term: value}, accelerations)."""
    x = _prime_inputs(rng, 20000)
    v, r, d, n, z = (x[:, i] for i in range(5))
    u = np.sqrt(1.0 - v ** 2)
    truth = {
        "X_0": -0.02, "X_vv": 0.3, "X_rr": 0.05, "X_nn": 0.015, "X_deltadelta": -0.04,
        "Y_v": -0.45, "Y_r": 0.12, "Y_delta": 0.08, "Y_vvv": -1.2, "Y_vvr": 0.6, "Y_v_z": -0.2,
        "Y_nn_delta": 0.03, "N_v": -0.15, "N_r": -0.07, "N_delta": -0.04, "N_rrr": -0.03,
        "N_vrr": 0.1, "N_r_zz": -0.004, "N_un_delta": -0.02,
    }
    x_dot = (truth["X_0"] + truth["X_vv"] * v * v + truth["X_rr"] * r * r
             + truth["X_nn"] * n * n + truth["X_deltadelta"] * d * d)
    y_dot = (truth["Y_v"] * v + truth["Y_r"] * r + truth["Y_delta"] * d
             + truth["Y_vvv"] * v ** 3 + truth["Y_vvr"] * v * v * r + truth["Y_v_z"] * v * z
             + truth["Y_nn_delta"] * n * n * d)
    n_dot = (truth["N_v"] * v + truth["N_r"] * r + truth["N_delta"] * d
             + truth["N_rrr"] * r ** 3 + truth["N_vrr"] * v * r * r
             + truth["N_r_zz"] * r * z * z + truth["N_un_delta"] * u * n * d)
    return x, truth, np.column_stack([x_dot, y_dot, n_dot])


def test_abkowitz_recovers_a_known_sparse_model_with_its_standard_errors():
    """The known model's accelerations plus white noise of known size: the selected terms are
    those used, each within four standard errors of its true value, and the standard errors
    match the noise."""
    rng = np.random.default_rng(11)
    x, truth, exact = _known_sparse_model(rng)
    noise = 1e-3
    y = exact + rng.normal(0.0, noise, exact.shape)
    model = make_identifier("abkowitz").fit(x, y, input_names=NAMES)
    found = model.coefficients()
    for name, value in truth.items():
        assert name in found, f"{name} not selected"
        estimate, error = found[name]
        assert 0 < error < 0.2 * abs(value), (name, estimate, error)
        assert abs(estimate - value) < 4.0 * error + 1e-9, (name, estimate, value, error)
    spurious = {k: v for k, v in found.items() if k not in truth}
    # A spurious term, if kept, is one the data cannot tell from zero.
    assert all(abs(value) < 5.0 * error for value, error in spurious.values()), spurious
    residual = y - model.predict(x)
    assert np.std(residual) == pytest.approx(noise, rel=0.05)


def test_abkowitz_keeps_every_term_on_exact_accelerations_and_recovers_the_model():
    """The known model's accelerations without noise (as a simulated plant's): no threshold
    (the grid's least, 0), every term the data tell apart kept; the fit reproduces the
    accelerations to 1e-4 of their spread, and each used term comes back within 1 % (the
    library's near-collinear families share a little of each other's force)."""
    x, truth, exact = _known_sparse_model(np.random.default_rng(11))
    model = make_identifier("abkowitz").fit(x, exact, input_names=NAMES)
    assert set(model.summary_["thresholds"].values()) == {0.0}
    assert min(model.summary_["selected_terms"].values()) > 10 * len(truth)
    misfit = np.max(np.abs(model.predict(x) - exact), axis=0) / np.std(exact, axis=0)
    assert np.all(misfit < 1e-4), misfit
    found = model.coefficients()
    for name, value in truth.items():
        assert found[name][0] == pytest.approx(value, rel=0.01), name


def test_abkowitz_ridge_on_exact_accelerations_is_least_where_the_library_spans_the_forces():
    """On exact accelerations the ridge is cross-validated among small ones: the least where the
    library writes the forces exactly (near-collinear terms then differ by the signal itself),
    a larger one where a sway force and yaw moment lie outside it (tanh of 20 v'), which the
    least would let near-collinear terms take up with large opposite coefficients."""
    from vesselfmu.surrogates.identifiers.abkowitz import RIDGES_EXACT
    x, _, exact = _known_sparse_model(np.random.default_rng(11))
    spanned = make_identifier("abkowitz").fit(x, exact, input_names=NAMES).summary_["ridges"]
    v = x[:, 0]
    outside = exact + np.column_stack([0 * v, 0.05 * np.tanh(20 * v), 0.02 * np.tanh(20 * v)])
    missing = make_identifier("abkowitz").fit(x, outside, input_names=NAMES).summary_["ridges"]
    for equation in ("Y", "N"):
        assert spanned[equation] <= RIDGES_EXACT[1], spanned  # the least, or a rounding tie
        assert missing[equation] >= 100 * RIDGES_EXACT[0], missing


def test_abkowitz_refits_at_the_floor_where_the_validation_free_run_diverges():
    """Exact accelerations with validation runs: a fit whose free run over them diverges (the
    monitor scores it infinite) is made again at the floor ridge, and the summary says so; a
    finite score keeps the cross-validated ridges."""
    from vesselfmu.surrogates.identifiers.abkowitz import RIDGE_FLOOR
    x, _, exact = _known_sparse_model(np.random.default_rng(11))
    scores = []

    def diverging(predict):
        scores.append(predict(x[:10]))
        return math.inf

    refitted = make_identifier("abkowitz").fit(x, exact, input_names=NAMES, monitor=diverging)
    assert set(refitted.summary_["ridges"].values()) == {RIDGE_FLOOR}
    assert "diverged" in refitted.summary_["ridge_fallback"] and len(scores) == 1
    kept = make_identifier("abkowitz").fit(x, exact, input_names=NAMES,
                                           monitor=lambda predict: 1e-3)
    assert kept.summary_["ridge_fallback"] is None
    assert min(kept.summary_["ridges"].values()) < RIDGE_FLOOR


def test_abkowitz_finds_shallow_water_added_mass_and_a_depth_breakpoint():
    """A shallow-water model written by hand: each equation's generalised mass grows as
    1 + mu z, and the hull's sway damping u'v' grows by the hinge max(z - 0.9, 0) below h/T =
    2.1 (as in van Berlekom and Goddard's tanker); the rudder sees the drift angle. The fit finds
    the breakpoint within 1 %, the sway equation's mass growth (the large one; the small ones of
    X and N the depth polynomials may absorb) within 3 %, the drift-angle rudder terms within
    3 %, and leaves only the noise; with the breakpoint and the added mass switched off the same
    data leave a residual ten times the noise."""
    rng = np.random.default_rng(5)
    x = _prime_inputs(rng, 30000)
    v, r, d, n, z = (x[:, i] for i in range(5))
    u, beta = np.sqrt(1.0 - v ** 2), np.arcsin(v)
    hinge = np.maximum(z - 0.9, 0.0)
    x_force = -0.02 + 0.3 * v * v + 0.015 * n * n - 0.04 * d * d
    y_force = (-0.5 * u * v + 0.25 * u * r + 0.08 * n * n * d - 1.1 * np.abs(v) * v
               - 0.3 * u * v * hinge - 0.2 * n * n * beta * d)
    n_force = -0.15 * u * v - 0.07 * u * r - 0.04 * n * n * d + 0.1 * n * n * beta * d
    noise = 1e-5
    y = np.column_stack([x_force / (1 + 0.05 * z), y_force / (1 + 0.2 * z),
                         n_force / (1 + 0.04 * z)])
    y = y + rng.normal(0.0, noise, y.shape)
    model = make_identifier("abkowitz").fit(x, y, input_names=NAMES)
    breakpoint = model.summary_["depth_breakpoint"]
    assert breakpoint is not None and breakpoint["z"] == pytest.approx(0.9, rel=0.01)
    found = model.coefficients()
    for name, value in {"Y_vdot_z": 0.2, "Y_nn_betadelta": -0.2, "N_nn_betadelta": 0.1}.items():
        assert name in found, sorted(found)
        assert found[name][0] == pytest.approx(value, rel=0.03), (name, found[name])
    assert any(name.endswith("_s") for name in found if name.startswith("Y_"))
    assert np.std(y - model.predict(x)) < 1.5 * noise
    plain = make_identifier("abkowitz", added_mass_depth=False, depth_breakpoint=None).fit(
        x, y, input_names=NAMES)
    assert np.std(y - plain.predict(x)) > 10 * noise


def test_abkowitz_finds_a_depth_breakpoint_where_the_data_have_few_depths():
    """Depths as a ship recipe's draws leave them: most samples deep or very shallow, few in
    between, so that the grid of the data's depth quantiles is coarse around the kink (z = 0.8,
    h/T 2.25, as the tanker's). The search still finds it within 1 %, and the fit leaves only
    the noise."""
    rng = np.random.default_rng(3)
    x = _prime_inputs(rng, 30000)
    band = rng.random(len(x))
    x[:, 4] = np.select([band < 0.4, band < 0.5, band < 0.53],
                        [0.0185, rng.uniform(0.3, 0.45, len(x)), rng.uniform(0.45, 1.7, len(x))],
                        rng.uniform(1.7, 6.0, len(x)))
    v, r, d, n, z = (x[:, i] for i in range(5))
    u = np.sqrt(1.0 - v ** 2)
    hinge = np.maximum(z - 0.8, 0.0)
    y_force = (-0.5 * u * v + 0.25 * u * r + 0.08 * n * n * d - 1.1 * np.abs(v) * v
               - 0.4 * u * v * hinge + 0.1 * u * r * z)
    n_force = -0.15 * u * v - 0.07 * u * r - 0.04 * n * n * d - 0.05 * u * v * hinge
    x_force = -0.02 + 0.3 * v * v + 0.015 * n * n - 0.04 * d * d
    noise = 1e-5
    y = np.column_stack([x_force, y_force, n_force]) + rng.normal(0.0, noise, (len(x), 3))
    model = make_identifier("abkowitz", added_mass_depth=False).fit(x, y, input_names=NAMES)
    breakpoint = model.summary_["depth_breakpoint"]
    assert breakpoint is not None and breakpoint["z"] == pytest.approx(0.8, rel=0.01)
    assert np.std(y - model.predict(x)) < 1.5 * noise


def test_abkowitz_finds_the_slipstream_knee_of_a_propeller_loaded_rudder():
    """A rudder in a loaded propeller's slipstream, written by hand: its inflow speed q =
    sqrt(u'^2 + (n'/k)^2) (the thrust loading's square root, knee k = 1.2 inside the data's
    n'/u' of 0.3-3), its normal force as u' q delta and its inflow-angle part as q beta. The
    search finds the knee within 5 %, the four rudder coefficients within 6 %, and the fit
    leaves only the noise; without the slipstream terms the polynomial speeds leave ten times
    the noise."""
    rng = np.random.default_rng(7)
    x = _prime_inputs(rng, 30000)
    x[:, 3] = rng.uniform(0.3, 3.0, len(x))
    x[:, 4] = 0.0185  # deep water
    v, r, d, n = (x[:, i] for i in range(4))
    u, beta = np.sqrt(1.0 - v ** 2), np.arcsin(v)
    knee = 1.2
    q = np.sqrt(u * u + (n / knee) ** 2)
    truth = {"Y_uq_delta": 0.12, "Y_q_beta": -0.1, "N_uq_delta": -0.06, "N_q_beta": 0.05}
    x_force = -0.02 + 0.3 * v * v + 0.015 * n * n - 0.04 * d * d
    y_force = (-0.5 * u * v + 0.25 * u * r - 1.1 * np.abs(v) * v
               + truth["Y_uq_delta"] * u * q * d + truth["Y_q_beta"] * q * beta)
    n_force = (-0.15 * u * v - 0.07 * u * r + truth["N_uq_delta"] * u * q * d
               + truth["N_q_beta"] * q * beta)
    noise = 1e-5
    y = np.column_stack([x_force, y_force, n_force]) + rng.normal(0.0, noise, (len(x), 3))
    model = make_identifier("abkowitz").fit(x, y, input_names=NAMES)
    assert model.summary_["slipstream_knee"] == pytest.approx(knee, rel=0.05)
    found = model.coefficients()
    for name, value in truth.items():
        assert found[name][0] == pytest.approx(value, rel=0.06), (name, found[name])
    assert np.std(y - model.predict(x)) < 1.2 * noise
    plain = make_identifier("abkowitz", slipstream_knee=None).fit(x, y, input_names=NAMES)
    assert plain.summary_["slipstream_knee"] is None
    assert np.std(y - plain.predict(x)) > 10 * noise


def test_hybrid_keeps_its_network_only_where_the_validation_scores_it_better():
    """The structured model alone is a candidate: on accelerations the library spans exactly
    the network (fitted to what is left, noise) is left out and the hybrid is the regression;
    with a force the library cannot write (a sway force saturating at |v'| of a few hundredths,
    tanh of 20 v', which no cubic in v' follows) it is kept
    and the hybrid beats the regression. Scored as the surrogate layer would, on held-out data
    (here their one-step error; in training the validation free run)."""
    rng = np.random.default_rng(8)
    x = _prime_inputs(rng, 12000)
    v, r, d, n = (x[:, i] for i in range(4))
    inside = np.column_stack([-0.02 + 0.3 * v * v, -0.45 * v + 0.12 * r + 0.08 * d,
                              -0.15 * v - 0.07 * r - 0.04 * d])
    outside = inside + np.column_stack([0 * v, 0.05 * np.tanh(20 * v), 0 * v])
    half = len(x) // 2
    for y, kept in ((inside + rng.normal(0.0, 1e-6, inside.shape), False), (outside, True)):
        held_x, held_y = x[half:], y[half:]

        def monitor(predict):
            return float(np.mean((predict(held_x) - held_y) ** 2))

        model = make_identifier("hybrid", hidden=(16, 16), max_epochs=30).fit(
            x[:half], y[:half], monitor=monitor, input_names=NAMES)
        errors = model.summary_["validation_free_run_error"]
        assert model.summary_["network_kept"] is kept, errors
        structured = model.structured_.predict(held_x)
        if kept:
            assert errors["hybrid"] < 0.5 * errors["abkowitz"]
        else:
            np.testing.assert_array_equal(model.predict(held_x), structured)


def test_abkowitz_refuses_a_vehicle_that_is_not_a_ship():
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigurationError, match="prime-system inputs"):
        make_identifier("abkowitz").fit(rng.normal(size=(100, 5)), rng.normal(size=(100, 3)),
                                        input_names=("u_r", "v_r", "r", "port", "starboard"))
    with pytest.raises(ConfigurationError, match="thresholds"):
        make_identifier("abkowitz", thresholds=()).fit(
            rng.normal(size=(100, 6)), rng.normal(size=(100, 3)), input_names=NAMES)


def test_numpy_torch_and_onnx_evaluate_the_same_library():
    """The library (drift angle, propeller-race and modulus terms included) is one formula on
    three backends: numpy (a free run's few rows gathered, a training set's column by column),
    torch (trajectory training) and the ONNX graph; the drift angle's arithmetic against
    numpy's arcsin."""
    import torch
    from vesselfmu.surrogates.identifiers.abkowitz import (
        GATHERED_ROWS, RACE, drift_angle, library_columns, library_matrix, term_library)
    from onnx import TensorProto, helper
    from vesselfmu.surrogates.onnx_export import Graph
    from vesselfmu.surrogates.rollout import TORCH
    from vesselfmu.surrogates.vehicles import NUMPY
    v = np.linspace(-0.999, 0.999, 2001)
    assert np.max(np.abs(drift_angle(TORCH, torch.tensor(v)).numpy() - np.arcsin(v))) < 1e-15
    rng = np.random.default_rng(4)
    x = _prime_inputs(rng, 50)
    x[:, 0] = rng.uniform(-0.9, 0.9, 50)  # drift angles to 64 deg
    columns = {short: NAMES.index(name) for short, name in INPUTS.items()}
    terms = term_library(race=True, breakpoint=True)
    assert set(RACE) <= set(terms)
    gathered = library_matrix(NUMPY, x, columns, terms, 0.5)
    one_by_one = np.hstack(library_columns(NUMPY, x, columns, terms, 0.5))
    assert len(x) <= GATHERED_ROWS and np.array_equal(gathered, one_by_one)
    through_torch = library_matrix(TORCH, torch.tensor(x), columns, terms, 0.5).numpy()
    assert np.allclose(through_torch, gathered, rtol=1e-13, atol=1e-15)
    big = np.repeat(x, 7, axis=0)  # beyond the gathered size: column by column
    assert np.array_equal(library_matrix(NUMPY, big, columns, terms, 0.5)[::7], gathered)
    y = rng.normal(size=(400, 3))
    model = make_identifier("abkowitz").fit(_prime_inputs(rng, 400), y, input_names=NAMES)
    graph = Graph()
    output = model.onnx_forward(graph, "x")
    proto = helper.make_model(helper.make_graph(
        graph.nodes, "library", [helper.make_tensor_value_info("x", TensorProto.DOUBLE,
                                                               [None, len(NAMES)])],
        [helper.make_tensor_value_info(output, TensorProto.DOUBLE, [None, 3])],
        graph.initializers), opset_imports=[helper.make_opsetid("", 17)])
    session = ort.InferenceSession(proto.SerializeToString(), providers=["CPUExecutionProvider"])
    (through_onnx,) = session.run(None, {"x": x})
    expected = model.predict(x)  # a random target: large coefficients, rounding relative
    assert np.max(np.abs(through_onnx - expected)) <= 1e-12 * np.max(np.abs(expected))


def test_library_inputs_are_the_ship_layouts_network_inputs():
    from vesselfmu.plants import get_plant
    from vesselfmu.surrogates.vehicles import vehicle_of
    assert set(INPUTS.values()) <= set(vehicle_of(get_plant("kvlcc2")).network_input_names)


def test_abkowitz_through_the_cli_names_its_coefficients_and_exports_natively(tmp_path):
    """Through the installed CLI: the ONNX metadata hold every selected coefficient by name with
    its standard error, as strict JSON; the model's rudder acts as a rudder aft does (at the
    approach, 16 kn in deep water, more rudder gives more yaw acceleration to starboard and more
    sway acceleration to port), its linear derivatives are the tanker's; the native FMU builds
    from the model."""
    from tests.command import vesselfmu
    model = tmp_path / "abk.onnx"
    done = vesselfmu("train", "--identifier", "abkowitz", "--recipe", "random", "--samples",
                     "30000", "-o", model, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "coefficients:" in done.stdout and "(in the model's metadata)" in done.stdout
    props = {p.key: p.value for p in onnx.load(model).metadata_props}
    meta = {k: json.loads(v, parse_constant=lambda c: pytest.fail(f"{k} holds {c}"))
            for k, v in props.items()}
    coefficients = meta["vesselfmu.identifier"]["summary"]["coefficients"]
    for name in ("Y_v", "Y_r", "N_v", "N_r"):
        value, error = coefficients[name]
        assert np.isfinite(value) and 0 <= error < abs(value), (name, value, error)
    for equation in ("Y", "N"):  # the rudder acts, alone or in the propeller's slipstream
        rudder = [k for k in coefficients if k.startswith(equation) and "delta" in k]
        assert rudder and all(np.isfinite(coefficients[k][0]) for k in rudder), equation

    from vesselfmu.plants import get_plant
    plant = get_plant("tanker")
    straight = plant.initial_state(np.array([0.0, 80.0, 1000.0]), plant.default_parameters, {})
    session = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    actuators = np.array([[meta["vesselfmu.actuators"][n]
                           for n in meta["vesselfmu.inputs"]["actuator"]]])
    rates = []
    for angle in np.radians([2.0, -2.0]):
        state = straight.copy()
        state[plant.state_names.index("rudder_angle")] = angle
        _, rate, _ = session.run(None, {"state": state[None, :],
                                        "command": np.array([[angle, 80.0, 1000.0]]),
                                        "dt": np.zeros((1, 1)), "actuator": actuators})
        rates.append(rate[0, :3])
    slope = rates[0] - rates[1]  # (the propeller's side force acts at zero rudder too)
    assert slope[2] > 0 > slope[1]
    # The linear manoeuvring derivatives at an approach (what a course-unstable ship's zig-zag
    # hangs on: its deep 10/10 y within 1 % needs the yaw derivatives to about 0.25 %,
    # benchmarks/bench_zigzag_sensitivity.py): the model's acceleration slopes in rudder angle,
    # sway speed and yaw rate against the tanker's own equations at the same states, within
    # 0.1 %, at full speed deep and at h/T 1.2, and at 50 rpm at h/T 2.
    for shaft, depth in ((80.0, 1000.0), (80.0, 1.2 * 18.46), (50.0, 2.0 * 18.46)):
        approach = plant.initial_state(np.array([0.0, shaft, depth]), plant.default_parameters,
                                       {})
        for name, step in (("rudder_angle", np.radians(1.0)), ("v", 0.05), ("r", 2e-4)):
            index = plant.state_names.index(name)
            model_slope, plant_slope = [], []
            for sign in (1.0, -1.0):
                state = approach.copy()
                state[index] += sign * step
                command = np.array([state[plant.state_names.index("rudder_angle")], shaft,
                                    depth])
                _, rate, _ = session.run(None, {"state": state[None, :],
                                                "command": command[None, :],
                                                "dt": np.zeros((1, 1)), "actuator": actuators})
                model_slope.append(rate[0, 1:3])
                plant_slope.append(plant.derivatives(state, command,
                                                     plant.default_parameters)[1:3])
            np.testing.assert_allclose(model_slope[0] - model_slope[1],
                                       plant_slope[0] - plant_slope[1], rtol=1e-3,
                                       err_msg=f"{name} at {shaft} rpm, h = {depth} m")

    native = vesselfmu("build-surrogate", model, "-o", tmp_path / "abk.fmu", "--native",
                       cwd=tmp_path)
    assert native.returncode == 0, native.stderr


def test_a_model_whose_free_run_diverges_is_refused_and_nothing_is_written(tmp_path):
    """Seed 000's growing RBF network (``mdrbfn``) on 3,000 samples of ``random``'s draw 1
    (hard-over turns, depths to h/T 1.15: far more than seed 000's sine at one depth) leaves the
    envelope in the test free run: the CLI refuses the model with exit 1 and a message, and
    writes no file."""
    from tests.command import vesselfmu
    model = tmp_path / "small.onnx"
    done = vesselfmu("train", "--identifier", "mdrbfn", "--recipe", "random", "--samples",
                     "3000", "--seed", "1", "-o", model, cwd=tmp_path)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "refused" in done.stderr and "diverged" in done.stderr
    assert "Traceback" not in done.stderr
    assert not model.exists() and list(tmp_path.iterdir()) == []
