"""Seed 003's wide ReLU MLP with exponential rate decay, patience and a two-phase restart.

One hidden layer of ReLU units (2500 in seed 003), inputs scaled to [0, 1], minibatches (1000),
Adam with rate alpha = alpha_0 decay^(epoch / decay_epochs). Patience: every new best validation
loss extends training to at least ``patience`` epochs past it. Phase 2 restarts from the best
weights of phase 1 with the lower ``second_rate`` and the same patience rule. Each phase has
its own budget of ``max_epochs`` epochs (a phase 1 that uses its whole budget still leaves
phase 2 its epochs).
"""

from __future__ import annotations

import torch

from .base import check_fraction, check_positive
from .mlp import TorchMLP


class ReluMLP(TorchMLP):
    """Wide one-hidden-layer ReLU MLP, two-phase training (seed 003)."""

    activation = "relu"
    preferred_scaling = "minmax"

    def __init__(self, hidden=(2500,), first_rate: float = 1e-3, second_rate: float = 1e-5,
                 decay: float = 0.96, decay_epochs: int = 10, batch_size: int = 1000,
                 max_epochs: int = 400, patience: int = 30, monitor_every: int = 10,
                 random_state: int = 0,
                 rollout=(), rollout_epochs: int = 4):
        self.rollout, self.rollout_epochs = rollout, rollout_epochs
        self.hidden, self.first_rate, self.second_rate = hidden, first_rate, second_rate
        self.decay, self.decay_epochs, self.batch_size = decay, decay_epochs, batch_size
        self.max_epochs, self.patience = max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state

    def _check_hyper_parameters(self):
        check_positive("first_rate", self.first_rate)
        check_positive("second_rate", self.second_rate)
        check_fraction("decay", self.decay)
        check_positive("decay_epochs", self.decay_epochs, integer=True)
        check_positive("batch_size", self.batch_size, integer=True)

    def _epoch_budget(self) -> int:
        return 2 * self.max_epochs

    def _train(self, network, x, y, end_epoch, stopper) -> int:
        generator = torch.Generator().manual_seed(self.random_state)
        epoch = 0
        for phase, rate in enumerate((self.first_rate, self.second_rate)):
            if phase == 1:
                stopper.restart(network)
            optimiser = torch.optim.Adam(network.parameters(), lr=rate)
            schedule = torch.optim.lr_scheduler.LambdaLR(
                optimiser, lambda e: self.decay ** (e / self.decay_epochs))
            phase_end = epoch + self.max_epochs
            while epoch < phase_end:
                order = torch.randperm(len(x), generator=generator)
                total = 0.0
                for start in range(0, len(x), self.batch_size):
                    batch = order[start:start + self.batch_size]
                    optimiser.zero_grad()
                    loss = torch.mean((network(x[batch]) - y[batch]) ** 2)
                    loss.backward()
                    optimiser.step()
                    total += loss.item() * len(batch)
                schedule.step()
                epoch += 1
                if not end_epoch(epoch, total / len(x)):
                    break
        return epoch
