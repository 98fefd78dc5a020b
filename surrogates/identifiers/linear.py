"""Linear state-space baseline: accelerations = A x + b, by least squares (seed 003's baseline).

With the features (u, v, r, rudder angle, shaft speed, 1/h) this is f = A x + B u of seed 003.
"""

from __future__ import annotations

import numpy as np

from .base import Identifier


class LinearStateSpace(Identifier):
    """Ordinary least squares on scaled features, with an intercept."""

    def __init__(self):
        pass

    def fit(self, x, y, validation=None, monitor=None, progress=None):
        x, y = self._check_training_data(x, y)
        self.n_features_in_ = x.shape[1]
        design = np.column_stack([x, np.ones(len(x))])
        solution, *_ = np.linalg.lstsq(design, y, rcond=None)
        self.coef_, self.intercept_ = solution[:-1], solution[-1]
        residual = y - self.predict(x)
        self.summary_ = {"parameters": int(solution.size),
                         "train_mse": float(np.mean(residual ** 2))}
        return self

    def predict(self, x):
        return self._check_predict_input(x) @ self.coef_ + self.intercept_

    def onnx_forward(self, graph, x: str) -> str:
        return graph.add(graph.matmul(x, self.coef_), self.intercept_)
