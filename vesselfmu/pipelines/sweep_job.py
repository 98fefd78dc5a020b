"""`vesselfmu sweep`: train, build and validate every point of a sweep spec, one row per point
in a Parquet table, then the report and the Pareto plot.

The output folder is the sweep's working state, so that a sweep can be resumed: the table
(``sweep.parquet``) gains a point's row as soon as the point is done, and a rerun skips every
point already in it (its key, :func:`validation.sweep.point_key`). Every file in the folder
appears complete or not at all (each is written to a temporary name and renamed): the plant FMU
(built once per run from the plant), each point's ONNX file and FMU (named after the point),
the table, ``report.md``, ``report.json`` and ``pareto.png`` (written at the end). The folder's
manifest (:data:`plants.atomic.MANIFEST`, kind "sweep") lists what the sweep writes before it
writes anything, so a rerun recognises the folder as its own; a folder that vesselfmu did not
write is written into only with ``force``, and its other entries are kept.

Per point (:func:`run_point`, in a worker process): the recipe's dataset, training (a model
whose free run diverged is refused: a row with the reason), the ONNX file, the FMU, the
validation against the plant FMU exactly as ``vesselfmu validate`` flies it, and the FMU's step
cost in the same process. Anything else that fails gives a row with the failure's text.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from vesselfmu import plants, version
from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.plants import ConfigurationError
from vesselfmu.plants.atomic import (MANIFEST, OutputKind, check_output, read_manifest,
                                     write_bytes)
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import UnfitModelError, save, train_surrogate
from vesselfmu.validation import campaign, comparison
from vesselfmu.validation.engine import (check_execution, finished_keys, parts_folder, run_table,
                                         worker_cached)
from vesselfmu.validation.report import common
from vesselfmu.validation.report import sweep as report
from vesselfmu.validation.sweep import (SweepPoint, SweepSettings, SweepSpec, replay_figures,
                                        step_cost_us)

from .validate_job import check_pair

SWEEP_OUTPUT = OutputKind("sweep output folder", folder="sweep")
TABLE = "sweep.parquet"
REPORT_FILES = ("report.md", "report.json", "pareto.png")
OK, REFUSED, FAILED = report.OK, report.REFUSED, report.FAILED


def _listed_in_manifest(path: Path) -> bool:
    manifest = read_manifest(path.parent)
    return (manifest is not None and manifest["kind"] == SWEEP_OUTPUT.folder
            and path.name in manifest["entries"])


# A report file or manifest of a sweep folder: ours when the folder's manifest lists it.
SWEEP_FILE = OutputKind("sweep file", is_ours=_listed_in_manifest)


@dataclass(frozen=True)
class PointTask:
    """What a worker needs for one point: the shared settings, the point, the sweep folder and
    the plant FMU in it (paths as text), and ``force`` for files of the point's names that
    vesselfmu did not write."""

    settings: SweepSettings
    point: SweepPoint
    folder: str
    plant_fmu: str
    force: bool = False


def plant_fmu_name(settings: SweepSettings) -> str:
    return f"{settings.plant}.fmu"


def planned_entries(spec: SweepSpec) -> list[str]:
    """Every name the sweep may write into its folder."""
    names = [plant_fmu_name(spec.settings), TABLE, parts_folder(Path(TABLE)).name]
    names += list(REPORT_FILES)
    for point in spec.points:
        names += [f"{point.name}.onnx", f"{point.name}.fmu"]
    return names


def _previous_entries(folder: Path) -> set[str]:
    manifest = read_manifest(folder) if folder.is_dir() else None
    if manifest is None or manifest["kind"] != SWEEP_OUTPUT.folder:
        return set()
    return {str(name) for name in manifest["entries"]}


def check_folder(spec: SweepSpec, output, force: bool = False) -> Path:
    """Raise :class:`ConfigurationError` unless the sweep may write ``output`` (before any
    work): a new folder, an empty one or a sweep folder of ours, and no entry of the names the
    sweep writes that vesselfmu did not write (``force`` writes into any folder and replaces
    such entries; their other entries stay)."""
    output = check_output(output, SWEEP_OUTPUT, force)
    if force or not output.exists():
        return output
    ours = _previous_entries(output)
    clashes = sorted(name for name in planned_entries(spec)
                     if (output / name).exists() and name not in ours)
    if clashes:
        shown = ", ".join(clashes[:5]) + (f" and {len(clashes) - 5} more"
                                          if len(clashes) > 5 else "")
        raise ConfigurationError(f"cannot write output folder {output}: it holds {shown}, "
                                 "which vesselfmu did not write; move them, choose another "
                                 "folder or give --force to replace them")
    return output


def check_sweep(spec: SweepSpec, output, workers: int | None = None,
                scheduler: str | None = None, force: bool = False) -> Path:
    """Every check of a sweep before any work: the way to run it (``workers`` or
    ``scheduler``, :func:`validation.engine.check_execution`) and its folder
    (:func:`check_folder`)."""
    check_execution(workers, scheduler)
    return check_folder(spec, output, force)


def _write_manifest(folder: Path, entries) -> None:
    text = json.dumps({"kind": SWEEP_OUTPUT.folder, "entries": sorted(set(entries))}, indent=1)
    write_bytes(folder / MANIFEST, (text + "\n").encode(), SWEEP_FILE, force=True)


def _open_folder(spec: SweepSpec, output: Path) -> Path:
    """The sweep folder, made if need be, with a manifest listing everything it may hold."""
    output.mkdir(exist_ok=True)
    _write_manifest(output, _previous_entries(output) | set(planned_entries(spec)))
    return output


def _close_folder(output: Path) -> None:
    """The manifest of what the folder holds now (entries of earlier sweeps included)."""
    _write_manifest(output, [name for name in _previous_entries(output)
                             if (output / name).exists()])


# ------------------------------------------------------------------ one point
def _single_torch_thread() -> int:
    """Torch on one thread in this worker process, so that workers do not contend for the
    cores (the trainers pin it too; this covers everything else torch runs here)."""
    import torch

    torch.set_num_threads(1)
    return torch.get_num_threads()


class _LastDataset:
    """The last dataset a worker made: points that differ only in identifier or hyper-parameters
    (next to each other in the task order) reuse it instead of running the recipe again."""

    def __init__(self):
        self.key, self.dataset = None, None

    def get(self, settings: SweepSettings, point: SweepPoint):
        key = (settings.plant, str(settings.recipe_fmu), point.recipe, point.samples,
               point.seed)
        if key != self.key:
            self.key, self.dataset = None, None
            self.dataset = make_dataset(point.recipe, plant=settings.plant,
                                        fmu=settings.recipe_fmu, samples=point.samples,
                                        seed=point.seed)
            self.key = key
        return self.dataset

    def close(self) -> None:
        self.key, self.dataset = None, None


def blank_row(settings: SweepSettings, point: SweepPoint) -> dict:
    """A point's row before anything is measured: its parameters, and every figure missing
    (NaN, 0 runs) so that every row has the same columns."""
    row = {"name": point.name, "identifier": point.identifier,
           "hyper_parameters": point.hyper_text(), "recipe": point.recipe,
           "samples": point.samples, "seed": point.seed, "ensemble": point.ensemble,
           "native": settings.native, "status": FAILED, "failure": "",
           "dataset_seconds": math.nan, "training_seconds": math.nan, "onnx": "", "fmu": "",
           "runs": 0, "diverged_replays": 0, "refused_closed_loop": 0}
    for channel in settings.channels():
        row[f"worst_{channel}_percent"] = math.nan
        row[f"median_{channel}_percent"] = math.nan
    row.update({"score_percent": math.nan, "validation_seconds": math.nan,
                "step_cost_us": math.nan, "step_cost_steps": settings.step_cost_steps,
                "vesselfmu_version": version()})
    return row


def _measure(task: PointTask, row: dict) -> None:
    """Train, export, build and validate one point, filling ``row`` as it goes."""
    settings, point = task.settings, task.point
    folder = Path(task.folder)
    plant = plants.get_plant(settings.plant)
    started = time.perf_counter()
    dataset = worker_cached("sweep-last-dataset", _LastDataset).get(settings, point)
    row["dataset_seconds"] = time.perf_counter() - started
    started = time.perf_counter()
    try:
        trained = train_surrogate(point.identifier, dataset, plant=plant,
                                  hyper_parameters=point.hyper_dict(), ensemble=point.ensemble)
    except UnfitModelError:
        row["training_seconds"] = time.perf_counter() - started  # until the refusal
        raise
    row["training_seconds"] = trained.seconds
    onnx = folder / f"{point.name}.onnx"
    save(trained, onnx, task.force)
    row["onnx"] = onnx.name
    fmu = build_surrogate_fmu(trained.onnx, folder / f"{point.name}.fmu",
                              native=settings.native, force=task.force)
    row["fmu"] = fmu.name
    started = time.perf_counter()
    pair = check_pair(task.plant_fmu, fmu)
    pairs = campaign.plant_campaign(pair.plant, pair.params, settings.manoeuvres,
                                    settings.depth_ratios)
    comparisons = comparison.compare(pair.plant_fmu, pair.surrogate_fmu, pairs,
                                     pair.params.length, step=settings.step,
                                     progress=lambda _text: None, channels=pair.channels)
    row.update(replay_figures(comparisons, pair.channels))
    row["validation_seconds"] = time.perf_counter() - started
    row["step_cost_us"] = step_cost_us(fmu, settings.step_cost_steps, settings.step)
    row["status"] = OK


def run_point(task: PointTask) -> list[dict]:
    """The row of one point (module docstring): status "ok", "refused" (the trained model's
    free run diverged; ``failure`` says so) or "failed" (``failure`` holds the error)."""
    worker_cached("sweep-torch-threads", _single_torch_thread)
    row = blank_row(task.settings, task.point)
    try:
        _measure(task, row)
    except UnfitModelError as error:
        row.update(status=REFUSED, failure=str(error))
    except Exception as error:  # noqa: BLE001 - a failed point is a row, not the sweep's end
        row.update(status=FAILED, failure=f"{type(error).__name__}: {error}")
    return [row]


# ------------------------------------------------------------------ the sweep
def run_sweep(spec: SweepSpec, output, workers: int | None = None,
              scheduler: str | None = None, force: bool = False, progress=None) -> dict:
    """Run every point of ``spec`` not yet in the table of ``output`` (on Dask: ``workers``
    local processes, None sized to the machine, 1 in this process; or the cluster at
    ``scheduler``), then write the report. Returns the report document."""
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    settings = spec.settings
    output = check_sweep(spec, output, workers, scheduler, force)
    folder = _open_folder(spec, output)
    plant = plants.get_plant(settings.plant)
    plant_fmu = build_plant_fmu(plant, folder / plant_fmu_name(settings), force=force)
    progress(f"built {plant_fmu.name}")
    tasks = {point.key: PointTask(settings, point, str(folder), str(plant_fmu), force)
             for point in spec.points}
    table = folder / TABLE
    done = len(finished_keys(table) & set(tasks))
    progress(f"{len(tasks)} points, {done} already in {TABLE}; running {len(tasks) - done}")
    rows = run_table(run_point, tasks, table, workers=workers, scheduler=scheduler,
                     label="sweep points").to_pylist()
    channels = settings.channels()
    optimal = report.pareto_sets(rows, settings.accuracy)
    document = report.document({**settings.as_document(), "spec_file": str(spec.path),
                                "vesselfmu_version": version()}, rows, channels, optimal)
    plot = "pareto.png"
    write_bytes(folder / plot, report.pareto_png(rows, settings.accuracy, channels, optimal),
                SWEEP_FILE, force)
    write_bytes(folder / "report.json", common.json_text(document).encode(), SWEEP_FILE, force)
    write_bytes(folder / "report.md", report.markdown(document, channels, plot).encode(),
                SWEEP_FILE, force)
    _close_folder(folder)
    progress(f"report written to {os.fspath(output)}/report.md")
    return document
