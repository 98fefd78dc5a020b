"""The main job: build a plant's FMU, fly the standard campaign on it through fmpy, train the
default surrogates, build their FMUs and co-simulate each against the plant FMU.

Output folder (written atomically): the FMUs and ONNX files, report.md, report.json and PNGs.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
import zipfile
from pathlib import Path
from types import SimpleNamespace

import plants
from fmu_build.builder import build_plant_fmu, build_surrogate_fmu, package_version
from plants import ConfigurationError
from plants.atomic import atomic_directory
from surrogates.datasets import make_dataset
from surrogates.training import save, train_surrogate

from . import campaign, comparison, report, thresholds, vehicle_report
from .cosim import SURFACE_VESSEL_INPUTS
from .pmm import run_pmm
from .thrust_scenarios import thrust_campaign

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

DEFAULT_PLANT = "tanker"
DEFAULT_OUTPUT = "vesselfmu-out"


def validate_surrogate(plant_fmu, surrogate_fmu, name: str, pairs, length: float, folder: Path,
                       step: float = 0.1, progress=None,
                       channels=comparison.CHANNELS) -> tuple[list, str]:
    """Compare one surrogate FMU with the plant FMU; write its plots into ``folder``.

    Returns (comparisons, Markdown section linking the plots).
    """
    comparisons = comparison.compare(plant_fmu, surrogate_fmu, pairs, length, step=step,
                                     progress=progress, channels=channels)
    plots = report.plot_comparison(name, comparisons, folder, length)
    section = report.comparison_markdown(name, comparisons)
    section += "\n" + "\n".join(f"![{p}]({p})" for p in plots) + "\n"
    return comparisons, section


def run_main_job(plant_name: str = DEFAULT_PLANT, output: str | Path = DEFAULT_OUTPUT,
                 step: float = 0.1, manoeuvres=None, depth_ratios=None, surrogates=None,
                 pmm: bool = True, progress=None) -> dict:
    """Build, fly and report; returns the report header (with the wall time in seconds).

    ``manoeuvres`` are names such as "turn35" or "zigzag10_10" (each flown to both sides;
    default :data:`campaign.STANDARD_MANOEUVRES`); ``depth_ratios`` are h/T values, None meaning
    deep water (default: the standard ratios the plant accepts); ``surrogates`` default to
    :data:`DEFAULT_SURROGATES` of the plant. A plant steered by thrust (usv, auv) flies its own
    campaign instead (:func:`run_thrust_campaign`).
    """
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    plant = plants.get_plant(plant_name)
    params = plant.default_parameters
    if plant.input_names != SURFACE_VESSEL_INPUTS:
        if manoeuvres or depth_ratios:
            raise ConfigurationError(
                f"plant '{plant.name}' is steered by thrust and flies its own campaign "
                f"({', '.join(s.name for _, s in thrust_campaign(plant.name))}); manoeuvres and "
                "depth ratios apply to rudder-steered ships")
        return run_thrust_campaign(plant, output, step, progress, surrogates)
    manoeuvres = manoeuvres or campaign.STANDARD_MANOEUVRES
    if surrogates is None:
        surrogates = DEFAULT_SURROGATES.get(plant.name, ())
    pairs = campaign.standard_scenarios(params, plant.input_start("shaft_speed_command"),
                                        depth_ratios=depth_ratios, manoeuvres=manoeuvres)
    started = time.perf_counter()
    output = Path(output)
    with atomic_directory(output) as folder:
        fmu_name, fmu_path, results = _build_and_fly(plant, folder, pairs, step, progress)
        header = {"title": plant.title, "plant": plant.name, "fmu": fmu_name,
                  "vesselfmu_version": package_version(), "length_m": params.length,
                  "draft_m": params.draft, "shaft_speed_rpm": pairs[0][1].approach.shaft_speed,
                  "communication_step_s": step}
        header = report.write_report(results, folder, header)
        sections, documents = train_and_compare(plant, folder, fmu_path, pairs, surrogates, step,
                                                progress)
        document = json.loads((folder / "report.json").read_text())
        if pmm and plant.name in PMM_PLANTS:
            captive = run_pmm(folder, plant.name, progress=progress)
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


def run_thrust_campaign(plant, output, step: float, progress, surrogates=None) -> dict:
    """The main job of a vehicle steered by thrust (USV, AUV): its plant FMU and campaign of
    :func:`validation.thrust_scenarios.thrust_campaign` flown through fmpy, the report, and its
    default surrogates trained and co-simulated against the plant FMU on the same campaign."""
    pairs = thrust_campaign(plant.name)
    length = plant.default_parameters.length
    if surrogates is None:
        surrogates = DEFAULT_SURROGATES.get(plant.name, ())
    started = time.perf_counter()
    output = Path(output)
    with atomic_directory(output) as folder:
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


def fmu_particulars(fmu_path) -> SimpleNamespace:
    """Length, draft and shallowest depth of a vesselfmu plant FMU, from its model card."""
    try:
        with zipfile.ZipFile(fmu_path) as archive:
            card = json.loads(archive.read("resources/model_card.json"))
        values = {p["name"]: p["value"] for p in card["parameters"]}
        shaft = next(s["start"] for s in card["inputs"] if s["name"] == "shaft_speed_command")
        return SimpleNamespace(length=values["length"], draft=values["draft"],
                               minimum_water_depth=values.get("minimum_water_depth",
                                                              values["draft"]),
                               approach_shaft_speed=shaft)
    except (OSError, KeyError, ValueError, StopIteration, zipfile.BadZipFile) as error:
        raise ConfigurationError(f"{fmu_path} is not a vesselfmu plant FMU with a model card "
                                 f"({error})") from None


def run_validation(plant_fmu, surrogate_fmu, output, limits: dict,
                   manoeuvres=campaign.STANDARD_MANOEUVRES,
                   depth_ratios=None, step: float = 0.1, progress=None) -> bool:
    """Compare a surrogate FMU with its plant FMU, write the report; True when all gates pass."""
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    particulars = fmu_particulars(plant_fmu)
    pairs = campaign.standard_scenarios(particulars, particulars.approach_shaft_speed,
                                        depth_ratios=depth_ratios, manoeuvres=manoeuvres)
    name = Path(surrogate_fmu).stem
    with atomic_directory(Path(output)) as folder:
        comparisons, section = validate_surrogate(plant_fmu, surrogate_fmu, name, pairs,
                                                         particulars.length, folder, step,
                                                         progress)
        gates = thresholds.evaluate(comparisons, limits)
        lines = ["| channel | worst max|e|/max|y| [%] | limit [%] | result |", "|---|---|---|---|"]
        lines += [f"| {g['channel']} | {g['worst_percent']:.3f} | {g['limit_percent']:g} | "
                  f"{'pass' if g['passed'] else 'FAIL'} |" for g in gates]
        (folder / "report.md").write_text(
            f"# Validation of {Path(surrogate_fmu).name} against {Path(plant_fmu).name}\n\n"
            + ("## Gates\n\n" + "\n".join(lines) + "\n\n" if gates else "") + section)
        (folder / "report.json").write_text(report.json_text(
            {"plant_fmu": str(plant_fmu), "surrogate_fmu": str(surrogate_fmu), "gates": gates,
             "comparisons": report.comparison_json(comparisons)}))
    for gate in gates:
        print(f"{gate['channel']:6s} worst {gate['worst_percent']:9.3f} %  limit "
              f"{gate['limit_percent']:g} %  {'pass' if gate['passed'] else 'FAIL'}")
    print(f"report written to {output}/report.md")
    return all(g["passed"] for g in gates)
