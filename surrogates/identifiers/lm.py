"""Sigmoid MLP trained by Levenberg-Marquardt (seed 001; MATLAB trainlm's damping schedule).

Each epoch: the Jacobian of all residuals with respect to all weights, per sample
(torch.func vmap over jacrev), then steps w <- w - (J^T J + mu I)^-1 J^T e solved by Cholesky
(no explicit inverse). A step that does not lower the training loss is never accepted: mu grows
tenfold and the step is recomputed until one does, or mu exceeds ``mu_max`` (training then
stops). After an accepted step mu shrinks tenfold. Defaults as trainlm: mu = 1e-3, factors 0.1
and 10, mu_max 1e10, and early stopping on the validation set. ``initialisation="nguyen-widrow"``
starts the hidden layers as MATLAB's initnw does (:func:`.mlp.nguyen_widrow`).
"""

from __future__ import annotations

import torch
from torch.func import functional_call, jacrev, vmap

from .base import check_positive
from .mlp import TorchMLP


class MLPLevenbergMarquardt(TorchMLP):
    """Sigmoid MLP, Levenberg-Marquardt training with early stopping."""

    def __init__(self, hidden=(10,), mu: float = 1e-3, mu_decrease: float = 0.1,
                 mu_increase: float = 10.0, mu_max: float = 1e10, max_epochs: int = 300,
                 patience: int = 12, monitor_every: int = 5, random_state: int = 0,
                 initialisation: str = "pytorch",
                 rollout=(), rollout_epochs: int = 4):
        self.rollout, self.rollout_epochs = rollout, rollout_epochs
        self.hidden, self.mu = hidden, mu
        self.mu_decrease, self.mu_increase = mu_decrease, mu_increase
        self.mu_max, self.max_epochs, self.patience = mu_max, max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state
        self.initialisation = initialisation

    def _check_hyper_parameters(self):
        for name in ("mu", "mu_decrease", "mu_increase", "mu_max"):
            check_positive(name, getattr(self, name))

    def _train(self, network, x, y, end_epoch, stopper) -> int:
        names = [n for n, _ in network.named_parameters()]
        shapes = [p.shape for _, p in network.named_parameters()]
        sizes = [p.numel() for _, p in network.named_parameters()]

        def unflatten(flat):
            pieces = torch.split(flat, sizes)
            return dict(zip(names, (t.reshape(s) for t, s in zip(pieces, shapes))))

        def single(flat, sample):
            return functional_call(network, unflatten(flat), (sample[None, :],))[0]

        def loss_of(flat):
            with torch.no_grad():
                return float(torch.mean((functional_call(network, unflatten(flat), (x,)) - y) ** 2))

        weights = torch.cat([p.detach().reshape(-1) for p in network.parameters()])
        mu = self.mu
        loss = loss_of(weights)
        epoch = 0
        identity = torch.eye(len(weights), dtype=torch.float64)
        while epoch < self.max_epochs:
            with torch.no_grad():
                residual = (functional_call(network, unflatten(weights), (x,)) - y).reshape(-1)
            jacobian = vmap(jacrev(single), in_dims=(None, 0))(weights, x).reshape(
                -1, len(weights))
            gram = jacobian.T @ jacobian
            gradient = jacobian.T @ residual
            accepted = False
            while mu <= self.mu_max:
                factor = torch.linalg.cholesky(gram + mu * identity)
                candidate = weights - torch.cholesky_solve(gradient[:, None], factor)[:, 0]
                candidate_loss = loss_of(candidate)
                if candidate_loss < loss:
                    weights, loss, accepted = candidate, candidate_loss, True
                    mu *= self.mu_decrease
                    break
                mu *= self.mu_increase
            if not accepted:
                break
            epoch += 1
            with torch.no_grad():
                for parameter, value in zip(network.parameters(), unflatten(weights).values()):
                    parameter.copy_(value)
            if not end_epoch(epoch, loss):
                break
        return epoch
