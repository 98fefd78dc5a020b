"""Surrogates of KVLCC2, the USV and the AUV: training, campaign fidelity, step cost.

    python -m benchmarks.bench_plant_surrogates [--identifier mlp-lbfgs] [--plants usv ...]
                              [--output benchmarks/results/plant_surrogates.json]

(The tanker's table is benchmarks/bench_surrogates.py.) Per plant: the identifier trained on the
plant's ``random`` recipe with the main job's number of samples (KVLCC2 30,000 at 0.15 s, the
Froude-scaled ship recipe; USV and AUV 20,000 at 0.1 s), its pythonfmu and native FMUs built,
and the surrogate FMU flown against the plant FMU through fmpy on the plant's main-job campaign
(never in training: KVLCC2's turning circles and zig-zags, validation/thrust_scenarios.py for
the craft): closed-loop manoeuvre indices (tactical diameter, overshoots, depth change) and the
worst replay max|e|/max|y| per channel; and the step cost of plant, pythonfmu and native
surrogate FMUs in the fmpy loop of tests/host_drivers.py (20,000 steps of 0.1 s, median of 3).
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.pipelines.main_job import default_surrogates, job_campaign
from vesselfmu.plants import get_plant
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation.comparison import channels_of, compare

from benchmarks.bench_plants import step_microseconds
from benchmarks.results_file import record_output, write_results

PLANTS = ("kvlcc2", "usv", "auv")
INDICES = ("tactical_diameter_per_length", "steady_turning_diameter_per_length",
           "first_overshoot", "second_overshoot", "depth_change")


def measure(plant, identifier: str, samples: int, folder: Path, steps: int) -> dict:
    """Train ``identifier`` on ``plant`` (a Plant), fly the main job's campaign against the
    plant FMU and time a step of each FMU."""
    started = time.perf_counter()
    data = make_dataset("random", plant=plant, samples=samples)
    trained = train_surrogate(identifier, data, plant=plant)
    training_seconds = time.perf_counter() - started
    model = folder / f"{plant.name}.onnx"
    save(trained, model)
    fmus = {"plant": build_plant_fmu(plant, folder / f"{plant.name}.fmu"),
            "pythonfmu surrogate": build_surrogate_fmu(model, folder / f"{plant.name}_py.fmu"),
            "native surrogate": build_surrogate_fmu(model, folder / f"{plant.name}_c.fmu",
                                                    native=True)}
    comparisons = compare(fmus["plant"], fmus["pythonfmu surrogate"], job_campaign(plant),
                          plant.default_parameters.length, channels=channels_of(plant),
                          progress=lambda text: None)
    runs = [{"scenario": f"{c['scenario']} {c['depth_label']}", "failures": c["failures"],
             "fraction_in_envelope": c["fraction_in_envelope"],
             "indices": {k: v for k, v in c["index_errors"].items() if k in INDICES},
             "replay_max_relative_error": {k: v["max_relative_error"]
                                           for k, v in c["series_errors"].items()}}
            for c in comparisons]
    return {"plant": plant.name, "identifier": identifier, "samples": samples,
            "recipe": data.recipe["name"], "training_s": training_seconds,
            "summary": trained.surrogate.summary, "test_metrics":
            trained.metrics["test"], "runs": runs,
            "us_per_step": {kind: sorted(step_microseconds(path, steps))[1]
                            for kind, path in fmus.items()}}


def _percent(value) -> str:
    return "n/a" if value is None else f"{value:+.2f}"


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--identifier", default="mlp-lbfgs")
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--plants", nargs="+", choices=PLANTS, default=list(PLANTS))
    parser.add_argument("--output", default="benchmarks/results/plant_surrogates.json")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        for name in args.plants:
            plant = get_plant(name)
            samples = default_surrogates(plant)[0][2]["samples"]
            print(f"  {name}: training {args.identifier} on {samples} samples ...", flush=True)
            rows.append(measure(plant, args.identifier, samples, Path(scratch), args.steps))
    print("\n| plant | training [s] | plant / pythonfmu / native [us/step] |\n|---|---|---|")
    for row in rows:
        cost = row["us_per_step"]
        print(f"| {row['plant']} | {row['training_s']:.1f} | {cost['plant']:.1f} / "
              f"{cost['pythonfmu surrogate']:.1f} / {cost['native surrogate']:.1f} |")
    print("\n| plant | scenario | index | plant | surrogate | error [%] | in envelope |\n"
          "|---|---|---|---|---|---|---|")
    for row in rows:
        for run in row["runs"]:
            for name, index in run["indices"].items():
                print(f"| {row['plant']} | {run['scenario']} | {name} | {index['plant']:.3f} | "
                      f"{index['surrogate']:.3f} | {_percent(index['relative_error_percent'])} | "
                      f"{100 * run['fraction_in_envelope']:.0f} % |")
    print("\nworst replay max|e|/max|y| [%] per channel over the campaign:")
    for row in rows:
        worst = {}
        for run in row["runs"]:
            for channel, value in run["replay_max_relative_error"].items():
                worst[channel] = max(worst.get(channel, 0.0), value)
        print(f"  {row['plant']}: " + ", ".join(f"{k} {v:.2f}" for k, v in worst.items()))
    write_results({"machine": platform.platform(), "python": platform.python_version(),
                   "rows": rows}, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
