"""Surrogates from recorded trials: the synthetic trials of the KVLCC2 model in wind and noise.

    python -m benchmarks.bench_trials [--seeds 0 1 2 3] [--training-runs 8 16]
                                      [--identifiers abkowitz linear mlp-lbfgs hybrid]
                                      [--output benchmarks/results/trials.json]

Per seed and number of training runs: ``vesselfmu make-trials`` (surrogates/synthetic_trials.py:
random manoeuvres with astern segments for training; zig-zags 10/10 and 20/20 and 35 deg
turning circles to both sides held out; true wind 0-4 m/s with gusts, sensor noise, frozen GNSS
fixes, 10 Hz), each identifier trained from the random runs with the vessel file (split by
whole runs), built as a native FMU and replayed on the held-out runs as ``vesselfmu validate
--trial`` does (validation/trial_replay.py). Goals (issue 20): zig-zags, median final position
error <= 0.5 L; turning circles, advance and tactical diameter within 5 %; no run diverging.
The other identifiers run on the first seed and the first number of runs only. "true model":
the generator's own equations replayed as the surrogates are (from the trial's smoothed first
state, with the recorded actuator states and wind): the error the recording's noise leaves to
any model, the floor under the goal.
"""

from __future__ import annotations

import argparse
import glob
import math
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vesselfmu.fmu_build.builder import build_surrogate_fmu
from vesselfmu.plants import get_plant
from vesselfmu.plants.integrators import rk4_step
from vesselfmu.surrogates.fmu_runner import FmuFile
from vesselfmu.surrogates.synthetic_trials import make_trials, substeps, wind_derivatives
from vesselfmu.surrogates.training import UnfitModelError, save, train_surrogate
from vesselfmu.surrogates.trials import load_trials, reference_run
from vesselfmu.surrogates.vessel import VesselDescription
from vesselfmu.validation import trial_replay

from benchmarks.results_file import record_output, write_results


def measure(identifier: str, folder: Path, scratch: Path) -> dict:
    vessel = VesselDescription.read(folder / "vessel.toml")
    data = load_trials(sorted(glob.glob(str(folder / "random_*.csv"))))
    started = time.perf_counter()
    try:
        trained = train_surrogate(identifier, data.dataset, parts=data.parts, vessel=vessel)
    except UnfitModelError as error:
        return {"identifier": identifier, "refused": str(error)}
    seconds = time.perf_counter() - started
    model = scratch / f"{folder.name}_{identifier}.onnx"
    save(trained, model)
    fmu = build_surrogate_fmu(model, scratch / f"{folder.name}_{identifier}.fmu", native=True)
    held_out = sorted(glob.glob(str(folder / "zigzag*.csv"))) + sorted(
        glob.glob(str(folder / "turn*.csv")))
    with FmuFile(fmu) as fmu_file:
        runs = [trial_replay.replay_trial(fmu_file, path, vessel.length) for path in held_out]
    return {"identifier": identifier, "training_s": seconds,
            "smoothing_window_s": data.report["smoothing"]["window_s"],
            "samples": len(data.dataset), "metrics": trained.metrics,
            "summary": trial_replay.summary(runs),
            "runs": [{"run": r.name, "failure": r.failure, **{k: r.metrics[k] for k in (
                "final_position_error_L", "max_position_error_L", "max_heading_error_deg")},
                "imo": r.metrics.get("imo")} for r in runs]}


def true_model_replay(folder: Path) -> dict:
    """Final position error [L] of the generator's equations (the KVLCC2 model in wind) replayed
    on each held-out run of ``folder`` as validation/trial_replay.py replays a surrogate, and
    the zig-zags' median."""
    p = get_plant("kvlcc2").default_parameters

    def rate(state, held, params):  # the recorded actuator states are held: no servo, no lag
        derivative = wind_derivatives(state, held[0], held[1], params)
        derivative[6:] = 0.0
        return derivative

    errors = {}
    for path in sorted(glob.glob(str(folder / "zigzag*.csv"))) + sorted(
            glob.glob(str(folder / "turn*.csv"))):
        trial = reference_run(path)
        states, wind, h = trial.states, trial.wind, trial.sample_time
        count = substeps(h)
        state = states[0].copy()
        for k in range(len(states) - 1):
            state[6:] = states[k, 6:]
            for _ in range(count):
                state = rk4_step(rate, state, (states[k, 6:], wind[k]), p, h / count)
        errors[Path(path).name] = float(math.hypot(*(state[3:5] - states[-1, 3:5])) / p.length)
    zigzags = [v for k, v in errors.items() if k.startswith("zigzag")]
    return {"runs": errors, "zigzag_median_final_position_error_L": float(np.median(zigzags))}


def _cell(value, digits=3):
    return "n/a" if value is None else f"{value:.{digits}f}"


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--training-runs", type=int, nargs="+", default=[8, 16])
    parser.add_argument("--identifiers", nargs="+",
                        default=["abkowitz", "linear", "mlp-lbfgs", "hybrid"])
    parser.add_argument("--output", default="benchmarks/results/trials.json")
    args = parser.parse_args(argv)
    rows, floors = [], {}
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        scratch = Path(scratch)
        for runs in args.training_runs:
            for seed in args.seeds:
                folder = scratch / f"trials_{runs}_{seed}"
                make_trials(folder, seed=seed, training_runs=runs)
                if seed not in floors:  # the held-out runs do not depend on the training runs
                    floors[seed] = true_model_replay(folder)
                first = seed == args.seeds[0] and runs == args.training_runs[0]
                for identifier in args.identifiers if first else args.identifiers[:1]:
                    print(f"  seed {seed}, {runs} training runs: {identifier} ...", flush=True)
                    rows.append({"seed": seed, "training_runs": runs,
                                 **measure(identifier, folder, scratch)})
    print("\n| identifier | training runs | seed | training [s] | zig-zag median final error "
          "[L] | 1st overshoot error [deg] | turn advance error [%] | tactical diameter "
          "error [%] | diverged | true model [L] |\n|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        if "refused" in row:
            print(f"| {row['identifier']} | {row['training_runs']} | {row['seed']} | refused: "
                  f"{row['refused']} | | | | | | |")
            continue
        s = row["summary"]
        zigzag, turn = s.get("zigzag", {}), s.get("turning_circle", {})
        print(f"| {row['identifier']} | {row['training_runs']} | {row['seed']} | "
              f"{row['training_s']:.1f} | {_cell(zigzag.get('median_final_position_error_L'))} | "
              f"{_cell(zigzag.get('median_abs_first_overshoot_error'), 2)} | "
              f"{_cell(turn.get('median_abs_advance_per_length_error_percent'), 2)} | "
              f"{_cell(turn.get('median_abs_tactical_diameter_per_length_error_percent'), 2)} | "
              f"{s['diverged']} of {s['runs']} | "
              f"{_cell(floors[row['seed']]['zigzag_median_final_position_error_L'])} |")
    print("\nper run (abkowitz): final position error [L]")
    for row in rows:
        if row["identifier"] != "abkowitz" or "refused" in row:
            continue
        cells = []
        for run in row["runs"]:
            text = f"{run['run'].removesuffix('.csv')} {_cell(run['final_position_error_L'], 2)}"
            if run["failure"]:
                text += f" ({run['failure']})"
            cells.append(text)
        print(f"  {row['training_runs']} runs, seed {row['seed']}: " + ", ".join(cells))
    print("\ntrue model (the generator's equations replayed alike): final position error [L]")
    for seed, floor in floors.items():
        print(f"  seed {seed}: " + ", ".join(f"{name.removesuffix('.csv')} {value:.2f}"
                                             for name, value in floor["runs"].items()))
    write_results({"machine": platform.platform(), "python": platform.python_version(),
                   "rows": rows, "true_model": {str(k): v for k, v in floors.items()}},
                  args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
