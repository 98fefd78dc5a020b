"""Does a surrogate's accuracy hold over draws of its training data? Tanker, main job campaign.

    python -m benchmarks.bench_draws [--identifier abkowitz] [--data-seeds 0 1 2 ...]
                                     [--output benchmarks/results/draws.json]

Per data seed (the ``random`` recipe's seed; the main job's is 0): one surrogate trained on
30,000 samples of that draw, built as a native FMU and flown against the plant FMU on the main
job's 18-run campaign (turn35, zig-zag 10/10 and 20/20, both sides, deep, h/T 2.0 and 1.2)
through validation.comparison. Printed per draw: the training time, the worst replay error
max|e| / max|y| per channel over the runs and the run where y is worst (issue 19's goal: below
1 % everywhere), the least fraction of a run inside the training envelope (goal >= 99 %), the
threshold of each equation (cross-validated on measured data, the grid's least on a simulated
plant's exact accelerations) and its cross-validated ridge, and the draws that miss either goal.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import tempfile
from pathlib import Path

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.surrogates.datasets import make_dataset

from benchmarks.bench_ensemble import fly_trained
from benchmarks.results_file import record_output, write_results

SAMPLES = 30000
GOALS = {"worst replay error [%]": 1.0, "least fraction in envelope": 0.99}


def measure(identifier: str, seed: int, plant, plant_fmu, folder: Path) -> dict:
    data = make_dataset("random", plant=plant, samples=SAMPLES, seed=seed)
    trained, training_seconds, comparisons = fly_trained(identifier, data, plant, plant_fmu,
                                                         folder)
    worst, where, diverged = {}, {}, []
    for c in comparisons:
        run = f"{c['scenario']} {c['depth_label']}"
        if c["failures"]["replay"]:
            diverged.append(f"{run}: {c['failures']['replay']}")
            continue
        for channel, errors in c["series_errors"].items():
            if errors["max_relative_error"] > worst.get(channel, -1.0):
                worst[channel], where[channel] = errors["max_relative_error"], run
    summary = trained.surrogate.summary
    return {"data_seed": seed, "training_s": training_seconds, "worst_percent": worst,
            "worst_run": where, "diverged": diverged,
            "least_fraction_in_envelope": min(c["fraction_in_envelope"] for c in comparisons),
            "thresholds": summary.get("thresholds"), "ridges": summary.get("ridges"),
            "selected_terms": summary.get("selected_terms")}


def misses(row: dict) -> list[str]:
    """The goals a draw misses, in words."""
    found = [f"diverged: {'; '.join(row['diverged'])}"] if row["diverged"] else []
    over = {k: v for k, v in row["worst_percent"].items()
            if not v < GOALS["worst replay error [%]"]}
    if over:
        found.append("over 1 %: " + ", ".join(f"{k} {v:.2f} ({row['worst_run'][k]})"
                                              for k, v in over.items()))
    if row["least_fraction_in_envelope"] < GOALS["least fraction in envelope"]:
        found.append(f"in envelope {row['least_fraction_in_envelope']:.2f}")
    return found


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--identifier", default="abkowitz")
    parser.add_argument("--data-seeds", type=int, nargs="+", default=list(range(12)))
    parser.add_argument("--output", default="benchmarks/results/draws.json")
    args = parser.parse_args(argv)
    plant = get_plant("tanker")
    rows = []
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        plant_fmu = build_plant_fmu(plant, Path(scratch) / "tanker.fmu")
        for seed in args.data_seeds:
            print(f"  {args.identifier} on {SAMPLES} samples, data seed {seed} ...", flush=True)
            rows.append(measure(args.identifier, seed, plant, plant_fmu, Path(scratch)))
    channels = list(rows[0]["worst_percent"]) if rows else []
    print(f"\n{args.identifier}: worst replay max|e|/max|y| [%] over the 18 runs per data seed"
          "\n\n| data seed | training [s] | " + " | ".join(channels)
          + " | y worst in | least in envelope | thresholds X/Y/N | ridges X/Y/N |\n|"
          + "---|" * (len(channels) + 6))
    for row in rows:
        thresholds, ridges = ("/".join(f"{v:g}" for v in (row[key] or {}).values())
                              for key in ("thresholds", "ridges"))
        cells = [("inf" if math.isinf(row["worst_percent"].get(c, math.inf)) else
                  f"{row['worst_percent'][c]:.3f}") if c in row["worst_percent"] else "n/a"
                 for c in channels]
        print(f"| {row['data_seed']} | {row['training_s']:.1f} | " + " | ".join(cells)
              + f" | {row['worst_run'].get('y', '')} | {row['least_fraction_in_envelope']:.3f}"
              f" | {thresholds} | {ridges} |")
    missed = {row["data_seed"]: misses(row) for row in rows if misses(row)}
    print(f"\ndraws meeting every goal: {len(rows) - len(missed)} of {len(rows)}")
    for seed, found in missed.items():
        print(f"  data seed {seed}: {'; '.join(found)}")
    write_results({"machine": platform.platform(), "python": platform.python_version(),
                   "identifier": args.identifier, "samples": SAMPLES, "goals": GOALS,
                   "rows": rows, "draws_missing_a_goal": missed}, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
