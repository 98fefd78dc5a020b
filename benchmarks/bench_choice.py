"""Which identifier the main job trains: each candidate flown on the main job's campaign.

    python -m benchmarks.bench_choice [--plants tanker kvlcc2]
        [--identifiers mlp-lbfgs abkowitz hybrid] [--output benchmarks/results/choice.json]

Per plant and identifier: trained on the main job's dataset (recipe ``random``, 30,000
samples), built as a native FMU (the same step graph as the pythonfmu one, faster to fly) and
flown against the plant FMU on the main job's campaign (tanker: turn35, zig-zag 10/10 and 20/20,
both sides, deep, h/T 2.0 and 1.2; KVLCC2: the same in deep water) through
validation.comparison. Per channel the worst replay max|e|/max|y| over the runs, and the score:
the mean over u, v, r, x, y, psi of those worst errors (a diverged run scores infinity). The
main job's choice (vesselfmu/pipelines/main_job.py): among the identifiers that meet the
accuracy bounds on both the campaign and the off-design campaign (``BOUNDS``: every channel's
replay error below 1 %, closed loop advance and tactical diameter within 0.5 %, overshoots
within 0.3 deg, no run diverged), the one that trains fastest (below the bounds a bridge
simulator sees no difference; the simpler model is cheaper and steadier to retrain); where none
meets them, the one whose worse score, of the campaign's and the off-design campaign's, is
lowest (a surrogate for the whole envelope, not for the runs it was chosen on), scores within
``TIE`` (10 %) of the lowest being a tie that the shortest training wins.
Also the training time; closed loop (each FMU steered by its own controller) the worst errors of
the advance and tactical diameter [%] and of the first and second overshoots [deg] (issue goals
0.5 % and 0.3 deg); the same replay and closed-loop figures on an off-design campaign the score
does not see (``OFF_DESIGN``: other approach speeds, rudder angles, zig-zag angles and depths
inside the training envelope); and each surrogate's equivalent coefficient error
(vesselfmu.validation.sensitivity: the change of the plant's linear yaw-sway coefficient at the
run's depth, the tanker's N_uv + N_uvz z, KVLCC2's N_v', that gives the surrogate's y error on each
zig-zag). Issue goal: <= 0.1 %.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import tempfile
import time
from pathlib import Path

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.pipelines.main_job import job_campaign
from vesselfmu.plants import get_plant
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import UnfitModelError, save, train_surrogate
from vesselfmu.validation.campaign import standard_scenarios
from vesselfmu.validation.comparison import channels_of, compare
from vesselfmu.validation.sensitivity import (coefficient_sensitivities, equivalent_errors,
                                              run_label)

from benchmarks.results_file import record_output, write_results

SAMPLES = 30000
TIE = 0.10
# The accuracy bounds of the issue that a choice must meet on both campaigns: replay error [%]
# of every channel, closed-loop index errors (turning circle [%], overshoots [deg]).
BOUNDS = {"replay_percent": 1.0, "advance_per_length": 0.5, "tactical_diameter_per_length": 0.5,
          "first_overshoot": 0.3, "second_overshoot": 0.3}
SCORED = ("u", "v", "r", "x", "y", "psi")
# Closed-loop indices: the turning circle's per length, compared in percent; the zig-zag's
# overshoots [deg], compared as the difference in degrees.
RELATIVE_INDICES = ("advance_per_length", "tactical_diameter_per_length")
ABSOLUTE_INDICES = ("first_overshoot", "second_overshoot")
INDICES = RELATIVE_INDICES + ABSOLUTE_INDICES
INDEX_LABELS = {"advance_per_length": "advance [%]",
                "tactical_diameter_per_length": "tactical diameter [%]",
                "first_overshoot": "1st overshoot [deg]", "second_overshoot": "2nd overshoot [deg]"}
# Off-design runs (approach shaft speed as a fraction of the plant's, depth ratios h/T, None =
# deep, manoeuvres; each to both sides), inside the recipe's envelope (tanker 30-80 rpm, h/T down
# to 1.15; KVLCC2 deep only) but named nowhere in the main job's campaign.
OFF_DESIGN = {
    "tanker": [(0.75, (None, 1.5), ("turn25", "zigzag15_15")),
               (0.875, (3.0, 1.3), ("turn15", "zigzag5_5"))],
    "kvlcc2": [(0.75, (None,), ("turn25", "zigzag15_15")),
               (0.875, (None,), ("turn15", "zigzag5_5"))],
}


def off_design_campaign(plant) -> list:
    """(depth ratio, scenario) pairs of ``plant``'s off-design runs (empty if it has none)."""
    params = plant.default_parameters
    approach = plant.input_start("shaft_speed_command")
    return [pair for fraction, ratios, manoeuvres in OFF_DESIGN.get(plant.name, ())
            for pair in standard_scenarios(params, fraction * approach, ratios, manoeuvres)]


def measure(plant, identifier: str, data, plant_fmu, folder: Path, cache: dict) -> dict:
    started = time.perf_counter()
    try:
        trained = train_surrogate(identifier, data, plant=plant)
    except UnfitModelError as error:
        return {"identifier": identifier, "refused": str(error), "score": math.inf}
    training_seconds = time.perf_counter() - started
    model = folder / f"{plant.name}_{identifier}.onnx"
    save(trained, model)
    fmu = build_surrogate_fmu(model, model.with_suffix(".fmu"), native=True)
    channels = channels_of(plant)

    def flown(pairs):
        return compare(plant_fmu, fmu, pairs, plant.default_parameters.length,
                       channels=channels, progress=lambda text: None)

    comparisons = flown(job_campaign(plant))
    if "sensitivity" not in cache:
        cache["sensitivity"] = coefficient_sensitivities(plant, plant.default_parameters,
                                                         comparisons)
    equivalent = equivalent_errors(comparisons, cache["sensitivity"])
    row = {"identifier": identifier, "training_s": training_seconds,
           **summarise(comparisons, channels),
           "equivalent_coefficient_error_percent": equivalent}
    off_design = off_design_campaign(plant)
    if off_design:
        row["off_design"] = summarise(flown(off_design), channels)
    return row


def summarise(comparisons, channels) -> dict:
    """Worst replay errors per channel, the score, the worst closed-loop index errors (percent
    for :data:`RELATIVE_INDICES`, degrees for :data:`ABSOLUTE_INDICES`; a run whose closed loop
    failed counts as infinite) and the per-run figures of ``comparisons``."""
    worst = {c: 0.0 for c in channels}
    for c in comparisons:
        for channel, errors in c["series_errors"].items():
            worst[channel] = max(worst[channel], errors["max_relative_error"])

    def index_error(c, name):
        if c["failures"]["closed_loop"]:
            return math.inf
        entry = c["index_errors"].get(name)
        if entry is None:
            return None
        value = (entry["relative_error_percent"] if name in RELATIVE_INDICES
                 else entry["error"])
        return None if value is None else abs(value)

    indices = {i: max((e for c in comparisons if (e := index_error(c, i)) is not None),
                      default=None) for i in INDICES}
    return {"worst_replay_percent": worst,
            "score": sum(worst[c] for c in SCORED) / len(SCORED),
            "worst_index_error": indices,
            "diverged": [run_label(c) for c in comparisons
                         if c["failures"]["replay"]],
            "runs": [{"scenario": run_label(c),
                      "approach_speed_m_s": c["plant"].run.approach_speed,
                      "fraction_in_envelope": c["fraction_in_envelope"],
                      "replay_max_relative_error": {k: v["max_relative_error"]
                                                    for k, v in c["series_errors"].items()},
                      "closed_loop_index_error": {i: index_error(c, i) for i in INDICES}}
                     for c in comparisons]}


def print_table(entries, key=None) -> None:
    """The replay and closed-loop table of ``entries`` (of their ``key`` part if given)."""
    print("| identifier | training [s] | " + " | ".join(SCORED) + " | score | "
          + " | ".join(INDEX_LABELS[i] for i in INDICES) + " |\n|---|---|"
          + "---|" * (len(SCORED) + 1 + len(INDICES)))
    for row in entries:
        if "refused" in row:
            print(f"| {row['identifier']} | refused: {row['refused']} |")
            continue
        part = row[key] if key else row
        worst, indices = part["worst_replay_percent"], part["worst_index_error"]
        cells = [f"{worst[c]:.2f}" for c in SCORED]
        print(f"| {row['identifier']} | {row['training_s']:.0f} | " + " | ".join(cells)
              + f" | {part['score']:.2f} | "
              + " | ".join("n/a" if indices[i] is None else f"{indices[i]:.2f}"
                           for i in INDICES) + " |"
              + (f" diverged: {', '.join(part['diverged'])}" if part["diverged"] else ""))


def envelope_score(row) -> float:
    """The worse of an entry's campaign and off-design scores (infinite if refused)."""
    return max(row["score"], row.get("off_design", {}).get("score", 0.0))


def meets_bounds(row) -> bool:
    """Whether an entry meets :data:`BOUNDS` on the campaign and on the off-design campaign."""
    if "refused" in row or "off_design" not in row:
        return False
    return all(not part["diverged"]
               and all(v < BOUNDS["replay_percent"] for v in part["worst_replay_percent"].values())
               and all(part["worst_index_error"][k] <= BOUNDS[k] for k in INDICES)
               for part in (row, row["off_design"]))


def choice(entries) -> dict:
    """The fastest-training entry that :func:`meets_bounds`; where none does, the entry with
    the lowest :func:`envelope_score`, or among those within :data:`TIE` of it the one that
    trained fastest."""
    def training(row):
        return row.get("training_s", math.inf)
    meeting = [row for row in entries if meets_bounds(row)]
    if meeting:
        return min(meeting, key=training)
    lowest = min(envelope_score(row) for row in entries)
    return min((row for row in entries if envelope_score(row) <= lowest * (1.0 + TIE)),
               key=training)


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="+", default=["tanker", "kvlcc2"])
    parser.add_argument("--identifiers", nargs="+", default=["mlp-lbfgs", "abkowitz", "hybrid"])
    parser.add_argument("--output", default="benchmarks/results/choice.json")
    args = parser.parse_args(argv)
    rows = {}
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        for name in args.plants:
            plant = get_plant(name)
            data = make_dataset("random", plant=plant, samples=SAMPLES)
            plant_fmu = build_plant_fmu(plant, Path(scratch) / f"{name}.fmu")
            rows[name], cache = [], {}
            for identifier in args.identifiers:
                print(f"  {name}: {identifier} on {SAMPLES} samples ...", flush=True)
                rows[name].append(measure(plant, identifier, data, plant_fmu, Path(scratch),
                                          cache))
    for name, entries in rows.items():
        print(f"\n{name}: worst replay max|e|/max|y| [%] over the campaign; score = mean over "
              f"{', '.join(SCORED)}\n")
        print_table(entries)
        if any("off_design" in row for row in entries):
            runs = next(row["off_design"]["runs"] for row in entries if "off_design" in row)
            groups = "; ".join(
                f"{', '.join(manoeuvres)} at {fraction:g} of the approach shaft speed, "
                + ", ".join("deep" if r is None else f"h/T {r:g}" for r in ratios)
                for fraction, ratios, manoeuvres in OFF_DESIGN[name])
            print(f"\n{name}, off-design ({len(runs)} runs, both sides: {groups}): the same "
                  "figures\n")
            print_table([row for row in entries if "off_design" in row or "refused" in row],
                        "off_design")
        equivalents = [row for row in entries if row.get("equivalent_coefficient_error_percent")]
        if equivalents:
            labels = list(equivalents[0]["equivalent_coefficient_error_percent"])
            coefficient = " + ".join(get_plant(name).yaw_sway_coefficients)
            print(f"\n{name}: equivalent {coefficient} error [%] per zig-zag (the change of the "
                  f"plant's {coefficient}, its linear yaw-sway coefficient at the run's depth, "
                  "giving the surrogate's y error; goal <= 0.1)\n")
            print("| identifier | " + " | ".join(labels) + " |\n|---|" + "---|" * len(labels))
            for row in equivalents:
                values = row["equivalent_coefficient_error_percent"]
                print(f"| {row['identifier']} | " + " | ".join(
                    f"{values[k]:.3f}" if math.isfinite(values.get(k, math.inf)) else "diverged"
                    for k in labels) + " |")
        best = choice(entries)
        if meets_bounds(best):
            print(f"\nchoice for {name}: {best['identifier']} (the fastest training of those "
                  f"meeting the bounds on both campaigns: {best['training_s']:.0f} s; worse "
                  f"score {envelope_score(best):.2f})")
        else:
            print(f"\nchoice for {name}: {best['identifier']} (none meets the bounds; the "
                  f"lowest of each identifier's worse score, campaign or off-design: "
                  f"{envelope_score(best):.2f}; within {TIE:.0%} of it is a tie, and the "
                  "shortest training wins a tie)")
    write_results({"machine": platform.platform(), "python": platform.python_version(),
                   "samples": SAMPLES, "rows": rows}, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
