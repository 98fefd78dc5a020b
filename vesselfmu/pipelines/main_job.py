"""The main job: build a plant's FMU, fly the standard campaign on it through fmpy, train the
default surrogates, build their FMUs and co-simulate each against the plant FMU.

Output folder (written atomically, see :mod:`vesselfmu.plants.atomic`): the FMUs and ONNX files,
report.md, report.json and PNGs, each report file written once at the end. ``quick`` runs the same
pipeline on a reduced but real configuration (two manoeuvres, deep water and the shallowest standard
depth, a fifth of the training samples, a smaller PMM matrix): for smoke tests and first looks.

The campaign's flights and the surrogates' comparisons run on the campaign engine
(:func:`validation.engine.run_table`, a local Dask cluster of one worker per core), each task
pickling its whole result (series and all, for the plots) into a scratch folder removed at the
end; progress shows the engine's bar, then a line per run.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from vesselfmu import plants, version
from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.pipelines.reference_job import with_references
from vesselfmu.plants import SHIP, TWIN_THRUSTER, VECTORED_THRUST, Plant
from vesselfmu.plants.atomic import OutputKind, atomic_directory
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation import campaign, comparison, engine, sensitivity
from vesselfmu.validation.campaign_matrix import (compare_to_file, file_sha256, fly_to_file,
                                                  load_pickled)
from vesselfmu.validation.pmm import seed001_matrix
from vesselfmu.validation.report import common, pmm, ships, surrogate, vehicles
from vesselfmu.validation.uncertainty import spread_error_correlation

from .captive_job import run_captive_job
from .defaults import DEFAULT_PLANT, RUN_DEFAULT_OUTPUT as DEFAULT_OUTPUT
from .validate_job import surrogate_section


@dataclass(frozen=True)
class JobSurrogate:
    """A surrogate the main job trains: ``identifier`` on ``recipe`` with the recipe's
    ``settings`` and the identifier's ``hyper`` parameters; ``role`` REPRODUCTION (a seed
    paper's method on its own recipe, reported beside its one-step-ahead figures) or ACCURATE
    (the most accurate identifier by measurement, ``why`` saying which measurement)."""

    identifier: str
    recipe: str
    settings: dict = field(default_factory=dict)
    hyper: dict = field(default_factory=dict)
    role: str = "accurate"
    why: str = ""


REPRODUCTION, ACCURATE = "reproduction", "accurate"
CHOICE = ("the fastest training, among mlp-lbfgs, abkowitz and hybrid trained on the same 30,000 "
          "samples, of those that meet the accuracy bounds (every replay error below 1 %, closed "
          "loop turning indices within 0.5 % and overshoots within 0.3 deg) on this campaign and "
          "on off-design runs at other speeds, rudder angles and depths (python -m "
          "benchmarks.bench_choice, benchmarks/RESULTS.md)")
# Per plant, what the main job trains. Seed 000's recipe and seed 001's PMM matrix are the
# tanker's; the ship recipe "random" is Froude-scaled to KVLCC2; the USV and the AUV have their
# own random recipes (at 0.1 s), and no structured identifier (abkowitz is a ship's).
DEFAULT_SURROGATES = {
    "tanker": (JobSurrogate("mdrbfn", "seed000", role=REPRODUCTION,
                            why="seed 000's growing and pruning RBF network on its sine rudder "
                                "recipe; its figures are one-step-ahead predictions"),
               JobSurrogate("abkowitz", "random", {"samples": 30000}, why=CHOICE)),
    "kvlcc2": (JobSurrogate("abkowitz", "random", {"samples": 30000}, why=CHOICE),),
    "usv": (JobSurrogate("mlp-lbfgs", "random", {"samples": 20000},
                         why="the accurate network identifier (abkowitz and hybrid are for "
                             "ships)"),),
    "auv": (JobSurrogate("mlp-lbfgs", "random", {"samples": 20000},
                         why="the accurate network identifier (abkowitz and hybrid are for "
                             "ships)"),),
}
PMM_PLANTS = ("tanker",)
# The campaign report of each kind of vehicle.
CAMPAIGN_REPORTS = {SHIP: ships.campaign_report, TWIN_THRUSTER: vehicles.campaign_report,
                    VECTORED_THRUST: vehicles.campaign_report}
# The quick job: these manoeuvres and depths (those the plant accepts), a fifth of the samples
# of the random recipes, seed 001's matrix at two speeds in the shallower water.
QUICK_MANOEUVRES = campaign.QUICK_MANOEUVRES
QUICK_DEPTH_RATIOS = campaign.QUICK_DEPTH_RATIOS
QUICK_SAMPLE_FRACTION = 0.2
QUICK_PMM_MATRIX = {"speeds_kn": (11.0, 16.0), "depth_ratios": (1.2,)}

RUN_OUTPUT = OutputKind("main-job output folder", folder="run")


def default_surrogates(plant: Plant, quick: bool = False) -> tuple:
    """The surrogates the main job trains for a plant (:data:`DEFAULT_SURROGATES`); ``quick``
    takes a fifth of the samples of each recipe that sets them."""
    surrogates = DEFAULT_SURROGATES.get(plant.name, ())
    if not quick:
        return surrogates
    return tuple(dataclasses.replace(job, settings={
        k: int(v * QUICK_SAMPLE_FRACTION) if k == "samples" else v
        for k, v in job.settings.items()}) for job in surrogates)


def job_campaign(plant: Plant, manoeuvres=None, depth_ratios=None, quick: bool = False) -> list:
    """(depth ratio, scenario) pairs the main job flies on ``plant`` (see
    :func:`campaign.plant_campaign`); ``quick`` defaults to the quick manoeuvres and depths."""
    params = plant.default_parameters
    if quick and not campaign.steered_by_thrust(plant):
        manoeuvres = manoeuvres or QUICK_MANOEUVRES
        depth_ratios = depth_ratios or campaign.accepted_depth_ratios(params,
                                                                      QUICK_DEPTH_RATIOS)
    return campaign.plant_campaign(plant, params, manoeuvres, depth_ratios)


def run_main_job(plant: Plant | str = DEFAULT_PLANT, output: str | Path = DEFAULT_OUTPUT,
                 step: float = 0.1, manoeuvres=None, depth_ratios=None, surrogates=None,
                 pmm_job: bool = True, progress=None, quick: bool = False,
                 force: bool = False) -> dict:
    """Build, fly and report; returns the report header (with the wall time in seconds).

    ``manoeuvres`` are names such as "turn35" or "zigzag10_10" (each flown to both sides;
    default :data:`campaign.STANDARD_MANOEUVRES`); ``depth_ratios`` are h/T values, None meaning
    deep water (default: the standard ratios the plant accepts); a craft steered by thrust
    (usv, auv) flies its own campaign, which takes neither. ``surrogates`` default to
    :func:`default_surrogates` of the plant; ``pmm_job``: the captive job too, for the plants of
    :data:`PMM_PLANTS`. ``quick``: the reduced job (module docstring). ``force``: write into an
    existing folder that is not a previous main-job output (its other entries are kept).
    """
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    plant = plants.as_plant(plant)
    pairs = job_campaign(plant, manoeuvres, depth_ratios, quick)
    if surrogates is None:
        surrogates = default_surrogates(plant, quick)
    started = time.perf_counter()
    output = Path(output)
    with (atomic_directory(output, RUN_OUTPUT, force) as folder,
          tempfile.TemporaryDirectory(prefix="vesselfmu-engine-") as scratch):
        fmu_name = f"{plant.name}.fmu"
        progress(f"building {fmu_name}")
        fmu_path = with_references(build_plant_fmu(plant, folder / fmu_name), progress=progress)
        progress(f"flying {len(pairs)} scenarios on {fmu_name} through fmpy")
        results = fly_on_engine(fmu_path, pairs, plant.default_parameters.length, step,
                                progress, Path(scratch))
        header = {"title": plant.title, "plant": plant.name, "fmu": fmu_name,
                  "vesselfmu_version": version(), "communication_step_s": step, "quick": quick}
        document, markdown = CAMPAIGN_REPORTS[plant.kind](plant, results, folder, header)
        sections, documents = train_and_compare(plant, folder, fmu_path, pairs, surrogates,
                                                step, progress, Path(scratch))
        if documents:
            document["surrogates"] = documents
        if pmm_job and plant.name in PMM_PLANTS:
            matrix = seed001_matrix(**QUICK_PMM_MATRIX) if quick else seed001_matrix()
            captive = run_captive_job(folder, plant, runs=matrix, progress=progress)
            plot = pmm.plot(captive, folder / "pmm_forces.png")
            sections.append(pmm.markdown(captive) + f"\n![{plot}]({plot})\n")
            document["pmm"] = pmm.document(captive)
        (folder / "report.md").write_text(markdown + ("\n" + "\n".join(sections)
                                                      if sections else ""))
        (folder / "report.json").write_text(common.json_text(document))
        wall_time = time.perf_counter() - started
    progress(f"report written to {output}/report.md in {wall_time:.1f} s")
    return {**{k: v for k, v in document.items() if k not in ("runs", "surrogates", "pmm")},
            "wall_time_s": wall_time}


def _depth_label(ratio) -> str:
    return "deep" if ratio is None else f"h/T={ratio:g}"


def fly_on_engine(fmu_path, pairs, length: float, step: float, progress,
                  scratch: Path) -> list:
    """:func:`campaign.fly` on the engine: the measured Results of (depth ratio, scenario)
    ``pairs`` flown on the FMU, in order, then one progress line per run."""
    sha256 = file_sha256(fmu_path)
    tasks = {f"{index:04d} {scenario.name} {_depth_label(ratio)}": {
        "fmu": str(fmu_path), "sha256": sha256, "step": step, "ratio": ratio,
        "scenario": scenario, "length": length,
        "file": str(scratch / f"flight_{index:04d}.pickle")}
        for index, (ratio, scenario) in enumerate(pairs, start=1)}
    table = engine.run_table(fly_to_file, tasks, scratch / "flights.parquet", label="flying")
    results = [load_pickled(task["file"]) for task in tasks.values()]
    for index, (result, row) in enumerate(zip(results, table.to_pylist()), start=1):
        progress(f"[{index}/{len(pairs)}] {result.scenario.name:<26} {result.depth_label:<8} "
                 f"{row['steps']:6d} steps of {step:g} s in {row['seconds']:5.1f} s")
    return results


def compare_on_engine(plant_fmu, surrogate_fmu, pairs, length: float, step: float, channels,
                      progress, scratch: Path) -> list[dict]:
    """:func:`comparison.compare` on the engine: the comparisons of ``pairs``, in order, then
    one progress line per run."""
    plant_sha256, surrogate_sha256 = file_sha256(plant_fmu), file_sha256(surrogate_fmu)
    name = Path(surrogate_fmu).stem
    tasks = {f"{index:04d} {scenario.name} {_depth_label(ratio)}": {
        "plant_fmu": str(plant_fmu), "plant_sha256": plant_sha256,
        "surrogate_fmu": str(surrogate_fmu), "surrogate_sha256": surrogate_sha256,
        "step": step, "ratio": ratio, "scenario": scenario, "length": length,
        "channels": list(channels), "file": str(scratch / f"{name}_{index:04d}.pickle")}
        for index, (ratio, scenario) in enumerate(pairs, start=1)}
    table = engine.run_table(compare_to_file, tasks, scratch / f"{name}.parquet",
                             label="co-simulating")
    comparisons = [load_pickled(task["file"]) for task in tasks.values()]
    for index, (c, row) in enumerate(zip(comparisons, table.to_pylist()), start=1):
        progress(f"[{index}/{len(pairs)}] {c['scenario']:<26} {c['depth_label']:<8} compared in "
                 f"{row['seconds']:5.1f} s")
    return comparisons


def train_and_compare(plant: Plant, folder: Path, fmu_path, pairs, surrogates, step: float,
                      progress, scratch: Path) -> tuple[list, dict]:
    """Train each surrogate, write its ONNX file and FMU into ``folder``, co-simulate it against
    the plant FMU on ``pairs`` (on the engine, its whole results in ``scratch``): (report
    sections, JSON documents by surrogate name)."""
    sections, documents = [], {}
    channels = comparison.channels_of(plant)
    sensitivities = None  # the plant's own, the same for every surrogate
    for job in surrogates:
        identifier, recipe = job.identifier, job.recipe
        name = f"{plant.name}_{identifier.replace('-', '_')}"
        progress(f"training {identifier} on recipe {recipe}")
        trained = train_surrogate(identifier, make_dataset(recipe, plant=plant, **job.settings),
                                  plant=plant, hyper_parameters=job.hyper)
        save(trained, folder / f"{name}.onnx")
        surrogate_fmu = with_references(build_surrogate_fmu(trained.onnx, folder / f"{name}.fmu"),
                                        trained.onnx, progress, plant_fmu=fmu_path)
        progress(f"co-simulating {name}.fmu against {Path(fmu_path).name}")
        if job.role == REPRODUCTION:
            title = (f"Reproduction of a seed paper: `{name}` ({identifier} on the {recipe} "
                     "recipe)")
            intro = (f"{job.why[0].upper()}{job.why[1:]}. Kept in the job as the paper's method, "
                     "not as a surrogate to fly: its free run is below, and beside it the "
                     "one-step-ahead prediction the paper's figures measure.")
            one_step = (trained.surrogate, trained.dataset.sample_time)
        else:
            title = None
            intro = f"Chosen for this job: `{identifier}`, by {job.why}."
            one_step = None
        length = plant.default_parameters.length
        comparisons = compare_on_engine(fmu_path, surrogate_fmu, pairs, length, step, channels,
                                        progress, scratch)
        if sensitivities is None:
            sensitivities = sensitivity.coefficient_sensitivities(
                plant, plant.default_parameters, comparisons)
        section = surrogate_section(name, comparisons, folder, length, channels, title, intro,
                                    one_step, (plant, sensitivities))
        sections.append(section)
        documents[name] = {"identifier": identifier, "recipe": trained.dataset.recipe["name"],
                           "role": job.role, "why": job.why,
                           "training_seconds": trained.seconds,
                           "summary": trained.surrogate.summary,
                           "comparisons": surrogate.document(comparisons),
                           "spread_error_correlation": spread_error_correlation(comparisons)}
    return sections, documents
