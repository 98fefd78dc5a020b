"""Free-run accuracy of every identifier on every recipe, training times, ONNX inference cost.

    python -m benchmarks.bench_surrogates [--output benchmarks/results/surrogates.json]
        [--identifiers mdrbfn mlp-lm ...] [--recipes seed000 random prbs] [--samples 3000]

For each identifier x recipe: train on the recipe (3000 samples by default; 80/10/10 split),
then replay the tanker's 10/10 and 20/20 zig-zags from 16 kn to both sides, in deep water and at
h/T = 2.0 and 1.2 (flown on the plant FMU, never in any training set), and report per channel
u, v, r, x, y, psi, speed the max|e|/max|y| [percent] and NRMSE (by range) of the free run, and
for the deep 20/20 zig-zags also of the one-step-ahead prediction (from every recorded state,
one sample time of the dataset ahead: 1 s for the tanker's recipes), the measure seed 000's
figures appear to be. The "best" rows repeat the chosen identifiers on larger datasets. Also:
training seconds per identifier on 3000 samples of the random recipe, and the microseconds of
one onnxruntime call of the step graph.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.identifiers import IDENTIFIERS
from vesselfmu.surrogates.training import train_surrogate
from vesselfmu.validation.accuracy import CHANNELS, ahead_errors, channel_errors, reference_runs

from benchmarks.results_file import record_output, write_results

SCOPES = {"worst_deep_20_20": "deep 20/20", "worst_deep": "deep", "worst_all": "all",
          "worst_deep_20_20_one_step_ahead": "1-step"}
BEST = (("mlp-lbfgs", "random", 60000, {"hidden": (128, 128)}),
        ("mlp-lm", "random", 30000, {"hidden": (24,), "patience": 25}))


def onnx_microseconds(model: bytes, surrogate, repeats: int = 2000) -> float:
    session = ort.InferenceSession(model, providers=["CPUExecutionProvider"])
    feed = {"state": np.array([[8.0, 0.1, 0.001, 0.0, 0.0, 0.0, 0.1, 80.0]]),
            "command": np.array([[0.2, 80.0, 100.0]]), "dt": np.array([[0.1]]),
            "actuator": surrogate.actuator_vector}
    timings = []
    for _ in range(repeats):
        started = time.perf_counter()
        session.run(None, feed)
        timings.append(time.perf_counter() - started)
    return statistics.median(timings) * 1e6


def evaluate(result, runs) -> list[dict]:
    """Free-run and one-step-ahead (one sample time of the dataset) errors per run."""
    rows = []
    for ratio, run in runs:
        errors = channel_errors(result.surrogate, run)
        ahead = ahead_errors(result.surrogate, run, result.dataset.sample_time)
        rows.append({"manoeuvre": run.scenario.name, "depth_ratio": ratio,
                     "max_relative_error_percent": {c: errors[c]["max_relative_error"]
                                                    for c in CHANNELS},
                     "nrmse": {c: errors[c]["nrmse"] for c in CHANNELS},
                     "one_step_ahead_max_relative_error_percent": {
                         c: ahead[c]["max_relative_error"] for c in CHANNELS}})
    return rows


def worst(rows, key="max_relative_error_percent", deep_only=False, manoeuvre=None):
    chosen = [r for r in rows if (not deep_only or r["depth_ratio"] is None)
              and (manoeuvre is None or r["manoeuvre"].startswith(manoeuvre))]
    return {c: max(r[key][c] for r in chosen) for c in CHANNELS}


def main(argv=None):
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="benchmarks/results/surrogates.json")
    parser.add_argument("--identifiers", nargs="+", default=list(IDENTIFIERS))
    parser.add_argument("--recipes", nargs="+", default=["seed000", "random", "prbs"])
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--skip-best", action="store_true")
    options = parser.parse_args(argv)
    plant = get_plant("tanker")
    results = {"machine": platform.platform(), "samples": options.samples, "table": []}
    with tempfile.TemporaryDirectory() as folder:
        fmu = build_plant_fmu("tanker", Path(folder) / "tanker.fmu")
        runs = reference_runs(fmu, plant.default_parameters)
    plan = [(i, r, options.samples, {}) for r in options.recipes for i in options.identifiers]
    if not options.skip_best:
        plan += list(BEST)
    for identifier, recipe, samples, hyper in plan:
        data = make_dataset(recipe, samples=samples)
        print(f"training {identifier} on {recipe} ({samples} samples)", file=sys.stderr,
              flush=True)
        result = train_surrogate(identifier, data, hyper_parameters=hyper)
        rows = evaluate(result, runs)
        entry = {"identifier": identifier, "recipe": recipe, "samples": samples,
                 "hyper_parameters": {k: list(v) if isinstance(v, tuple) else v
                                      for k, v in hyper.items()},
                 "training_seconds": result.seconds,
                 "summary": result.surrogate.summary,
                 "onnx_microseconds": onnx_microseconds(result.onnx, result.surrogate),
                 "validation": result.metrics["validation"], "test": result.metrics["test"],
                 "worst_all": worst(rows), "worst_deep": worst(rows, deep_only=True),
                 "worst_deep_20_20": worst(rows, deep_only=True, manoeuvre="zigzag20_20"),
                 "worst_deep_20_20_one_step_ahead": worst(
                     rows, key="one_step_ahead_max_relative_error_percent", deep_only=True,
                     manoeuvre="zigzag20_20"),
                 "runs": rows}
        results["table"].append(entry)
    header = f"{'identifier':13s} {'recipe':8s} {'samples':>7s} {'train s':>8s} {'ort us':>7s} " \
             f"{'scope':9s} " + " ".join(f"{c:>8s}" for c in CHANNELS)
    print("max|e|/max|y| [%], worst over both sides, free run; 'deep 20/20' is seed 000's case, "
          "'all' = 10/10 and 20/20 at deep, h/T 2.0, 1.2; '1-step' = deep 20/20 predicted one "
          "sample time ahead of every recorded state")
    print(header)
    for entry in results["table"]:
        for scope, label in SCOPES.items():
            print(f"{entry['identifier']:13s} {entry['recipe']:8s} {entry['samples']:7d} "
                  f"{entry['training_seconds']:8.1f} {entry['onnx_microseconds']:7.1f} "
                  f"{label:9s} " + " ".join(
                      f"{min(entry[scope][c], 9999.0):8.2f}" for c in CHANNELS))
    units = [e["summary"].get("units") for e in results["table"] if e["identifier"] == "mdrbfn"]
    if units:
        print(f"mdrbfn units: {units}")
    write_results(results, options.output)


if __name__ == "__main__":
    main()
