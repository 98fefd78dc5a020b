"""Seed 002's experiment on the twin-thruster USV: modified BP against plain BP.

    python -m benchmarks.bench_seed002 [--output benchmarks/results/seed002.json]

Training data: the USV plant (Otter parameters, no current) under the ``usv-random`` recipe's
commands (:func:`vesselfmu.surrogates.datasets.usv_random_commands` without current: both
thrusters multi-level over their whole range, holds of 2-10 s, a third of the holds on one
common level so that straight runs at full ahead and astern are in the data; 3000 s at 10 Hz).
Each learner (``mlp-momentum``: seed 002's momentum back-propagation with a rate decaying
linearly from eta_max 0.9 to 0.01; ``mlp-bp``: plain back-propagation at the same rate 0.9,
held; a sigmoid hidden layer of M = N + K + 5 = 13 units, the same 30000 full-batch epochs)
learns the one-step dynamics (u, v, r at sample k and both propeller speeds averaged over the
step) -> (u_dot, v_dot, r_dot) (the mean over the 0.1 s step) on the first 90 % of the record
and its port-starboard mirror image; validation: the last 10 %. The step mean of the propeller
speeds, not the speed at sample k: the propeller time constant equals the step, so the speed
at k alone does not determine the step's thrust. Both learners' maps are port-starboard
symmetric by construction, as the plant is (the mean of f(s) and its mirror image M f(M s)), so
a straight run stays exactly straight and the two one-thruster cases of a level have the same
error.

Test: seed 002's cases (Table 1: one thruster at +-a with the other at 0, and both at +-a), for
a = 100, 500 and 1000 rpm scaled to this plant's range (x 0.9715: its astern limit is 971.5
rpm), each a 30 s free run from rest, never in the training data (the named scenarios of
:func:`vesselfmu.validation.thrust_scenarios.seed002_cases`, flown on the plant FMU). Written:
the standard deviation of the track error in x and y per case for both learners, like seed
002's Table 2 (0.028-0.325 m on its 1.3 m craft), and the errors per vehicle length. "Better" is
a lower median std in x and in y; in the straight runs, where y is zero for both, a lower x. The
median is over ``--draws`` independent draws (default 5): draw d flies the recipe with seed d
and starts both learners' weights from random_state d; the spread (min-max over the draws) is
printed beside each median. The per-length bound compares the median of the modified learner.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.plants.integrators import simulate
from vesselfmu.surrogates.datasets import usv_random_commands
from vesselfmu.surrogates.identifiers import make_identifier
from vesselfmu.surrogates.vehicles import NUMPY, vehicle_of
from vesselfmu.validation.cosim import ScenarioRunner
from vesselfmu.validation.thrust_scenarios import seed002_cases

from benchmarks.results_file import record_output, write_results
from benchmarks.scaled_model import ScaledModel

STEP = 0.1
SEED_LENGTH = 1.3  # m, seed 002's YL1300M
SEED_TABLE = {  # seed 002 Table 2: (traditional x, y), (modified x, y) [m]
    100: ((0.055, 0.033), (0.048, 0.028)), 500: ((0.139, 0.151), (0.121, 0.147)),
    1000: ((0.147, 0.325), (0.133, 0.287)), -100: ((0.062, 0.103), (0.044, 0.088)),
    -500: ((0.118, 0.103), (0.105, 0.096)), -1000: ((0.138, 0.289), (0.115, 0.244))}
EPOCHS = 30000
USV = vehicle_of(get_plant("usv"))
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


def draw_data(plant, params, draw: int):
    """Training and validation arrays of draw ``draw`` (the recipe with seed ``draw``)."""
    commands = usv_random_commands(samples=int(3000.0 / STEP), sample_time=STEP,
                                   current_fraction=0.0, seed=draw)
    states = simulate(plant, params, at_rest(), commands, STEP, 0.02)
    x, y = one_step_arrays(states)
    cut = int(0.9 * len(x))
    # the product's port-starboard mirror image (in still water u_r, v_r = u, v)
    mirror_x, mirror_y = USV.mirror(x[:cut], y[:cut])
    return ((np.concatenate([x[:cut], mirror_x]), np.concatenate([y[:cut], mirror_y])),
            (x[cut:], y[cut:]))


def main(argv=None) -> dict:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="benchmarks/results/seed002.json")
    parser.add_argument("--draws", type=int, default=5)
    options = parser.parse_args(argv)
    plant = get_plant("usv")
    params = plant.default_parameters
    scale = params.thruster_astern_limit / 1000.0
    tests = {}
    with tempfile.TemporaryDirectory(prefix="vesselfmu-seed002-") as scratch, \
            ScenarioRunner(build_plant_fmu("usv", Path(scratch) / "usv.fmu"), step=STEP) as runner:
        for level, case in seed002_cases(scale):  # flown on the plant FMU from rest
            series = runner.run(case).series
            tests[case.name] = (level, np.column_stack([series[n] for n in plant.state_names]))
    results = {"machine": platform.platform(), "scale": scale, "length_m": params.length,
               "draws": options.draws, "cases": {}}
    for draw in range(options.draws):
        train, validation = draw_data(plant, params, draw)
        for learner, hyper in LEARNERS.items():
            print(f"draw {draw + 1}/{options.draws}: training {learner}", file=sys.stderr,
                  flush=True)
            model = OneStepModel(make_identifier(learner, **hyper, random_state=draw)).fit(
                *train, validation=validation)
            for name, (level, truth) in tests.items():
                error = model.free_run(truth) - truth[:, 3:6]
                entry = results["cases"].setdefault(name, {"level_rpm": level})
                entry.setdefault(learner, {"draws": []})["draws"].append(
                    {"std_x_m": float(np.std(error[:, 0])), "std_y_m": float(np.std(error[:, 1])),
                     "final_position_error_m": float(np.hypot(*error[-1, :2]))})
    for entry in results["cases"].values():
        for learner in LEARNERS:
            draws = entry[learner]["draws"]
            for key in ("std_x_m", "std_y_m", "final_position_error_m"):
                values = [d[key] for d in draws]
                entry[learner][key] = float(np.median(values))
                entry[learner][f"{key}_range"] = [float(min(values)), float(max(values))]
    print(f"medians over {options.draws} draws [min-max]; m")
    print(f"{'case':16s} {'BP std x':>22s} {'BP std y':>22s} {'mod. x':>22s} {'mod. y':>22s}  "
          f"better  per length: ours / seed 002 modified BP")
    better_everywhere = True

    def cell(values, key):
        low, high = values[f"{key}_range"]
        return f"{values[key]:.4f} [{low:.4f}-{high:.4f}]"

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
        print(f"{name:16s} {cell(plain, 'std_x_m'):>22s} {cell(plain, 'std_y_m'):>22s} "
              f"{cell(modified, 'std_x_m'):>22s} {cell(modified, 'std_y_m'):>22s}  "
              f"{str(better):6s}  {ours:.4f} / {max(seed) / SEED_LENGTH:.4f}")
    results["modified_better_in_every_case"] = better_everywhere
    print(f"modified BP better in every case (medians over {options.draws} draws): "
          f"{better_everywhere}")
    write_results(results, options.output)
    return results


if __name__ == "__main__":
    main()
