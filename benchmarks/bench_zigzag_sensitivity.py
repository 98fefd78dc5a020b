"""How sensitive the free-run zig-zag errors are to the tanker's own coefficients.

    python -m benchmarks.bench_zigzag_sensitivity [--output FILE]

The yardstick for the surrogates' free-run table (max|e|/max|y| per channel): the tanker's 10/10 and
20/20 zig-zags from 16 kn, both sides, in deep water and at h/T = 2.0 and 1.2, flown on the plant
FMU, are replayed (same command history, same start, free run) on the Python plant with one
hydrodynamic coefficient (or group) changed by 0.1 % and by 1 %. The errors this gives are what a
surrogate that had learned the plant exactly except for that coefficient would score. Printed: per
coefficient and change, the worst max|e|/max|y| [%] of y and psi per manoeuvre and depth (both
sides); written to FILE (default benchmarks/results/zigzag_sensitivity.json).

Coefficients (:class:`vesselfmu.plants.tanker.TankerParameters`): N_uv and d33 = N_ur - x_G
(the yaw moment's linear sway and yaw-rate terms, which set the tanker's course instability),
N_uv with N_uvz (the whole linear yaw-sway term N_uv + N_uvz z, the yardstick of
vesselfmu.validation.sensitivity), Y_uv (linear sway force) and N_ccd (rudder yaw moment).
"""

from __future__ import annotations

import argparse
import platform
import tempfile
from pathlib import Path

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import get_plant
from vesselfmu.validation.accuracy import reference_runs
from vesselfmu.validation.sensitivity import changed_parameters, replay_errors

from benchmarks.results_file import record_output, write_results

# Each changed alone, and N_uv with its shallow-water part N_uvz (the tanker's
# yaw_sway_coefficients: the whole linear yaw-sway coefficient N_uv + N_uvz z at every depth).
COEFFICIENTS = (("Nuv",), ("Nuv", "Nuvz"), ("d33",), ("Yuv",), ("Nccd",))
CHANGES = (0.001, 0.01)
CHANNELS = ("y", "psi")


def main(argv=None) -> dict:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", default="benchmarks/results/zigzag_sensitivity.json")
    options = parser.parse_args(argv)
    plant = get_plant("tanker")
    params = plant.default_parameters
    with tempfile.TemporaryDirectory(prefix="vesselfmu-sensitivity-") as folder:
        runs = reference_runs(build_plant_fmu("tanker", Path(folder) / "tanker.fmu"), params)
    # (manoeuvre without its side, depth ratio) of each run: both sides share a case
    cased = [((run.scenario.name.rsplit("_", 1)[0], ratio), run) for ratio, run in runs]
    cases = sorted({case for case, _ in cased}, key=lambda case: (case[0], case[1] or 0.0))
    results = {"machine": platform.platform(), "rows": []}
    print(f"{'coefficient':12s} {'change':>7s}  " + "  ".join(
        f"{name[6:]} {'deep' if ratio is None else f'h/T {ratio}':8s} y / psi"
        for name, ratio in cases))
    for coefficient in COEFFICIENTS:
        for change in CHANGES:
            changed = changed_parameters(params, coefficient, change)
            worst = {}
            for case, run in cased:
                errors = replay_errors(plant, changed, run, CHANNELS)
                worst[case] = {c: max(worst.get(case, {}).get(c, 0.0), errors[c])
                               for c in CHANNELS}
            label = " + ".join(coefficient)
            results["rows"].append({"coefficient": label, "change": change, "worst": [
                {"manoeuvre": name, "depth_ratio": ratio, **worst[(name, ratio)]}
                for name, ratio in cases]})
            print(f"{label:12s} {100 * change:6.1f}%  " + "  ".join(
                f"{worst[case]['y']:7.2f} / {worst[case]['psi']:5.2f}" for case in cases))
    write_results(results, options.output)
    return results


if __name__ == "__main__":
    main()
