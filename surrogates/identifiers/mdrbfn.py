"""MDRBFN: multi-output dynamic RBF network, growing and pruning, learned online (seed 000).

Gaussian units phi_k(x) = exp(-||x - c_k||^2 / sigma_k^2) and a linear output layer (plus a bias
and, with ``linear_tail``, a term linear in x) fitted by least squares. The network starts empty and
sees the observations one at a time (in the order given). For observation i (counting from 0), with
error e_i = t_i - y_i, nearest centre distance d_i, k_e = max(e_max beta^i, e_min) and k_d =
max(d_max gamma^i, d_min):

* ||e_i|| > k_e and d_i > k_d: add a unit at x_i with sigma = kappa d_i (the first: sigma_0);
* ||e_i|| > k_e and d_i <= k_d: scale the nearest unit's width by k_w;
* otherwise the network accommodates the sample;

and in every case refit the output weights by least squares over all samples seen so far
(numpy lstsq, no explicit inverse). Every ``prune_every`` samples and at the end, units whose
error reduction ratio (ERR: orthogonalise the regressors H = Q A, g = Q^T T,
err_k = ||g_k||^2 / trace(T^T T) with the bias column first) is below ``err_threshold`` are
removed. The thresholds act on scaled features and targets. They are the product: the defaults
were tuned on the ``seed000`` recipe of the tanker (see the README's surrogate table).

The linear tail (on by default; ``linear_tail=False`` is seed 000's network) is ours: Gaussian
units vanish away from their centres, so outside the training envelope a pure RBF network falls
back to its bias, a constant acceleration, and a free run diverges. seed000's sine keeps the
tanker within v = +-0.5 m/s and r = +-0.004 rad/s, while a 20/20 zig-zag reaches +-1.36 m/s and
+-0.009 rad/s: with the tail the network extrapolates like a linear manoeuvring model (the
units correct it where there are data), and the zig-zag free run stays bounded.
"""

from __future__ import annotations

import numpy as np

from vesselfmu.plants import ConfigurationError

from .base import Identifier, check_fraction, check_positive


class MDRBFN(Identifier):
    """Growing and pruning multi-output RBF network (hyper-parameters as in the module doc)."""

    def __init__(self, e_max: float = 1.0, e_min: float = 0.08, beta: float = 0.995,
                 d_max: float = 3.0, d_min: float = 0.8, gamma: float = 0.995, kappa: float = 1.2,
                 sigma0: float = 2.0, k_w: float = 1.05, err_threshold: float = 1e-5,
                 prune_every: int = 250, max_units: int = 100, linear_tail: bool = True):
        self.e_max, self.e_min, self.beta = e_max, e_min, beta
        self.d_max, self.d_min, self.gamma = d_max, d_min, gamma
        self.kappa, self.sigma0, self.k_w = kappa, sigma0, k_w
        self.err_threshold, self.prune_every, self.max_units = err_threshold, prune_every, max_units
        self.linear_tail = linear_tail

    def _check_hyper_parameters(self):
        for name in ("e_max", "e_min", "d_max", "d_min", "kappa", "sigma0", "k_w",
                     "err_threshold"):
            check_positive(name, getattr(self, name))
        check_fraction("beta", self.beta)
        check_fraction("gamma", self.gamma)
        check_positive("prune_every", self.prune_every, integer=True)
        check_positive("max_units", self.max_units, integer=True)
        if not isinstance(self.linear_tail, bool):
            raise ConfigurationError(f"linear_tail must be true or false, got {self.linear_tail!r}")

    @staticmethod
    def _activations(x: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
        # Squared distances from the differences (no cancellation near a centre), as in ONNX.
        squared = np.sum((x[:, None, :] - centres[None, :, :]) ** 2, axis=2)
        return np.exp(-squared / (widths * widths)[None, :])

    def _fixed_columns(self, x: np.ndarray) -> np.ndarray:
        """The regressors that are not units: the bias and, with the linear tail, x itself."""
        return np.column_stack([np.ones(len(x)), x]) if self.linear_tail else np.ones((len(x), 1))

    def _solve(self, fixed: np.ndarray, phi: np.ndarray, targets: np.ndarray) -> np.ndarray:
        design = np.column_stack([fixed, phi])
        # Singular values below 1e-9 of the largest are cut: overlapping units otherwise get huge
        # cancelling weights, ill-conditioned in float64.
        return np.linalg.lstsq(design, targets, rcond=1e-9)[0]

    @staticmethod
    def _error_reduction_ratios(fixed: np.ndarray, phi: np.ndarray,
                                targets: np.ndarray) -> np.ndarray:
        q, _ = np.linalg.qr(np.column_stack([fixed, phi]))
        g = q.T @ targets
        return np.sum(g * g, axis=1)[fixed.shape[1]:] / np.sum(targets * targets)

    def fit(self, x, y, validation=None, monitor=None, progress=None):
        self._check_hyper_parameters()
        x, y = self._check_training_data(x, y)
        n, self.n_features_in_ = x.shape
        centres = np.empty((0, x.shape[1]))
        widths = np.empty(0)
        fixed = self._fixed_columns(x)
        weights = np.zeros((fixed.shape[1], y.shape[1]))
        n_fixed = fixed.shape[1]
        growth = []  # (sample, units) after each sample, for the report
        pruned = 0
        for i in range(n):
            xi, ti = x[i:i + 1], y[i]
            if len(widths) == 0:
                centres, widths = xi.copy(), np.array([self.sigma0])
            else:
                row = self._activations(xi, centres, widths)
                error = np.linalg.norm(ti - (fixed[i] @ weights[:n_fixed]
                                             + row[0] @ weights[n_fixed:]))
                distances = np.linalg.norm(centres - xi, axis=1)
                nearest = int(np.argmin(distances))
                k_e = max(self.e_max * self.beta ** i, self.e_min)
                k_d = max(self.d_max * self.gamma ** i, self.d_min)
                if error > k_e and distances[nearest] > k_d and len(widths) < self.max_units:
                    centres = np.vstack([centres, xi])
                    widths = np.append(widths, self.kappa * distances[nearest])
                elif error > k_e and distances[nearest] <= k_d:
                    widths = widths.copy()
                    widths[nearest] *= self.k_w
            phi = self._activations(x[:i + 1], centres, widths)
            weights = self._solve(fixed[:i + 1], phi, y[:i + 1])
            if (i + 1) % self.prune_every == 0 or i + 1 == n:
                keep = self._error_reduction_ratios(fixed[:i + 1], phi,
                                                    y[:i + 1]) >= self.err_threshold
                if not np.all(keep) and np.any(keep):
                    pruned += int(np.sum(~keep))
                    centres, widths = centres[keep], widths[keep]
                    phi = phi[:, keep]
                    weights = self._solve(fixed[:i + 1], phi, y[:i + 1])
            growth.append(len(widths))
            if progress and ((i + 1) % 50 == 0 or i + 1 == n):
                progress((i + 1) / n, f"sample {i + 1}/{n}, {len(widths)} units")
        self.centers_, self.widths_ = centres, widths
        self.intercept_, self.weights_ = weights[0], weights[n_fixed:]
        no_tail = np.zeros((x.shape[1], y.shape[1]))
        self.linear_ = weights[1:n_fixed] if self.linear_tail else no_tail
        residual = y - self.predict(x)
        self.summary_ = {"units": int(len(widths)), "units_pruned": pruned,
                         "samples": int(n), "peak_units": int(max(growth)),
                         "train_mse": float(np.mean(residual ** 2))}
        return self

    def predict(self, x):
        x = self._check_predict_input(x)
        return (self.intercept_ + x @ self.linear_
                + self._activations(x, self.centers_, self.widths_) @ self.weights_)

    def onnx_forward(self, graph, x: str) -> str:
        difference = graph.op("Sub", graph.op("Unsqueeze", x, graph.const([1], np.int64)),
                              self.centers_[None, :, :])
        squared = graph.op("ReduceSum", graph.op("Mul", difference, difference),
                           graph.const([2], np.int64), keepdims=0)
        scaled = graph.op("Div", squared, (self.widths_ ** 2)[None, :])
        phi = graph.op("Exp", graph.op("Neg", scaled))
        output = graph.add(graph.matmul(phi, self.weights_), self.intercept_)
        return graph.op("Add", output, graph.matmul(x, self.linear_)) if self.linear_tail \
            else output
