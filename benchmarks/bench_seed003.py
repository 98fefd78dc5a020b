"""Seed 003's experiment on the vectored-thrust AUV: wide ReLU MLP against a linear model.

    python -m benchmarks.bench_seed003 [--output benchmarks/results/seed003.json] [--seconds 2000]
                                       [--seed 0]

Data: the AUV plant at 10 Hz under random thrust (5-40 N, holds of 5-30 s) and random yaw and
pitch deflections (+-30 deg, holds of 2-10 s; the pitch command is trimmed by -theta so the
vehicle does not loop). Seed 003's 13 features: phi, theta, psi, u, v, w, p, q, r, the two
deflections (its servo positions), the thrust and the thrust command (its two rpms). psi is the
heading as a compass reports it, wrapped into [-pi, pi]: the plant's psi state is unwrapped and
drifts by whole turns (the last 10 % of a 2000 s record lies at -42..-33 rad, outside the
-24..22 rad of the first 80 %), which the MLP, scaled to [0, 1] on the training range, would have
to extrapolate; with no current the heading does not enter the dynamics. Targets:
the yaw, pitch and roll accelerations at the next sample (one step ahead, from the plant, not
among the inputs). Contiguous 80/10/10 split. ``mlp-relu`` (one wide ReLU layer, exponential
rate decay, patience, two-phase restart; inputs scaled to [0, 1]) against ``linear``
(f = A x + B u by least squares). Printed: normalised test RSS per channel,
100 sum(e^2) / sum((y - mean y)^2), like seed 003's Table 1 (MLP 4.2 / 5.2 / 1.8 against
linear 19.2 / 11.0 / 6.5 for yaw / pitch / roll). Goal: the MLP at most a quarter of the linear
model's RSS on each channel.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time

import numpy as np

from vesselfmu.plants import get_plant
from vesselfmu.plants.integrators import advance
from vesselfmu.surrogates.identifiers import make_identifier

from benchmarks.results_file import record_output, write_results
from benchmarks.scaled_model import ScaledModel

STEP = 0.1
CHANNELS = ("yaw", "pitch", "roll")
LEARNERS = {"mlp-relu": {"hidden": (2500,), "max_epochs": 300, "patience": 30,
                         "batch_size": 1000},
            "linear": {}}


def levels(rng, samples: int, low: float, high: float, hold: tuple[float, float]):
    column, k = np.empty(samples), 0
    while k < samples:
        length = int(rng.uniform(*hold) / STEP)
        column[k:k + length] = rng.uniform(low, high)
        k += length
    return column


def record(seconds: float, seed: int = 0):
    """(features (N, 13), next-sample accelerations (N, 3): yaw, pitch, roll)."""
    plant = get_plant("auv")
    params = plant.default_parameters
    rng = np.random.default_rng(seed)
    samples = int(seconds / STEP)
    limit = params.deflection_limit
    thrust = levels(rng, samples, 5.0, params.thrust_limit, (5.0, 30.0))
    yaw = levels(rng, samples, -limit, limit, (2.0, 10.0))
    pitch = levels(rng, samples, -limit, limit, (2.0, 10.0))
    state = plant.initial_state(np.array([thrust[0], 0.0, 0.0]), params, {"initial_depth": 50.0})
    rows, accelerations = [], []
    for k in range(samples):
        command = np.array([thrust[k], yaw[k], float(np.clip(pitch[k] - state[10], -limit,
                                                             limit))])
        heading = math.remainder(state[11], 2.0 * math.pi)  # compass heading, [-pi, pi]
        rows.append(np.concatenate([state[9:11], [heading], state[0:6], state[13:15],
                                    [state[12], command[0]]]))
        state = advance(plant, params, state, command, STEP, 0.02)
        rate = plant.derivatives(state, command, params)
        accelerations.append([rate[5], rate[4], rate[3]])
    return np.array(rows), np.array(accelerations)


def normalised_rss(truth: np.ndarray, guess: np.ndarray) -> list[float]:
    residual = np.sum((truth - guess) ** 2, axis=0)
    spread = np.sum((truth - truth.mean(axis=0)) ** 2, axis=0)
    return [float(v) for v in 100.0 * residual / spread]


def main(argv=None) -> dict:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="benchmarks/results/seed003.json")
    parser.add_argument("--seconds", type=float, default=2000.0)
    parser.add_argument("--seed", type=int, default=0, help="seed of the random commands")
    options = parser.parse_args(argv)
    print(f"recording {options.seconds:g} s of the AUV at 10 Hz", file=sys.stderr, flush=True)
    x, y = record(options.seconds, options.seed)
    n = len(x)
    train, validation, test = slice(0, int(0.8 * n)), slice(int(0.8 * n), int(0.9 * n)), \
        slice(int(0.9 * n), n)
    results = {"machine": platform.platform(), "samples": n, "seed": options.seed,
               "learners": {}}
    for learner, hyper in LEARNERS.items():
        print(f"training {learner}", file=sys.stderr, flush=True)
        model = ScaledModel(make_identifier(learner, **hyper))
        started = time.perf_counter()
        model.fit(x[train], y[train], validation=(x[validation], y[validation]))
        seconds = time.perf_counter() - started
        guess = model.predict(x[test])
        results["learners"][learner] = {"test_normalised_rss_percent": dict(zip(
            CHANNELS, normalised_rss(y[test], guess))), "training_seconds": seconds}
    mlp = results["learners"]["mlp-relu"]["test_normalised_rss_percent"]
    linear = results["learners"]["linear"]["test_normalised_rss_percent"]
    print(f"{'channel':8s} {'MLP RSS':>9s} {'linear RSS':>11s} {'ratio':>7s}   seed 003 (MLP / "
          f"linear)")
    seed = {"yaw": (4.2, 19.2), "pitch": (5.2, 11.0), "roll": (1.8, 6.5)}
    for channel in CHANNELS:
        print(f"{channel:8s} {mlp[channel]:9.3f} {linear[channel]:11.3f} "
              f"{mlp[channel] / linear[channel]:7.3f}   {seed[channel][0]} / {seed[channel][1]}")
    results["goal_met"] = all(mlp[c] <= 0.25 * linear[c] for c in CHANNELS)
    print(f"MLP at most a quarter of the linear RSS on every channel: {results['goal_met']}")
    write_results(results, options.output)
    return results


if __name__ == "__main__":
    main()
