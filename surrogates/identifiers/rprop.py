"""Sigmoid MLP trained by resilient back-propagation, full batch (seed 001; MATLAB trainrp).

torch.optim.Rprop with trainrp's settings: initial step 0.07, factors 0.5 and 1.2, step sizes
between 1e-6 and 50; early stopping on the validation set. ``initialisation="nguyen-widrow"``
starts the hidden layers as MATLAB's initnw does (:func:`.mlp.nguyen_widrow`).
"""

from __future__ import annotations

import torch

from .base import check_positive
from .mlp import TorchMLP


class MLPRprop(TorchMLP):
    """Sigmoid MLP, Rprop training with early stopping."""

    def __init__(self, hidden=(10,), initial_step: float = 0.07, decrease: float = 0.5,
                 increase: float = 1.2, max_step: float = 50.0, max_epochs: int = 3000,
                 patience: int = 100, monitor_every: int = 25, random_state: int = 0,
                 initialisation: str = "pytorch",
                 rollout=(), rollout_epochs: int = 4):
        self.rollout, self.rollout_epochs = rollout, rollout_epochs
        self.hidden, self.initial_step, self.decrease, self.increase = (
            hidden, initial_step, decrease, increase)
        self.max_step, self.max_epochs, self.patience = max_step, max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state
        self.initialisation = initialisation

    def _check_hyper_parameters(self):
        for name in ("initial_step", "decrease", "increase", "max_step"):
            check_positive(name, getattr(self, name))

    def _train(self, network, x, y, end_epoch, stopper) -> int:
        optimiser = torch.optim.Rprop(network.parameters(), lr=self.initial_step,
                                      etas=(self.decrease, self.increase),
                                      step_sizes=(1e-6, self.max_step))
        epoch = 0
        while epoch < self.max_epochs:
            optimiser.zero_grad()
            loss = torch.mean((network(x) - y) ** 2)
            loss.backward()
            optimiser.step()
            epoch += 1
            if not end_epoch(epoch, loss.item()):
                break
        return epoch
