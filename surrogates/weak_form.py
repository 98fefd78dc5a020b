"""Weak-form training rows for noisy recorded trials: the equations of motion tested against
smooth test functions instead of differentiated.

A recorded trial gives velocities with sensor noise; their differences over a sample time are
mostly noise, and smoothing the states before differencing distorts the nonlinear terms it is
meant to resolve (a Savitzky-Golay window long enough to quiet the accelerations rounds off the
rudder's steps). Multiplying a_j = S_j(x) F_j(x) (S_j the vehicle's output scale, F_j the
identifier's prime-system model) by a test function phi that vanishes at both ends of its
support and integrating by parts gives, exactly,

    -integral(phi' v_j dt) = integral(phi S_j F_j(x) dt),

with no derivative of the data: the left side is a smooth average of the recorded velocities,
the right side the identifier's terms averaged alike, so a linear-in-parameters model fits the
same least-squares problem on filtered rows (weak SINDy: Messenger and Bortz 2021; the state
variable filter of classical identification, Young 1981). The test function is the bump
(1 - tau^2)^TEST_FUNCTION_POWER on [-1, 1], one row per sample where the support fits in the
run; its width defaults to WIDTH_IN_SHIP_TIMES times L/U (U the median speed of the training
samples): a multiple of the vessel's own time scale, no full-scale constant; at most
RUN_FRACTION of the median run's duration (a run of T seconds gives T - width of rows: short
basin runs keep most of theirs), and where that leaves fewer than MINIMUM_SUPPORT samples the
identifier fits midpoint differences instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vesselfmu.plants import ConfigurationError

from .datasets import Dataset
from .vehicles import NUMPY

TEST_FUNCTION_POWER = 4
WIDTH_IN_SHIP_TIMES = 2.0  # the test function's support for "auto", in units of L/U
MINIMUM_SUPPORT = 9  # samples: fewer would not resolve the bump and its slope
RUN_FRACTION = 1.0 / 3.0  # the longest "auto" support, as a fraction of the median run


def test_function(samples: int, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature weights of phi and of phi' [1/s] over ``samples`` (odd) points ``sample_time``
    apart (phi vanishes at both ends, so the rectangle rule is the trapezoid rule)."""
    tau = np.linspace(-1.0, 1.0, samples)
    half_width = 0.5 * (samples - 1) * sample_time
    p = TEST_FUNCTION_POWER
    phi = (1.0 - tau ** 2) ** p
    slope = -2.0 * p * tau * (1.0 - tau ** 2) ** (p - 1) / half_width
    return phi * sample_time, slope * sample_time


def test_function_width(width, runs, vehicle) -> float | None:
    """The test function's support [s]: ``width`` itself, or for "auto" WIDTH_IN_SHIP_TIMES
    times the vessel's length over the median speed of the ``runs``' samples, at most
    RUN_FRACTION of their median duration; None where that is below MINIMUM_SUPPORT samples."""
    if width != "auto":
        return float(width)
    speeds = np.concatenate([np.hypot(run.column("u"), run.column("v")) for run in runs])
    speed = max(float(np.median(speeds)), vehicle.minimum_speed)
    duration = float(np.median([run.time[-1] - run.time[0] for run in runs]))
    seconds = min(WIDTH_IN_SHIP_TIMES * vehicle.length / speed, RUN_FRACTION * duration)
    return seconds if seconds >= (MINIMUM_SUPPORT - 1) * runs[0].sample_time else None


def support_samples(seconds: float, sample_time: float) -> int:
    """Samples (odd) in a test function's support of ``seconds``, at least MINIMUM_SUPPORT."""
    return max(MINIMUM_SUPPORT, 2 * int(round(0.5 * seconds / sample_time)) + 1)


@dataclass
class WeakForm:
    """Weak-form rows of training runs (module docstring). ``inputs`` (N, n_inputs) are what
    the identifier sees at the N samples of the runs long enough for one support; ``columns``
    maps per-sample columns (N, k) of the identifier's model to the weak rows (M, k);
    ``targets`` (M, equations) are the tested velocities, equation j divided by ``ratios[j]``
    (its output scale relative to the first's, constant: the rows share one scale)."""

    inputs: np.ndarray
    scale: np.ndarray
    runs: list
    phi: np.ndarray
    targets: np.ndarray
    ratios: np.ndarray
    width: float

    @classmethod
    def of(cls, runs, surrogate, seconds: float) -> "WeakForm":
        """The weak form of the training ``runs`` (datasets of one run each) with a test
        function of ``seconds`` (:func:`test_function_width`) for the
        :class:`surrogates.dynamics.DynamicSurrogate` ``surrogate`` (its scalers fitted)."""
        vehicle = surrogate.vehicle
        sample_time = runs[0].sample_time
        samples = support_samples(seconds, sample_time)
        phi, slope = test_function(samples, sample_time)
        learned = len(vehicle.learned)
        inputs, scales, spans, targets = [], [], [], []
        start = 0
        for run in runs:
            if len(run) < samples or not np.allclose(np.diff(run.time), sample_time,
                                                     rtol=1e-6):
                continue
            features, scale, target = _tested(run, vehicle, slope, phi, learned)
            inputs.append(surrogate.input_scaler_.transform(
                vehicle.network_inputs(NUMPY, features)))
            scales.append(scale)
            targets.append(target)
            spans.append(slice(start, start + len(run)))
            start += len(run)
        if not spans:
            raise ConfigurationError(
                f"no training run is longer than the weak form's test function ({seconds:g} s, "
                f"{samples} samples): give longer runs or a shorter test_function")
        scale = np.concatenate(scales)
        ratios = scale[0] / scale[0, 0]
        if not np.allclose(scale / scale[:, :1], ratios, rtol=1e-9):
            raise ConfigurationError("the weak form needs output scales in a constant ratio "
                                     "between the equations")
        return cls(np.concatenate(inputs), scale[:, 0], spans, phi,
                   np.concatenate(targets) / ratios, ratios, seconds)

    def columns(self, values: np.ndarray) -> np.ndarray:
        """The weak rows (M, k) of per-sample model columns ``values`` (N, k): each column times
        the output scale, tested against phi over every support inside a run."""
        scaled = values * self.scale[:, None]
        return np.concatenate([fftconvolve(scaled[span], self.phi[::-1, None], mode="valid",
                                           axes=0) for span in self.runs])

    @property
    def correlated_rows(self) -> float:
        """Rows whose residuals one sample's white noise reaches, in effect: (sum phi)^2 /
        sum phi^2 (the long-run variance of the tested noise over its variance), the factor
        by which least squares on the rows underestimates a coefficient's variance."""
        return float(np.sum(self.phi) ** 2 / np.sum(self.phi ** 2))

    @property
    def summary(self) -> dict:
        return {"test_function_width_s": round(self.width, 3), "rows": int(len(self.targets)),
                "samples": int(len(self.inputs))}


def fftconvolve(*arguments, **options):
    """scipy.signal.fftconvolve, imported where used (scipy.signal takes ~1 s to import, and the
    commands that never train should not pay it)."""
    from scipy.signal import fftconvolve as convolve
    return convolve(*arguments, **options)


def _tested(run: Dataset, vehicle, slope: np.ndarray, phi: np.ndarray, learned: int):
    """(features (N, n), output scale (N, equations), tested targets (M, equations)) of one
    run: -sum(phi' v) less the tested known (kinematic) acceleration."""
    environment = vehicle.dataset_environment(run)
    features = vehicle.features(NUMPY, run.states, environment)
    scale = vehicle.output_scale(NUMPY, features)
    if scale is None:
        scale = np.ones((len(run), learned))
    velocities = run.states[:, :learned]
    # fftconvolve flips its kernel: the reversed weights give sum_m v[c + m] w[m].
    target = -fftconvolve(velocities, slope[::-1, None], mode="valid", axes=0)
    known = vehicle.known_acceleration(NUMPY, run.states, environment)
    if known is not None:
        target = target - fftconvolve(known, phi[::-1, None], mode="valid", axes=0)
    return features, scale, target
