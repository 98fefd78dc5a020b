"""The weak form of recorded trials (surrogates/weak_form.py): its rows against quadrature of the
continuous integrals, and a known sway equation recovered from noisy velocities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from vesselfmu.plants import get_plant
from vesselfmu.surrogates.datasets import STATE_NAMES, Dataset
from vesselfmu.surrogates.dynamics import DynamicSurrogate, Scaler
from vesselfmu.surrogates.identifiers import make_identifier
from vesselfmu.surrogates.vehicles import vehicle_of
from vesselfmu.surrogates.weak_form import TEST_FUNCTION_POWER, WeakForm

SAMPLE_TIME = 0.1  # s
DEEP = 1000.0  # m


def _surrogate() -> DynamicSurrogate:
    plant = get_plant("kvlcc2")
    vehicle = vehicle_of(plant)
    surrogate = DynamicSurrogate(make_identifier("abkowitz"), vehicle,
                                 vehicle.actuator_settings(plant.default_parameters))
    surrogate.input_scaler_ = Scaler("none").fit(np.zeros((2, len(vehicle.network_input_names))))
    return surrogate


def _recorded(time, columns: dict) -> Dataset:
    states = np.column_stack([columns.get(name, np.zeros_like(time)) for name in STATE_NAMES])
    return Dataset(time=time, states=states, water_depth=np.full(len(time), DEEP),
                   sample_time=SAMPLE_TIME, recipe={"name": "trial", "file": "test.csv"})


def _phi(tau):
    return (1.0 - tau ** 2) ** TEST_FUNCTION_POWER if abs(tau) < 1.0 else 0.0


def test_rows_are_the_integrals_of_the_test_function_times_the_motion():
    surrogate = _surrogate()
    length = surrogate.vehicle.length
    time = np.arange(0.0, 120.0 + 1e-9, SAMPLE_TIME)
    omega, speed = 0.37, 1.1
    sway = 0.05 * np.sin(omega * time)
    yaw_rate = 0.02 * np.cos(omega * time)
    run = _recorded(time, {"u": np.full_like(time, speed), "v": sway, "r": yaw_rate,
                           "x": speed * time, "shaft_speed": np.full_like(time, 700.0)})
    weak = WeakForm.of([run], surrogate, 10.0)
    half = 5.0
    assert weak.width == pytest.approx(10.0)
    assert weak.ratios == pytest.approx([1.0, 1.0, 1.0 / length])
    for row in (0, 321, len(weak.targets) - 1):
        centre = time[row] + half
        window = (centre - half, centre + half)

        def tested(f):
            return quad(lambda t: _phi((t - centre) / half) * f(t), *window, limit=200)[0]

        # integral(phi v_dot): no derivative of the data, whatever the sign of phi'
        assert weak.targets[row, 1] == pytest.approx(
            tested(lambda t: 0.05 * omega * math.cos(omega * t)), rel=1e-6, abs=1e-9)
        assert weak.targets[row, 2] == pytest.approx(
            length * tested(lambda t: -0.02 * omega * math.sin(omega * t)), rel=1e-6, abs=1e-9)
        assert weak.targets[row, 0] == pytest.approx(0.0, abs=1e-12)
        # a model column is tested times the output scale U^2 / L
        ones = weak.columns(np.ones((len(time), 1)))[row, 0]
        assert ones == pytest.approx(tested(
            lambda t: (speed ** 2 + (0.05 * math.sin(omega * t)) ** 2) / length), rel=1e-6)


def test_a_sway_equation_is_recovered_from_noisy_velocities():
    """v_dot = (U^2 / L) (a v' + b delta), v' = v / U: the weak form's least squares finds a and
    b within 2 % from velocities whose noise is as large as the sway itself, where regression
    on midpoint differences of the same samples misses a by more than 5 %."""
    surrogate = _surrogate()
    vehicle = surrogate.vehicle
    length = vehicle.length
    a, b, speed = -0.8, 0.15, 1.0

    def rudder(t):
        return 0.2 * math.sin(0.3 * t) + 0.1 * math.sin(0.71 * t + 1.0)

    def rate(t, state):
        v = state[0]
        total = math.hypot(speed, v)
        return [total ** 2 / length * (a * v / total + b * rudder(t))]

    time = np.arange(0.0, 600.0 + 1e-9, SAMPLE_TIME)
    sway = solve_ivp(rate, (0.0, time[-1]), [0.0], t_eval=time, rtol=1e-10, atol=1e-12).y[0]
    noise = np.random.default_rng(3).normal(0.0, 0.01, len(time))
    assert 0.01 > 0.9 * np.std(sway)  # the noise as large as the signal
    run = _recorded(time, {"u": np.full_like(time, speed), "v": sway + noise,
                           "x": speed * time, "rudder_angle": np.array([rudder(t) for t in time]),
                           "shaft_speed": np.full_like(time, 700.0)})
    weak = WeakForm.of([run], surrogate, surrogate.test_function_width([run]))
    assert weak.width == pytest.approx(2.0 * length / speed, rel=0.01)  # 2 L/U
    names = vehicle.network_input_names
    inputs = weak.inputs
    model = np.column_stack([inputs[:, names.index("v_over_U")],
                             inputs[:, names.index("rudder_angle")]])
    found = np.linalg.lstsq(weak.columns(model), weak.targets[:, 1], rcond=None)[0]
    assert found == pytest.approx([a, b], rel=0.02)
    # the same regression on midpoint differences of the noisy samples
    v, delta = run.column("v"), run.column("rudder_angle")
    middle = 0.5 * (v[1:] + v[:-1])
    total = np.hypot(speed, middle)
    columns = np.column_stack([middle / total, 0.5 * (delta[1:] + delta[:-1])])
    direct = np.linalg.lstsq(columns * (total ** 2 / length)[:, None],
                             np.diff(v) / SAMPLE_TIME, rcond=None)[0]
    assert abs(direct[0] / a - 1.0) > 0.05


def test_short_runs_shorten_the_test_function_or_leave_it_out():
    """A support of 2 L/U (12.7 s for the 7 m model at 1.1 m/s), at most a third of the median
    run: basin runs of 24 s keep two thirds of their samples as rows; runs of 2 s cannot hold
    nine samples of a bump and are fitted per sample."""
    surrogate = _surrogate()
    length = surrogate.vehicle.length

    def runs(seconds):
        time = np.arange(0.0, seconds + 1e-9, SAMPLE_TIME)
        return [_recorded(time, {"u": np.full_like(time, 1.1), "x": 1.1 * time})]

    assert surrogate.test_function_width(runs(300.0)) == pytest.approx(2.0 * length / 1.1)
    assert surrogate.test_function_width(runs(24.0)) == pytest.approx(8.0)
    assert surrogate.test_function_width(runs(2.0)) is None
    surrogate.identifier.test_function = None
    assert surrogate.test_function_width(runs(300.0)) is None
