"""Seed 002's "modified BP": gradient descent with momentum and a linearly decaying rate.

w(p+1) = w(p) + dw(p) + alpha (w(p) - w(p-1)), dw(p) = -eta(p) dE/dw, with
eta(p) = eta_max - (eta_max - eta_min) p / p_max, full batch, sigmoid hidden layer of
M = N + K + phi units (N inputs, K outputs; seed 002 uses phi = 5). :class:`MLPBackprop` is the
plain back-propagation it is compared with: constant rate, no momentum.
"""

from __future__ import annotations

import torch

from vesselfmu.plants import ConfigurationError

from .base import check_positive
from .mlp import TorchMLP


def _descend(network, x, y, end_epoch, max_epochs: int, rate, momentum: float) -> int:
    parameters = list(network.parameters())
    previous = [p.detach().clone() for p in parameters]
    epoch = 0
    while epoch < max_epochs:
        network.zero_grad()
        loss = torch.mean((network(x) - y) ** 2)
        loss.backward()
        eta = rate(epoch)
        with torch.no_grad():
            for parameter, before in zip(parameters, previous):
                now = parameter.detach().clone()
                parameter.add_(-eta * parameter.grad + momentum * (now - before))
                before.copy_(now)
        epoch += 1
        if not end_epoch(epoch, loss.item()):
            break
    return epoch


class MLPMomentum(TorchMLP):
    """Momentum back-propagation with a linearly decaying learning rate (seed 002)."""

    def __init__(self, hidden=(14,), eta_max: float = 0.5, eta_min: float = 0.01,
                 momentum: float = 0.9, max_epochs: int = 4000, patience: int = 300,
                 monitor_every: int = 50, random_state: int = 0,
                 rollout=(), rollout_epochs: int = 4):
        self.rollout, self.rollout_epochs = rollout, rollout_epochs
        self.hidden, self.eta_max, self.eta_min, self.momentum = hidden, eta_max, eta_min, momentum
        self.max_epochs, self.patience = max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state

    def _check_hyper_parameters(self):
        check_positive("eta_max", self.eta_max)
        check_positive("eta_min", self.eta_min)
        if self.eta_min > self.eta_max:
            raise ConfigurationError(f"eta_min ({self.eta_min}) must not exceed eta_max "
                                     f"({self.eta_max})")
        if not 0.0 <= self.momentum < 1.0:
            raise ConfigurationError(f"momentum must lie in [0, 1), got {self.momentum!r}")

    def _train(self, network, x, y, end_epoch, stopper) -> int:
        span = self.eta_max - self.eta_min
        return _descend(network, x, y, end_epoch, self.max_epochs,
                        lambda p: self.eta_max - span * p / self.max_epochs, self.momentum)


class MLPBackprop(TorchMLP):
    """Plain back-propagation: constant learning rate, no momentum (seed 002's baseline)."""

    def __init__(self, hidden=(14,), eta: float = 0.5, max_epochs: int = 4000,
                 patience: int = 300, monitor_every: int = 50, random_state: int = 0,
                 rollout=(), rollout_epochs: int = 4):
        self.rollout, self.rollout_epochs = rollout, rollout_epochs
        self.hidden, self.eta, self.max_epochs, self.patience = hidden, eta, max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state

    def _check_hyper_parameters(self):
        check_positive("eta", self.eta)

    def _train(self, network, x, y, end_epoch, stopper) -> int:
        return _descend(network, x, y, end_epoch, self.max_epochs, lambda p: self.eta, 0.0)
