"""Two-layer tanh MLP trained by full-batch L-BFGS (quasi-Newton) with a strong-Wolfe line search.

Not a seed's method: the accurate one. Levenberg-Marquardt needs the full Jacobian (samples x
outputs x weights) and a weights x weights solve per epoch, which limits it to small networks;
L-BFGS keeps a ``history`` of curvature pairs instead, so a (64, 64) network (4,800 weights) on
tens of thousands of samples trains in minutes on 2 cores (benchmarks/bench_surrogates.py).

One epoch is ``iterations_per_epoch`` L-BFGS iterations (torch.optim.LBFGS, line search
"strong_wolfe"), followed by the usual validation / free-run bookkeeping and early stopping.
"""

from __future__ import annotations

import torch

from .base import check_positive
from .mlp import TorchMLP


class MLPLBFGS(TorchMLP):
    """tanh MLP, full-batch L-BFGS training with early stopping."""

    activation = "tanh"

    def __init__(self, hidden=(64, 64), history: int = 50, iterations_per_epoch: int = 25,
                 max_epochs: int = 120, patience: int = 12, monitor_every: int = 4,
                 random_state: int = 0,
                 rollout=(), rollout_epochs: int = 4):
        self.rollout, self.rollout_epochs = rollout, rollout_epochs
        self.hidden, self.history, self.iterations_per_epoch = hidden, history, iterations_per_epoch
        self.max_epochs, self.patience = max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state

    def _check_hyper_parameters(self):
        check_positive("history", self.history, integer=True)
        check_positive("iterations_per_epoch", self.iterations_per_epoch, integer=True)

    def _train(self, network, x, y, end_epoch, stopper) -> int:
        optimiser = torch.optim.LBFGS(network.parameters(), lr=1.0,
                                      max_iter=self.iterations_per_epoch,
                                      history_size=self.history, line_search_fn="strong_wolfe",
                                      tolerance_grad=1e-12, tolerance_change=1e-16)

        def closure():
            optimiser.zero_grad()
            loss = torch.mean((network(x) - y) ** 2)
            loss.backward()
            return loss

        epoch = 0
        while epoch < self.max_epochs:
            optimiser.step(closure)
            epoch += 1
            with torch.no_grad():
                loss = float(torch.mean((network(x) - y) ** 2))
            if not end_epoch(epoch, loss):
                break
        return epoch
