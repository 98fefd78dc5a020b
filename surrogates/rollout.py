"""Trajectory training: the loss of free-run windows through a differentiable RK4 step (torch).

A one-step fit learns accelerations sample by sample; in free run its small errors feed back
and grow. Fine-tuning on rollouts puts that feedback into the loss: from a recorded state, the
surrogate flies K sample times on its own state (the recorded actuator states and environment
linear between samples, RK4 at the sample time, as the validation free run of
:func:`surrogates.dynamics.free_run_error`) and the loss is the mean squared error of the learned
velocities over the window, each channel divided by its variance over the training data. K is
grown on a schedule (short windows first: long ones from a poor start have gradients that
explode), and the weights kept are those with the lowest validation free-run error, the one-step
fit's included: fine-tuning never makes a model worse by that measure. (Multiple shooting /
"backpropagation through time" for ship models: e.g. Baier et al. 2023; the schedule is
curriculum learning, Bengio et al. 2009.)

The formulas are the vehicle's own, on :data:`TORCH` (the array backend of
:mod:`surrogates.vehicles` on torch tensors), so what is trained is what is exported.
"""

from __future__ import annotations

import numpy as np
import torch

from vesselfmu.plants import ConfigurationError

from .dynamics import interpolated_rk4_step

WINDOWS = 256  # start states per window length (drawn once per length)


class TorchOps:
    """The array backend on torch (N, k) float64 tensors (numpy constants on the right)."""

    sin, cos, sqrt = staticmethod(torch.sin), staticmethod(torch.cos), staticmethod(torch.sqrt)

    @staticmethod
    def _pair(x, y):
        return (torch.as_tensor(x, dtype=torch.float64), torch.as_tensor(y, dtype=torch.float64))

    def maximum(self, x, y):
        return torch.maximum(*self._pair(x, y))

    def minimum(self, x, y):
        return torch.minimum(*self._pair(x, y))

    @staticmethod
    def columns(x, start: int, stop: int):
        return x[:, start:stop]

    @staticmethod
    def concat(*parts):
        return torch.cat(parts, dim=1)

    @staticmethod
    def matmul(x, matrix):
        return x @ torch.as_tensor(matrix, dtype=torch.float64)

    @staticmethod
    def const(values):
        return torch.as_tensor(values, dtype=torch.float64)


TORCH = TorchOps()


def check_schedule(name: str, schedule) -> tuple[int, ...]:
    """A rollout schedule: increasing window lengths K >= 2 (sample times); () is off."""
    values = tuple(schedule) if isinstance(schedule, (list, tuple)) else (schedule,)
    if not all(isinstance(k, int) and not isinstance(k, bool) and k >= 2 for k in values) or \
            list(values) != sorted(set(values)):
        raise ConfigurationError(f"{name} must be a list of increasing window lengths >= 2 "
                                 f"(sample times), e.g. [4, 16, 64], or [] for none; got "
                                 f"{schedule!r}")
    return values


class TrajectoryLoss:
    """Rollout losses of a surrogate over its training segments (module docstring).

    ``surrogate`` is the :class:`surrogates.dynamics.DynamicSurrogate` being fitted (its scalers
    set); ``loss(predict_scaled, K)`` takes the identifier's map of scaled inputs to scaled
    outputs as a torch function and returns the scalar loss of :data:`WINDOWS` windows of K
    sample times, drawn with ``seed``.
    """

    def __init__(self, surrogate, segments, seed: int = 0):
        vehicle = surrogate.vehicle
        self.surrogate, self.vehicle = surrogate, vehicle
        self.motion = vehicle.actuator_slice.start
        self.learned = len(vehicle.learned)
        self.segments = []
        for segment in segments:
            if len(segment.run_starts) > 1:
                raise ConfigurationError("rollouts need segments of one run each")
            environment = vehicle.dataset_environment(segment)
            self.segments.append((torch.from_numpy(segment.states),
                                  None if environment is None else torch.from_numpy(environment),
                                  float(segment.sample_time)))
        velocities = np.concatenate([s.states[:, :self.learned] for s in segments])
        self.variance = torch.from_numpy(np.maximum(velocities.var(axis=0), 1e-12))
        self.seed = seed
        self._starts: dict[int, list] = {}

    def _windows(self, length: int) -> list[tuple[int, np.ndarray]]:
        """(segment index, start indices) of the windows of ``length`` sample times."""
        if length not in self._starts:
            rng = np.random.default_rng(self.seed + length)
            room = [max(len(states) - length, 0) for states, _, _ in self.segments]
            total = sum(room)
            if total == 0:
                raise ConfigurationError(f"no training segment is longer than a rollout of "
                                         f"{length} samples: shorten the schedule")
            picks = np.sort(rng.choice(total, size=min(WINDOWS, total), replace=False))
            edges = np.cumsum([0] + room)
            self._starts[length] = [
                (i, picks[(picks >= edges[i]) & (picks < edges[i + 1])] - edges[i])
                for i in range(len(self.segments))
                if np.any((picks >= edges[i]) & (picks < edges[i + 1]))]
        return self._starts[length]

    def loss(self, predict_scaled, length: int):
        vehicle = self.vehicle
        learned = self.surrogate.learned_map(TORCH, predict_scaled)

        def rate(state, actuators, environment):
            full = torch.cat([state, actuators], dim=1)
            return vehicle.motion_rate(TORCH, full, environment,
                                       learned(vehicle.features(TORCH, full, environment)))

        total, count = 0.0, 0
        for index, starts in self._windows(length):
            states, environment, h = self.segments[index]
            starts = torch.from_numpy(starts)
            state = states[starts, :self.motion]
            for j in range(length):
                ends = ((None, None) if environment is None
                        else (environment[starts + j], environment[starts + j + 1]))
                state = interpolated_rk4_step(rate, state, states[starts + j, self.motion:],
                                              states[starts + j + 1, self.motion:], *ends, h)
                error = state[:, :self.learned] - states[starts + j + 1, :self.learned]
                total = total + torch.sum(error ** 2 / self.variance)
                count += error.numel()
        return total / count
