"""Every plant: the step cost of its FMU under fmpy and the wall time of its campaign.

    python -m benchmarks.bench_plants [--steps 20000] [--output benchmarks/results/plants.json]

Per plant (tanker, kvlcc2, usv, auv): its plant FMU (pythonfmu) stepped ``--steps`` times by
0.1 s in a low-level fmpy loop (doStep and getReal of every output, inputs at their start
values), median of 3, microseconds per step; and the wall time of `vesselfmu run --plant NAME`
without surrogates and PMM (build the FMU, fly the plant's campaign, write the report), with the
number of scenarios flown and the seconds simulated.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from fmpy import read_model_description

from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.pipelines.main_job import run_main_job
from vesselfmu.plants import PLANTS

from benchmarks.results_file import record_output, write_results
from tests.host_drivers import run_fmpy

STEP = 0.1


def step_microseconds(fmu_path: Path, steps: int, repeats: int = 3) -> list:
    """The fmpy loop of tests/host_drivers.py (doStep, getReal of every output), per step."""
    outputs = [v.name for v in read_model_description(str(fmu_path)).modelVariables
               if v.causality == "output"]
    return [run_fmpy(fmu_path, {}, [(STEP, {})] * steps, outputs)[1] / steps * 1e6
            for _ in range(repeats)]


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--output", default="benchmarks/results/plants.json")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        folder = Path(scratch)
        for name in sorted(PLANTS):
            fmu = build_plant_fmu(name, folder / f"{name}.fmu")
            timings = step_microseconds(fmu, args.steps)
            started = time.perf_counter()
            run_main_job(name, folder / f"{name}-job", surrogates=(), pmm_job=False,
                         progress=lambda text: None)
            campaign_seconds = time.perf_counter() - started
            runs = json.loads((folder / f"{name}-job" / "report.json").read_text())["runs"]
            rows.append({"plant": name, "us_per_step": statistics.median(timings),
                         "step_runs_us": timings, "campaign_wall_s": campaign_seconds,
                         "scenarios": len(runs),
                         "simulated_s": sum(run["duration_s"] for run in runs)})
            print(f"  {name}: {rows[-1]['us_per_step']:.1f} us/step, campaign "
                  f"{campaign_seconds:.1f} s", flush=True)
    print("\n| plant | fmpy loop [us/step] | campaign scenarios | simulated [s] | "
          "campaign wall [s] |\n|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['plant']} | {row['us_per_step']:.1f} | {row['scenarios']} | "
              f"{row['simulated_s']:.0f} | {row['campaign_wall_s']:.1f} |")
    write_results({"machine": platform.platform(), "python": platform.python_version(),
                   "steps": args.steps, "step_s": STEP, "rows": rows}, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
