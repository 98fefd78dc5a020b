"""Does an ensemble's spread tell where the surrogate's error is? Tanker, the main job's campaign.

    python -m benchmarks.bench_ensemble [--identifiers abkowitz hybrid mlp-lbfgs] [--members 5]
                                        [--data-seeds 0] [--output benchmarks/results/ensemble.json]

Per identifier: an ensemble of ``--members`` trained on the main job's tanker dataset (recipe
``random``, 30,000 samples; members differ by seed and block bootstrap, surrogates/ensemble.py),
built as a native FMU, flown against the plant FMU on the main job's 18-run campaign (turn35,
zig-zag 10/10 and 20/20, both sides, deep, h/T 2.0 and 1.2) through validation.comparison; per
run and channel u, v, r the spread (max over the replay of the members' standard deviation /
max|y|) against the replay error (max|e| / max|y|), and Spearman's rank correlation of the two
over the runs (validation/uncertainty.py; goal >= 0.7). Also the training time and the worst
replay error of the ensemble's mean per channel. ``--data-seeds``: the dataset's draws (the
recipe's seed; the main job's is 0), each identifier on each.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.pipelines.main_job import job_campaign
from vesselfmu.plants import get_plant
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation.comparison import channels_of, compare
from vesselfmu.validation.uncertainty import spread_error_correlation

from benchmarks.results_file import record_output, write_results

SAMPLES = 30000


def fly_trained(identifier: str, data, plant, plant_fmu, folder: Path, members: int = 1):
    """(training result, training time [s], comparisons): ``identifier`` (an ensemble of
    ``members`` where > 1) trained on ``data``, built as a native FMU in ``folder`` and flown
    against ``plant_fmu`` on the main job's campaign."""
    started = time.perf_counter()
    trained = train_surrogate(identifier, data, plant=plant, ensemble=members)
    training_seconds = time.perf_counter() - started
    model = folder / f"{identifier}.onnx"
    save(trained, model)
    fmu = build_surrogate_fmu(model, folder / f"{identifier}.fmu", native=True)
    comparisons = compare(plant_fmu, fmu, job_campaign(plant), plant.default_parameters.length,
                          channels=channels_of(plant), progress=lambda text: None)
    return trained, training_seconds, comparisons


def measure(identifier: str, members: int, data, plant_fmu, folder: Path, seed: int) -> dict:
    trained, training_seconds, comparisons = fly_trained(identifier, data, get_plant("tanker"),
                                                         plant_fmu, folder, members)
    runs = [{"scenario": f"{c['scenario']} {c['depth_label']}", "failures": c["failures"],
             "fraction_in_envelope": c["fraction_in_envelope"], "spread_percent": c["spread"],
             "replay_max_relative_error": {k: v["max_relative_error"]
                                           for k, v in c["series_errors"].items()}}
            for c in comparisons]
    return {"identifier": identifier, "data_seed": seed, "members": members,
            "training_s": training_seconds,
            "test_metrics": trained.metrics["test"], "runs": runs,
            "spread_error_correlation": spread_error_correlation(comparisons)}


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--identifiers", nargs="+", default=["abkowitz", "hybrid", "mlp-lbfgs"])
    parser.add_argument("--members", type=int, default=5)
    parser.add_argument("--data-seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--output", default="benchmarks/results/ensemble.json")
    args = parser.parse_args(argv)
    plant = get_plant("tanker")
    rows = []
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        plant_fmu = build_plant_fmu(plant, Path(scratch) / "tanker.fmu")
        for seed in args.data_seeds:
            data = make_dataset("random", plant=plant, samples=SAMPLES, seed=seed)
            for identifier in args.identifiers:
                print(f"  {identifier}: ensemble of {args.members} on {SAMPLES} samples (data "
                      f"seed {seed}) ...", flush=True)
                rows.append(measure(identifier, args.members, data, plant_fmu, Path(scratch),
                                    seed))
    print("\n| identifier | data seed | members | training [s] | Spearman u | v | r | pooled | "
          "runs |\n|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        rho = row["spread_error_correlation"] or {"per_channel": {}, "pooled": None, "runs": 0}

        def cell(value):
            return "n/a" if value is None else f"{value:.3f}"
        print(f"| {row['identifier']} | {row['data_seed']} | {row['members']} | "
              f"{row['training_s']:.1f} | "
              + " | ".join(cell(rho["per_channel"].get(c)) for c in ("u", "v", "r"))
              + f" | {cell(rho['pooled'])} | {rho['runs']} |")
    print("\n| identifier | data seed | run | u spread / error [%] | v spread / error [%] | "
          "r spread / error [%] |\n|---|---|---|---|---|---|")
    for row in rows:
        for run in row["runs"]:
            errors, spreads = run["replay_max_relative_error"], run["spread_percent"]
            if run["failures"]["replay"]:
                print(f"| {row['identifier']} | {row['data_seed']} | {run['scenario']} | "
                      f"diverged: {run['failures']['replay']} | | |")
                continue
            print(f"| {row['identifier']} | {row['data_seed']} | {run['scenario']} | "
                  + " | ".join(
                f"{spreads.get(c, float('nan')):.3g} / {errors[c]:.3g}" for c in ("u", "v", "r"))
                + " |")
    print("\nworst replay max|e|/max|y| [%] of the ensemble mean per channel:")
    for row in rows:
        worst, diverged = {}, [r["scenario"] for r in row["runs"] if r["failures"]["replay"]]
        for run in row["runs"]:
            if run["failures"]["replay"]:
                continue
            for channel, value in run["replay_max_relative_error"].items():
                worst[channel] = max(worst.get(channel, 0.0), value)
        print(f"  {row['identifier']} (data seed {row['data_seed']}): "
              + ", ".join(f"{k} {v:.2f}" for k, v in worst.items())
              + (f"; diverged: {', '.join(diverged)}" if diverged else ""))
    write_results({"machine": platform.platform(), "python": platform.python_version(),
                   "samples": SAMPLES, "data_seeds": args.data_seeds, "rows": rows},
                  args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
