"""The main job: build a plant's FMU, fly the standard campaign on it through fmpy, train the
default surrogates, build their FMUs and co-simulate each against the plant FMU.

Output folder (written atomically, see :mod:`plants.atomic`): the FMUs and ONNX files,
report.md, report.json and PNGs. ``quick`` runs the same pipeline on a reduced but real
configuration (two manoeuvres, deep water and the shallowest standard depth, a fifth of the
training samples, a smaller PMM matrix): for smoke tests and first looks.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import plants
from fmu_build.builder import build_plant_fmu, build_surrogate_fmu, package_version
from plants.atomic import OutputKind, atomic_directory
from surrogates.datasets import make_dataset
from surrogates.training import save, train_surrogate

from . import campaign, comparison, report, vehicle_report
from .pmm import run_pmm, seed001_matrix
from .validate_job import validate_surrogate

# Per plant: (identifier, recipe, recipe settings, hyper-parameters) the main job trains.
# Seed 000's recipe and seed 001's PMM matrix are the tanker's; the ship recipe "random" is
# Froude-scaled to KVLCC2; the USV and the AUV have their own random recipes (at 0.1 s).
DEFAULT_SURROGATES = {
    "tanker": (("mdrbfn", "seed000", {}, {}), ("mlp-lbfgs", "random", {"samples": 30000}, {})),
    "kvlcc2": (("mlp-lbfgs", "random", {"samples": 30000}, {}),),
    "usv": (("mlp-lbfgs", "random", {"samples": 20000}, {}),),
    "auv": (("mlp-lbfgs", "random", {"samples": 20000}, {}),),
}
PMM_PLANTS = ("tanker",)
# The quick job: these manoeuvres and depths (those the plant accepts), a fifth of the samples
# of the random recipes, seed 001's matrix at two speeds in the shallower water.
QUICK_MANOEUVRES = ("turn35", "zigzag10_10")
QUICK_DEPTH_RATIOS = (None, 1.2)
QUICK_SAMPLE_FRACTION = 0.2
QUICK_PMM_MATRIX = {"speeds_kn": (11.0, 16.0), "depth_ratios": (1.2,)}

DEFAULT_PLANT = "tanker"
DEFAULT_OUTPUT = "vesselfmu-out"
RUN_OUTPUT = OutputKind("main-job output folder", folder="run")


def default_surrogates(plant_name: str, quick: bool = False) -> tuple:
    """The surrogates the main job trains for a plant (:data:`DEFAULT_SURROGATES`); ``quick``
    takes a fifth of the samples of each recipe that sets them."""
    surrogates = DEFAULT_SURROGATES.get(plant_name, ())
    if not quick:
        return surrogates
    return tuple((identifier, recipe,
                  {k: int(v * QUICK_SAMPLE_FRACTION) if k == "samples" else v
                   for k, v in settings.items()}, hyper)
                 for identifier, recipe, settings, hyper in surrogates)


def job_campaign(plant, manoeuvres=None, depth_ratios=None, quick: bool = False) -> list:
    """(depth ratio, scenario) pairs the main job flies on ``plant`` (see
    :func:`campaign.plant_campaign`); ``quick`` defaults to the quick manoeuvres and depths."""
    params = plant.default_parameters
    if quick and not campaign.steered_by_thrust(plant):
        manoeuvres = manoeuvres or QUICK_MANOEUVRES
        depth_ratios = depth_ratios or campaign.accepted_depth_ratios(params,
                                                                      QUICK_DEPTH_RATIOS)
    return campaign.plant_campaign(plant, params, manoeuvres, depth_ratios)


def run_main_job(plant_name: str = DEFAULT_PLANT, output: str | Path = DEFAULT_OUTPUT,
                 step: float = 0.1, manoeuvres=None, depth_ratios=None, surrogates=None,
                 pmm: bool = True, progress=None, quick: bool = False,
                 force: bool = False) -> dict:
    """Build, fly and report; returns the report header (with the wall time in seconds).

    ``manoeuvres`` are names such as "turn35" or "zigzag10_10" (each flown to both sides;
    default :data:`campaign.STANDARD_MANOEUVRES`); ``depth_ratios`` are h/T values, None meaning
    deep water (default: the standard ratios the plant accepts); ``surrogates`` default to
    :func:`default_surrogates` of the plant. A plant steered by thrust (usv, auv) flies its own
    campaign instead (:func:`run_thrust_campaign`). ``quick``: the reduced job (module
    docstring). ``force``: write into an existing folder that is not a previous main-job
    output (its other entries are kept).
    """
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    plant = plants.get_plant(plant_name)
    params = plant.default_parameters
    pairs = job_campaign(plant, manoeuvres, depth_ratios, quick)
    if surrogates is None:
        surrogates = default_surrogates(plant.name, quick)
    if campaign.steered_by_thrust(plant):
        return run_thrust_campaign(plant, output, step, progress, surrogates, force)
    started = time.perf_counter()
    output = Path(output)
    with atomic_directory(output, RUN_OUTPUT, force) as folder:
        fmu_name, fmu_path, results = _build_and_fly(plant, folder, pairs, step, progress)
        header = {"title": plant.title, "plant": plant.name, "fmu": fmu_name,
                  "vesselfmu_version": package_version(), "length_m": params.length,
                  "draft_m": params.draft, "shaft_speed_rpm": pairs[0][1].approach.shaft_speed,
                  "communication_step_s": step, "quick": quick}
        header = report.write_report(results, folder, header)
        sections, documents = train_and_compare(plant, folder, fmu_path, pairs, surrogates, step,
                                                progress)
        document = json.loads((folder / "report.json").read_text())
        if pmm and plant.name in PMM_PLANTS:
            matrix = seed001_matrix(**QUICK_PMM_MATRIX) if quick else seed001_matrix()
            captive = run_pmm(folder, plant.name, runs=matrix, progress=progress)
            plot = report.plot_pmm(captive, folder / "pmm_forces.png")
            sections.append(report.pmm_markdown(captive) + f"\n![{plot}]({plot})\n")
            document["pmm"] = report.pmm_json(captive)
        if sections:
            append_sections(folder, sections, {**document, "surrogates": documents})
        header["wall_time_s"] = time.perf_counter() - started
    progress(f"report written to {output}/report.md in {header['wall_time_s']:.1f} s")
    return header


def _build_and_fly(plant, folder: Path, pairs, step: float, progress):
    """Build the plant's FMU in ``folder`` and fly ``pairs`` on it: (file name, path, results)."""
    fmu_name = f"{plant.name}.fmu"
    progress(f"building {fmu_name}")
    fmu_path = build_plant_fmu(plant.name, folder / fmu_name)
    progress(f"flying {len(pairs)} scenarios on {fmu_name} through fmpy")
    results = campaign.fly(fmu_path, pairs, plant.default_parameters.length, step=step,
                           progress=progress)
    return fmu_name, fmu_path, results


def train_and_compare(plant, folder: Path, fmu_path, pairs, surrogates, step: float,
                      progress) -> tuple[list, dict]:
    """Train each surrogate, write its ONNX file and FMU into ``folder``, co-simulate it against
    the plant FMU on ``pairs``: (report sections, JSON documents by surrogate name)."""
    sections, documents = [], {}
    for identifier, recipe, settings, hyper in surrogates:
        name = f"{plant.name}_{identifier.replace('-', '_')}"
        progress(f"training {identifier} on recipe {recipe}")
        trained = train_surrogate(identifier, make_dataset(recipe, plant=plant.name, **settings),
                                  plant=plant.name, hyper_parameters=hyper)
        save(trained, folder / f"{name}.onnx")
        surrogate_fmu = build_surrogate_fmu(folder / f"{name}.onnx", folder / f"{name}.fmu")
        progress(f"co-simulating {name}.fmu against {Path(fmu_path).name}")
        comparisons, section = validate_surrogate(fmu_path, surrogate_fmu, name, pairs,
                                                  plant.default_parameters.length, folder, step,
                                                  progress, comparison.channels_of(plant.name))
        sections.append(section)
        documents[name] = {"identifier": identifier, "recipe": trained.dataset.recipe["name"],
                           "training_seconds": trained.seconds,
                           "summary": trained.surrogate.identifier.summary_,
                           "comparisons": report.comparison_json(comparisons)}
    return sections, documents


def append_sections(folder: Path, sections, document: dict) -> None:
    """Append report sections to report.md and write the JSON ``document`` to report.json."""
    with open(folder / "report.md", "a") as handle:
        handle.write("\n" + "\n".join(sections))
    (folder / "report.json").write_text(report.json_text(document))


def run_thrust_campaign(plant, output, step: float, progress, surrogates=None,
                        force: bool = False) -> dict:
    """The main job of a vehicle steered by thrust (USV, AUV): its plant FMU and campaign of
    :func:`validation.thrust_scenarios.thrust_campaign` flown through fmpy, the report, and its
    default surrogates trained and co-simulated against the plant FMU on the same campaign."""
    pairs = campaign.plant_campaign(plant, plant.default_parameters)
    length = plant.default_parameters.length
    if surrogates is None:
        surrogates = default_surrogates(plant.name)
    started = time.perf_counter()
    output = Path(output)
    with atomic_directory(output, RUN_OUTPUT, force) as folder:
        fmu_name, fmu_path, results = _build_and_fly(plant, folder, pairs, step, progress)
        approach = pairs[0][1].approach
        header = {"title": plant.title, "plant": plant.name, "fmu": fmu_name,
                  "vesselfmu_version": package_version(), "length_m": length,
                  "approach": ", ".join(f"{k} = {v:g}" for k, v in
                                        dataclasses.asdict(approach).items()),
                  "communication_step_s": step}
        header = vehicle_report.write_report(results, folder, header)
        sections, documents = train_and_compare(plant, folder, fmu_path, pairs, surrogates, step,
                                                progress)
        if sections:
            document = json.loads((folder / "report.json").read_text())
            append_sections(folder, sections, {**document, "surrogates": documents})
        header["wall_time_s"] = time.perf_counter() - started
    progress(f"report written to {output}/report.md in {header['wall_time_s']:.1f} s")
    return header
