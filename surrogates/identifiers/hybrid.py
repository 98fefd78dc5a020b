"""``hybrid``: the ``abkowitz`` regression plus a tanh MLP (L-BFGS) on its residual accelerations.

The structured model carries what a polynomial library can say about the ship; the network
learns what it cannot (for KVLCC2 what the propeller-race terms leave of the MMG rudder's
inflow: the square root of the thrust loading, the wake's dependence on the drift angle), on the
same prime-system inputs, standard-scaled for the
network alone. Model selection of the network (early stopping, free-run monitor) scores the
whole hybrid, and the structured model alone is a candidate too: the network is kept only where
the hybrid flies the validation segments better than the structured model does without it (a
network that has learned the training residual's particulars rather than the missing physics
makes the free run worse). One ONNX step graph: the library terms, the network (if kept) and
their sum.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import Scaler
from .abkowitz import Abkowitz
from .base import Identifier
from .lbfgs import MLPLBFGS


class Hybrid(Identifier):
    """Abkowitz regression + residual MLP."""

    preferred_scaling = "none"
    preferred_output_scaling = "none"
    needs_input_names = True

    def __init__(self, hidden=(64, 64), max_epochs: int = 120, patience: int = 12,
                 monitor_every: int = 4, random_state: int = 0, rollout=(),
                 rollout_epochs: int = 4):
        self.hidden, self.max_epochs, self.patience = hidden, max_epochs, patience
        self.monitor_every, self.random_state = monitor_every, random_state
        self.rollout, self.rollout_epochs = rollout, rollout_epochs

    def _network(self) -> MLPLBFGS:
        return MLPLBFGS(hidden=self.hidden, max_epochs=self.max_epochs, patience=self.patience,
                        monitor_every=self.monitor_every, random_state=self.random_state,
                        rollout=self.rollout, rollout_epochs=self.rollout_epochs)

    def _check_hyper_parameters(self) -> None:
        self._network().check_hyper_parameters()

    def fit(self, x, y, validation=None, monitor=None, progress=None, input_names=None,
            trajectory=None):
        self.check_hyper_parameters()
        x, y = self._check_training_data(x, y)
        self.n_features_in_ = x.shape[1]
        self.network_kept_ = True  # until the validation free runs say otherwise
        report = progress or (lambda fraction, message: None)
        self.structured_ = Abkowitz().fit(  # the validation free runs choose its ridge too
            x, y, monitor=monitor, input_names=input_names,
            progress=lambda f, m: report(0.1 * f, f"abkowitz {m}"))
        residual = y - self.structured_.predict(x)
        self.input_scaler_ = Scaler("standard").fit(x)
        self.residual_scaler_ = Scaler("standard").fit(residual)
        network_validation = None
        if validation is not None:
            xv, yv = validation
            network_validation = (self.input_scaler_.transform(xv), self.residual_scaler_.transform(
                yv - self.structured_.predict(xv)))
        network_monitor = None
        if monitor is not None:
            network_monitor = lambda predict_network: monitor(  # noqa: E731
                lambda values: self._combine(values, predict_network))
        network_trajectory = None
        if trajectory is not None:  # the whole hybrid flies the rollouts, the network learns
            network_trajectory = lambda network, window: trajectory(  # noqa: E731
                lambda values: self._combine_torch(values, network), window)
        self.network_ = self._network()
        self.network_.fit(self.input_scaler_.transform(x),
                          self.residual_scaler_.transform(residual),
                          validation=network_validation, monitor=network_monitor,
                          progress=lambda f, m: report(0.1 + 0.9 * f, f"network {m}"),
                          trajectory=network_trajectory)
        scores = None
        if monitor is not None:  # free-run errors: a diverged one is infinite, None in the summary
            alone, combined = monitor(self.structured_.predict), monitor(self.predict)
            self.network_kept_ = bool(combined < alone)
            scores = {name: (float(value) if np.isfinite(value) else None)
                      for name, value in (("abkowitz", alone), ("hybrid", combined))}
        self.summary_ = {"abkowitz": self.structured_.summary_, "network": self.network_.summary_,
                         "network_kept": self.network_kept_,
                         "validation_free_run_error": scores,
                         "train_mse": float(np.mean((self.predict(x) - y) ** 2)),
                         "abkowitz_train_mse": self.structured_.summary_["train_mse"]}
        return self

    def _combine(self, x, predict_network):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if not self.network_kept_:
            return self.structured_.predict(x)
        return self.structured_.predict(x) + self.residual_scaler_.inverse(
            predict_network(self.input_scaler_.transform(x)))

    def _combine_torch(self, x, network):
        """:meth:`_combine` on torch tensors with the torch ``network`` (trajectory training)."""
        from ..rollout import TORCH
        structured = self.structured_._selected(TORCH, x)
        correction = self.residual_scaler_.inverse(
            network(self.input_scaler_.transform(x, TORCH)), TORCH)
        return correction if structured is None else structured + correction

    def predict(self, x):
        return self._combine(self._check_predict_input(x), self.network_.predict)

    def onnx_forward(self, graph, x: str) -> str:
        structured = self.structured_.onnx_forward(graph, x)
        if not self.network_kept_:
            return structured
        inputs, residuals = self.input_scaler_, self.residual_scaler_
        scaled = graph.op("Div", graph.op("Sub", x, inputs.offset_), inputs.scale_)
        network = self.network_.onnx_forward(graph, scaled)
        correction = graph.add(graph.op("Mul", network, residuals.scale_), residuals.offset_)
        return graph.op("Add", structured, correction)
