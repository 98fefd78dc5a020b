"""Seed 001's experiment on the tanker in shallow water: PMM data -> MLPs by LM and by Rprop.

    python -m benchmarks.bench_seed001 [--output benchmarks/results/seed001.json]

The captive tanker FMU flies seed 001's PMM matrix (h/T = 2.0 and 1.2; 6, 11, 16 kn; static
drift, pure sway, pure yaw, combined yaw and drift; 126 runs), split by whole runs 8:1:1. For
each trainer (mlp-lm, mlp-rprop) and network ((10) and (10, 8, 5) sigmoid units):

* set 1: kinematics (u, v, r, their rates, rudder, shaft speed, depth) -> X, Y, N, through the
  prime-system force surrogate (:class:`vesselfmu.surrogates.captive.ForceSurrogate`), one
  network for the three forces (the product's force surrogate);
* set 2: forces X, Y, N, the sway position y, heading psi and course over ground relative to
  the carriage, the propeller speed, depth and carriage speed U -> u, v, r (seed 001's inverse
  model), one network per output: shared hidden units fit the hardest map, the yaw rate,
  worst. Seed 001 fed the carriage positions x, y and the course; here the surge position
  relative to the carriage is zero by construction, and the speed information x carries enters
  as the carriage speed U and the propeller speed (at the self-propulsion point of U): without
  them a run at zero drift has no force that tells 6 kn from 16 kn. As in set 1 the network
  works in the prime system (:class:`PrimeInverse`: inputs X/(U^2 L^2), Y/(U^2 L^2),
  N/(U^2 L^3), y/L, psi, n L/U, z = T/(h - T), the Froude number and the course; outputs u/U,
  v/U, r L/U), so that the three speeds share one map.

Rprop (trainrp's step settings) gets 20,000 full-batch epochs and keeps the weights of the best
validation epoch; LM 200 epochs, patience 20. Each trainer and network is trained from
RESTARTS = 3 initialisations (random_state 0, 1, 2), started as MATLAB's feed-forward networks
(Nguyen-Widrow), and the one with the lowest validation MSE is kept (the test runs play no part
in the choice).

Writes Pearson r on the training, validation and test runs per output, like seed 001's Tables 5
and 6 (seed 001: r = 0.962-0.999; goal: every r >= 0.995), to benchmarks/results/seed001.json
and its table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.surrogates.captive import ForceSurrogate
from vesselfmu.surrogates.dynamics import Scaler
from vesselfmu.surrogates.identifiers import make_identifier
from vesselfmu.surrogates.vehicles import GRAVITY
from vesselfmu.validation.pmm import fly_captive, seed001_matrix, split_runs

from benchmarks.results_file import record_output, write_results

TRAINERS = {"mlp-lm": {"max_epochs": 200, "patience": 20, "initialisation": "nguyen-widrow"},
            "mlp-rprop": {"max_epochs": 20000, "patience": 20000,
                          "initialisation": "nguyen-widrow"}}
NETWORKS = ((10,), (10, 8, 5))
RESTARTS = 3  # initialisations per trainer and network; the lowest validation MSE is kept


def inverse_arrays(results, length: float):
    """Set 2: (X, Y, N, y, psi, shaft speed, depth, carriage speed U, course over ground) inputs
    and (u, v, r) targets of flown runs."""
    inputs, targets = [], []
    for result in results:
        path = result["run"].carriage_path(length)
        inputs.append(np.column_stack([result["forces"], path["y"], path["psi"],
                                       result["inputs"][:, 7], result["inputs"][:, 8],
                                       np.full(len(result["forces"]), result["run"].speed),
                                       path["course"]]))
        targets.append(result["inputs"][:, :3])
    return np.concatenate(inputs), np.concatenate(targets)


class PrimeInverse:
    """Set 2's network for the outputs ``outputs`` (indices into u, v, r) in the prime system of
    the carriage speed U (column 7 of the inputs): inputs X/(U^2 L^2), Y/(U^2 L^2),
    N/(U^2 L^3), y/L, psi, n L/U, T/(h - T), U/sqrt(g L) and the course over ground; outputs
    u/U, v/U, r L/U; every column standardised. ``fit`` early-stops on ``validation``."""

    def __init__(self, identifier, length: float, draft: float, outputs):
        self.identifier, self.length, self.draft = identifier, length, draft
        self.outputs = list(outputs)

    def network_inputs(self, x):
        L, U = self.length, x[:, 7]
        return np.column_stack([x[:, 0] / (U * L) ** 2, x[:, 1] / (U * L) ** 2,
                                x[:, 2] / (U * U * L ** 3), x[:, 3] / L, x[:, 4],
                                x[:, 5] / 60.0 * L / U, self.draft / (x[:, 6] - self.draft),
                                U / np.sqrt(GRAVITY * L), x[:, 8]])

    def output_scale(self, x):
        return np.column_stack([x[:, 7], x[:, 7], x[:, 7] / self.length])[:, self.outputs]

    def prime_targets(self, x, y):
        """The chosen outputs of ``y`` (N, 3: u, v, r) in prime units (u/U, v/U, r L/U)."""
        return y[:, self.outputs] / self.output_scale(x)

    def fit(self, x, y, validation):
        inputs, targets = self.network_inputs(x), self.prime_targets(x, y)
        self.x_scaler, self.y_scaler = Scaler().fit(inputs), Scaler().fit(targets)
        xv, yv = validation
        self.identifier.fit(
            self.x_scaler.transform(inputs), self.y_scaler.transform(targets),
            validation=(self.x_scaler.transform(self.network_inputs(xv)),
                        self.y_scaler.transform(self.prime_targets(xv, yv))))
        return self

    def predict(self, x):
        """The predicted outputs (N, len(outputs))."""
        scaled = self.x_scaler.transform(self.network_inputs(x))
        return self.y_scaler.inverse(self.identifier.predict(scaled)) * self.output_scale(x)


def best_of_restarts(wrap, trainer: str, hidden, hyper: dict, arrays):
    """(model, random_state) of the best of RESTARTS initialisations by validation MSE (the
    test runs play no part in the choice)."""
    best = None
    for seed in range(RESTARTS):
        model = wrap(make_identifier(trainer, hidden=hidden, random_state=seed, **hyper))
        model.fit(*arrays["train"], validation=arrays["validation"])
        loss = model.identifier.summary_["validation_mse"]
        if best is None or loss < best[0]:
            best = (loss, model, seed)
    return best[1], best[2]


def main(argv=None) -> dict:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="benchmarks/results/seed001.json")
    options = parser.parse_args(argv)
    params = get_plant("tanker").default_parameters
    with tempfile.TemporaryDirectory() as folder:
        captive = build_plant_fmu("tanker", Path(folder) / "captive.fmu", captive=True)
        flown = fly_captive(captive, seed001_matrix())
    roles = split_runs(flown)
    L, T = params.length, params.draft
    # Per set: arrays, output names, the networks as (wrapper, output indices it predicts).
    sets = {
        "set 1 (kinematics -> X, Y, N)": (
            {role: (np.concatenate([r["inputs"] for r in runs]),
                    np.concatenate([r["forces"] for r in runs])) for role, runs in roles.items()},
            ("X", "Y", "N"), [(lambda identifier: ForceSurrogate(identifier, L, T), (0, 1, 2))]),
        "set 2 (forces, path, n, U -> u, v, r)": (
            {role: inverse_arrays(runs, L) for role, runs in roles.items()},
            ("u", "v", "r"),
            [(lambda identifier, i=i: PrimeInverse(identifier, L, T, (i,)), (i,))
             for i in range(3)]),
    }
    results = {"machine": platform.platform(), "runs": len(flown),
               "samples": {role: int(sum(len(r["forces"]) for r in runs))
                           for role, runs in roles.items()}, "rows": []}
    for set_name, (arrays, outputs, networks) in sets.items():
        for trainer, hyper in TRAINERS.items():
            for hidden in NETWORKS:
                for wrap, indices in networks:
                    print(f"{set_name}: {trainer} {hidden} -> "
                          f"{', '.join(outputs[i] for i in indices)}", file=sys.stderr,
                          flush=True)
                    started = time.perf_counter()
                    model, seed = best_of_restarts(wrap, trainer, hidden, hyper, arrays)
                    seconds = (time.perf_counter() - started) / RESTARTS
                    predictions = {role: model.predict(x) for role, (x, _) in arrays.items()}
                    for column, index in enumerate(indices):
                        row = {"set": set_name, "output": outputs[index],
                               "hidden": list(hidden), "trainer": trainer,
                               "network_outputs": [outputs[i] for i in indices],
                               "random_state": seed, "training_seconds": seconds}
                        for role, (_, y) in arrays.items():
                            row[role] = float(np.corrcoef(y[:, index],
                                                          predictions[role][:, column])[0, 1])
                        results["rows"].append(row)
    print(f"{'set':38s} {'output':6s} {'hidden':10s} {'trainer':10s} {'train r':>9s} "
          f"{'valid. r':>9s} {'test r':>9s}")
    for row in results["rows"]:
        print(f"{row['set']:38s} {row['output']:6s} {str(tuple(row['hidden'])):10s} "
              f"{row['trainer']:10s} {row['train']:9.5f} {row['validation']:9.5f} "
              f"{row['test']:9.5f}")
    worst = min(min(row[role] for role in ("train", "validation", "test"))
                for row in results["rows"])
    results["worst_r"] = worst
    print(f"worst r: {worst:.5f} (goal >= 0.995; seed 001: 0.962-0.999)")
    write_results(results, options.output)
    return results


if __name__ == "__main__":
    main()
