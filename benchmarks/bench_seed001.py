"""Seed 001's experiment on the tanker in shallow water: PMM data -> MLPs by LM and by Rprop.

    python benchmarks/bench_seed001.py [--output benchmarks/results/seed001.json]

The captive tanker FMU flies seed 001's PMM matrix (h/T = 2.0 and 1.2; 6, 11, 16 kn; static
drift, pure sway, pure yaw, combined yaw and drift; 126 runs), split by whole runs 8:1:1. For
each trainer (mlp-lm, mlp-rprop) and network ((10) and (10, 8, 5) sigmoid units):

* set 1: kinematics (u, v, r, their rates, rudder, shaft speed, depth) -> X, Y, N, through the
  prime-system force surrogate (:class:`surrogates.captive.ForceSurrogate`);
* set 2: forces X, Y, N, the sway position y, heading psi and course over ground relative to
  the carriage, the propeller speed, depth and carriage speed U -> u, v, r (seed 001's inverse
  model). Seed 001 fed the carriage positions x, y and the course over ground; here the surge
  position relative to the carriage is zero by construction, and the speed information x
  carries enters as the carriage speed U (the test's set point, dx/dt) and the propeller speed
  (at the self-propulsion point of U): without them, a run at zero drift has no force that
  tells 6 kn from 16 kn. Course and heading together give the drift angle over ground (pure
  sway: course = path slope, heading 0; static drift: heading = drift, course 0). As in set 1
  the network works in the prime system (:class:`PrimeInverse`): inputs X/(U^2 L^2),
  Y/(U^2 L^2), N/(U^2 L^3), y/L, psi, n L/U, z = T/(h - T), the Froude number and the course;
  outputs u/U, v/U, r L/U (standard scaling of every column). In dimensional units the yaw
  rate of a 6 kn run is 3/8 of a 16 kn one's and the forces 1/7, so one network had to learn
  three different maps; in prime units the speeds share one map (LM (10, 8, 5) yaw-rate r:
  0.971-0.994 -> >= 0.996). Measured on the (10) networks: without the course, yaw-rate r
  0.86-0.98 and sway r 0.970-0.995; with the course in place of the heading (seed 001's exact
  inputs) LM (10) reaches yaw-rate r 0.926-0.966 (seed 001: 0.962-0.973); with both
  0.993-0.997, depending on the initialisation.

Rprop (trainrp's step settings) gets 20,000 full-batch epochs and keeps the weights of the best
validation epoch (patience = budget): with 3,000 epochs it was still improving at the last one
(set 1, (10): best epoch 3,000, X validation r 0.991; with 20,000: 0.9985), and a patience of
2,000 stopped set 2's (10, 8, 5) on a plateau at epoch 6,886 (yaw-rate validation r 0.9936;
its best validation epoch over 20,000 is 19,924: 0.9952). LM keeps 200 epochs, patience 20.

Each trainer and network is trained from RESTARTS = 3 initialisations (random_state 0, 1, 2)
and the one with the lowest validation MSE is kept (the test runs play no part in the choice).
The hidden layers start as MATLAB's feed-forward networks do (Nguyen-Widrow, initnw; the
figures above that compare inputs were measured with torch's uniform start).

Set 1 trains one network for X, Y and N (the product's force surrogate). Set 2 trains one
network per output (u, v, r), where seed 001 trained one with three outputs: shared hidden units
serve all three maps, and the yaw rate, the hardest, is fitted worst. Measured on Rprop (10),
random_state 0: the three-output network's yaw-rate r (train, validation, test) 0.99605 /
0.99316 / 0.99625 with its best validation epoch at 13,005 of 60,000 (not a matter of epochs), a
yaw-rate network of its own 0.99909 / 0.99723 / 0.99911 in 20,000 epochs. With three-output
networks (best of the restarts) set 2's yaw-rate r was LM (10) 0.9960-0.9969, LM (10, 8, 5)
0.9982-0.9986, Rprop (10) 0.9932-0.9963 and Rprop (10, 8, 5) 0.9914-0.9969, below the goal.

Prints Pearson r on the training, validation and test runs per output, like seed 001's Tables 5
and 6 (seed 001: r = 0.962-0.999). Goal: every r >= 0.995. Measured: every r >= 0.9993 in set 1
and >= 0.9971 in set 2 (yaw rate: LM 0.9971-0.9990, Rprop 0.9972-0.9996; u and v >= 0.99998).
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fmu_build.builder import build_plant_fmu
from plants import get_plant
from surrogates.captive import ForceSurrogate
from surrogates.identifiers import make_identifier
from validation.pmm import fly_captive, seed001_matrix, split_runs

from results_file import write_results  # benchmarks/ siblings
from surrogates.dynamics import Scaler
from surrogates.vehicles import GRAVITY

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
