"""The main job: build a plant's FMU and fly the standard campaign on it through fmpy.

Output folder (written atomically): the FMU, report.md, report.json and PNG plots.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import plants
from plants.atomic import atomic_directory
from fmu_build.builder import build_plant_fmu, package_version

from . import campaign, report

DEFAULT_PLANT = "tanker"
DEFAULT_OUTPUT = "vesselfmu-out"


def run_main_job(plant_name: str = DEFAULT_PLANT, output: str | Path = DEFAULT_OUTPUT,
                 step: float = 0.1, manoeuvres=campaign.STANDARD_MANOEUVRES,
                 depth_ratios=campaign.STANDARD_DEPTH_RATIOS, progress=None) -> dict:
    """Build, fly and report; returns the report header (with the wall time in seconds).

    ``manoeuvres`` are names such as "turn35" or "zigzag10_10" (each flown to both sides);
    ``depth_ratios`` are h/T values, None meaning deep water.
    """
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    plant = plants.get_plant(plant_name)
    params = plant.default_parameters
    pairs = campaign.standard_scenarios(params, depth_ratios=depth_ratios, manoeuvres=manoeuvres)
    started = time.perf_counter()
    output = Path(output)
    with atomic_directory(output) as folder:
        fmu_name = f"{plant.name}.fmu"
        progress(f"building {fmu_name}")
        fmu_path = build_plant_fmu(plant.name, folder / fmu_name)
        progress(f"flying {len(pairs)} scenarios on {fmu_name} through fmpy")
        results = campaign.fly(fmu_path, pairs, params.length, step=step, progress=progress)
        header = {"title": plant.title, "plant": plant.name, "fmu": fmu_name,
                  "vesselfmu_version": package_version(), "length_m": params.length,
                  "draft_m": params.draft, "shaft_speed_rpm": pairs[0][1].approach.shaft_speed,
                  "communication_step_s": step}
        header = report.write_report(results, folder, header)
        header["wall_time_s"] = time.perf_counter() - started
    progress(f"report written to {output}/report.md in {header['wall_time_s']:.1f} s")
    return header
