"""What every identifier shares: the scikit-learn estimator shape and the ONNX emission hook.

An identifier maps scaled features (N, n_in) to scaled targets (N, n_out). Hyper-parameters are
``__init__`` arguments stored as given; ``fit(X, Y, validation=None, monitor=None,
progress=None)`` learns and returns self (``validation`` = (X_val, Y_val) scaled; ``monitor`` a
callable scoring a candidate ``predict`` by free-run error, lower is better; ``progress`` a
callable taking (fraction done, message)); learned state ends
in ``_``; ``predict(X)`` is pure numpy; ``onnx_forward(graph, x)`` emits the same forward pass
as ONNX nodes (float64) and returns the output tensor's name; ``summary_`` reports the training.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from vesselfmu.plants import ConfigurationError


class Identifier:
    """Base class: parameter handling and input checks."""

    preferred_scaling = "standard"

    def check_hyper_parameters(self) -> None:
        """ConfigurationError for an impossible hyper-parameter value (before any work)."""
        self._check_hyper_parameters()

    def _check_hyper_parameters(self) -> None:
        """The identifier's own checks (override)."""

    def get_params(self) -> dict:
        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {name: getattr(self, name) for name in names}

    def _check_training_data(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if x.ndim != 2 or y.ndim != 2:
            raise ConfigurationError(f"X and Y must be 2-D arrays, got shapes {x.shape}, {y.shape}")
        if len(x) == 0:
            raise ConfigurationError("cannot fit on an empty dataset")
        if len(x) != len(y):
            raise ConfigurationError(f"X and Y must have as many rows, got {len(x)} and {len(y)}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ConfigurationError("training data contain NaN or infinite values")
        return x, y

    def _check_predict_input(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        expected = self.n_features_in_
        if x.shape[1] != expected:
            raise ConfigurationError(f"X must have {expected} columns, got {x.shape[1]}")
        return x


def check_positive(name: str, value, integer: bool = False) -> None:
    """Hyper-parameter check: a finite number > 0 (an int where ``integer``)."""
    if integer and not (isinstance(value, (int, np.integer)) and value > 0):
        raise ConfigurationError(f"{name} must be an integer > 0, got {value!r}")
    if not (isinstance(value, (int, float, np.number)) and math.isfinite(value) and value > 0):
        raise ConfigurationError(f"{name} must be a finite number > 0, got {value!r}")


def check_fraction(name: str, value) -> None:
    """Hyper-parameter check: a number in (0, 1)."""
    if not (isinstance(value, (int, float)) and 0.0 < value < 1.0):
        raise ConfigurationError(f"{name} must lie in (0, 1), got {value!r}")
