"""Seed 002's experiment on the twin-thruster USV: modified BP against plain BP.

    python benchmarks/bench_seed002.py [--output benchmarks/results/seed002.json]

Training data: the USV plant (Otter parameters, no current) under the ``usv-random`` recipe's
commands (:func:`surrogates.datasets.usv_random_commands` without current): random multi-level
commands of both thrusters over their whole range, each direction to its own limit (holds of
2-10 s; in a third (0.33) of the holds both thrusters share one level, otherwise the levels are
independent; 3000 s at 10 Hz). Independent levels alone almost never put both propellers near
full ahead or full astern together, so the straight runs at +-1000 rpm (2.96 and -1.72 m/s) lay
outside the training speeds (-1.52..2.55 m/s) and were extrapolated. Each learner
(``mlp-momentum``: seed 002's momentum back-propagation with a linearly decaying rate from
eta_max 0.9 to 0.01; ``mlp-bp``: plain back-propagation at the same rate 0.9, held; sigmoid
hidden layer of M = N + K + 5 = 13 units, the same 30000 full-batch epochs) learns the one-step
dynamics (u, v, r at sample k, port and starboard propeller speeds averaged over the step,
(n_k + n_k+1) / 2) -> (u_dot, v_dot, r_dot) (mean over the 0.1 s step), on the first 90 % of the
record and its port-starboard mirror image (``TwinThrusterCraft.mirror_map``; the plant is
symmetric about its centreline: (u, -v, -r, starboard, port) -> (u_dot, -v_dot, -r_dot);
validation: the last 10 %, not mirrored). The propeller time constant equals the step, so after
a command change the speed at sample k alone does not determine the step's thrust: with n_k
only, even a quartic polynomial leaves 4 / 3 / 15 % of the u_dot / v_dot / r_dot variance
unexplained (0.5 / 0.6 / 3 % with the step mean), and the network's fit was held at that floor.
Both learners' models are port-starboard symmetric by construction, as the plant is: the
prediction is the mean of the network's f(s) and its mirror image M f(M s) (M: (u, -v, -r,
starboard, port) -> (u_dot, -v_dot, -r_dot)), so a straight run (both thrusters equal) stays
exactly straight and the two one-thruster cases of a level have the same error. Measured on the
network alone (no symmetry): the same data and nets gave both +1000 rpm a y error of 0.81 m
(modified) from a spurious turn, and port/starboard errors of one level differed up to 4 times
(starboard -500: plain BP better in x); with it, both +1000 has y 0 and x 0.64 m.
The propeller speeds are measured inputs (seed 002's two rpms), not targets; the free run reads
them from the recorded test run. The track (x, y, psi) is integrated from the predicted
velocities. Test: seed 002's cases (Table 1: one thruster at +-a with the other at 0, and both
at +-a), for a = 100, 500 and 1000 rpm scaled to this plant's range (x 0.9715: its astern limit
is 971.5 rpm), each a 30 s free run from rest, never in the training data (the named scenarios
of :func:`validation.thrust_scenarios.seed002_cases`, flown on the plant FMU). Printed: the
standard deviation of the track error in x and y per case for both learners, like seed 002's
Table 2 (0.028-0.325 m on its 1.3 m craft), and the errors per vehicle length. "Better" is a
lower std in x and in y; in the straight runs, where y is zero for both, a lower x.

Read one case's verdict as one draw: with other excitation draws, initial weights and settings
(18 units; a fifth of the shared levels at full ahead or astern; the map also made zero at rest;
the mean of two networks), plain BP's std x on port -100 rpm ranged 0.0008-0.23 m, while the
modified BP's validation MSE stayed 6-11 times lower (0.005-0.016 against 0.061-0.132) in
every draw; none of those settings met both "better" and seed 002's error per length in all 18
cases (with 30 units the modified BP diverges at eta_max 0.9).
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

from fmu_build.builder import build_plant_fmu
from plants import get_plant
from plants.integrators import simulate
from surrogates.datasets import usv_random_commands
from surrogates.identifiers import make_identifier
from surrogates.vehicles import NUMPY, vehicle_of
from validation.cosim import FmuRunner
from validation.thrust_scenarios import seed002_cases

from results_file import write_results  # benchmarks/ siblings
from scaled_model import ScaledModel

STEP = 0.1
SEED_LENGTH = 1.3  # m, seed 002's YL1300M
SEED_TABLE = {  # seed 002 Table 2: (traditional x, y), (modified x, y) [m]
    100: ((0.055, 0.033), (0.048, 0.028)), 500: ((0.139, 0.151), (0.121, 0.147)),
    1000: ((0.147, 0.325), (0.133, 0.287)), -100: ((0.062, 0.103), (0.044, 0.088)),
    -500: ((0.118, 0.103), (0.105, 0.096)), -1000: ((0.138, 0.289), (0.115, 0.244))}
EPOCHS = 30000
USV = vehicle_of("usv")
STRAIGHT = 1e-9  # m: a std of y below this is a straight run kept straight by symmetry
LEARNERS = {"mlp-bp": {"hidden": (13,), "eta": 0.9, "max_epochs": EPOCHS, "patience": EPOCHS},
            "mlp-momentum": {"hidden": (13,), "eta_max": 0.9, "eta_min": 0.01,
                             "momentum": 0.9, "max_epochs": EPOCHS, "patience": EPOCHS}}


def at_rest() -> np.ndarray:
    return np.zeros(8)


def step_features(velocity: np.ndarray, speeds: np.ndarray, next_speeds: np.ndarray):
    """(u, v, r) at sample k and the propeller speeds averaged over the step k -> k + 1."""
    return np.concatenate([velocity, 0.5 * (speeds + next_speeds)], axis=-1)


def one_step_arrays(states: np.ndarray):
    """Features (u, v, r, step-mean port and starboard speeds) and mean accelerations over each
    step."""
    features = step_features(states[:-1, :3], states[:-1, 6:8], states[1:, 6:8])
    targets = np.diff(states[:, :3], axis=0) / STEP
    return features, targets


class OneStepModel(ScaledModel):
    """A learner of the one-step accelerations, port-starboard symmetric by construction, run
    free from a start state."""

    def predict(self, x):
        """The mean of the learned map and its mirror image, f(s) and M f(M s), as the
        product's USV surrogate (:meth:`surrogates.vehicles.Vehicle.symmetric`)."""
        return USV.symmetric(NUMPY, x, super().predict)

    def free_run(self, truth: np.ndarray) -> np.ndarray:
        """Track (N, 3: x, y, psi) from the recorded propeller speeds and the start state."""
        velocity = truth[0, :3].copy()
        track = np.zeros((len(truth), 3))
        track[0] = truth[0, 3:6]
        for k in range(len(truth) - 1):
            feature = step_features(velocity, truth[k, 6:8], truth[k + 1, 6:8])[None, :]
            acceleration = self.predict(feature)[0]
            new = velocity + STEP * acceleration
            mean = 0.5 * (velocity + new)
            psi = track[k, 2] + STEP * mean[2]
            heading = 0.5 * (track[k, 2] + psi)
            track[k + 1] = [track[k, 0] + STEP * (mean[0] * np.cos(heading)
                                                 - mean[1] * np.sin(heading)),
                            track[k, 1] + STEP * (mean[0] * np.sin(heading)
                                                 + mean[1] * np.cos(heading)), psi]
            velocity = new
        return track


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="benchmarks/results/seed002.json")
    options = parser.parse_args(argv)
    plant = get_plant("usv")
    params = plant.default_parameters
    scale = params.thruster_astern_limit / 1000.0
    # the product's usv-random recipe in still water, 3000 s
    commands = usv_random_commands(samples=int(3000.0 / STEP), sample_time=STEP,
                                   current_fraction=0.0)
    states = simulate(plant, params, at_rest(), commands, STEP, 0.02)
    x, y = one_step_arrays(states)
    cut = int(0.9 * len(x))
    # the product's port-starboard mirror image (in still water u_r, v_r = u, v)
    mirror_x, mirror_y = USV.mirror(x[:cut], y[:cut])
    train_x, train_y = np.concatenate([x[:cut], mirror_x]), np.concatenate([y[:cut], mirror_y])
    tests = {}
    with tempfile.TemporaryDirectory(prefix="vesselfmu-seed002-") as scratch, \
            FmuRunner(build_plant_fmu("usv", Path(scratch) / "usv.fmu"), step=STEP) as runner:
        for level, case in seed002_cases(scale):  # flown on the plant FMU from rest
            series = runner.run(case).series
            tests[case.name] = (level, np.column_stack([series[n] for n in plant.state_names]))
    results = {"machine": platform.platform(), "scale": scale, "length_m": params.length,
               "cases": {}}
    for learner, hyper in LEARNERS.items():
        print(f"training {learner}", file=sys.stderr, flush=True)
        model = OneStepModel(make_identifier(learner, **hyper)).fit(
            train_x, train_y, validation=(x[cut:], y[cut:]))
        for name, (level, truth) in tests.items():
            error = model.free_run(truth) - truth[:, 3:6]
            entry = results["cases"].setdefault(name, {"level_rpm": level})
            entry[learner] = {"std_x_m": float(np.std(error[:, 0])),
                              "std_y_m": float(np.std(error[:, 1])),
                              "final_position_error_m": float(np.hypot(*error[-1, :2]))}
    print(f"{'case':16s} {'BP std x':>9s} {'BP std y':>9s} {'mod. x':>9s} {'mod. y':>9s}  "
          f"better  (m; per length: ours / seed 002 modified BP)")
    better_everywhere = True
    for name, entry in results["cases"].items():
        plain, modified = entry["mlp-bp"], entry["mlp-momentum"]
        straight = max(modified["std_y_m"], plain["std_y_m"]) < STRAIGHT
        better = (modified["std_x_m"] < plain["std_x_m"]
                  and (modified["std_y_m"] < plain["std_y_m"] or straight))
        entry["modified_better"] = better
        better_everywhere &= better
        seed = SEED_TABLE[entry["level_rpm"]][1]
        ours = max(modified["std_x_m"], modified["std_y_m"]) / params.length
        entry["per_length"] = {"ours": ours, "seed002": max(seed) / SEED_LENGTH}
        print(f"{name:16s} {plain['std_x_m']:9.4f} {plain['std_y_m']:9.4f} "
              f"{modified['std_x_m']:9.4f} {modified['std_y_m']:9.4f}  {str(better):6s}  "
              f"{ours:.4f} / {max(seed) / SEED_LENGTH:.4f}")
    results["modified_better_in_every_case"] = better_everywhere
    print(f"modified BP better in every case: {better_everywhere}")
    write_results(results, options.output)
    return results


if __name__ == "__main__":
    main()
