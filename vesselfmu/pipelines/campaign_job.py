"""`vesselfmu campaign`: a campaign file's matrix of runs flown on a plant FMU against surrogate
FMUs on Dask, into one results table with heat maps and a report.

Output folder (docs/campaigns.md): ``results.parquet`` (one row per run and surrogate FMU),
``report.md``, ``report.json`` and the heat maps. The table is kept up to date while the
campaign runs (:func:`validation.engine.run_table`: part files as runs complete, consolidated
into it), so an interrupted campaign started again with the same file and folder flies only the
runs it lacks. The folder is marked as a campaign output (its manifest) from the first run on;
the report files of an earlier campaign there are removed when a new one starts (they would
not describe the table any more) and the report is written atomically at the end, with the
table of exactly this campaign's runs. Nothing is written before the whole campaign file has
been checked.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq

from vesselfmu import version
from vesselfmu.plants.atomic import (MANIFEST, OutputKind, atomic_directory, check_output,
                                     read_manifest, signals_held)
from vesselfmu.validation import engine
from vesselfmu.validation.campaign_matrix import CampaignSpec, fly_task, read_spec, tasks
from vesselfmu.validation.report import campaign as report
from vesselfmu.validation.report import common

from .defaults import CAMPAIGN_DEFAULT_OUTPUT as DEFAULT_OUTPUT

CAMPAIGN_OUTPUT = OutputKind("campaign output folder", folder="campaign")
TABLE = "results.parquet"


def _write_manifest(folder: Path, entries) -> None:
    temporary = folder / f".{MANIFEST}.partial"
    temporary.write_text(json.dumps({"kind": CAMPAIGN_OUTPUT.folder,
                                     "entries": sorted(entries)}, indent=1) + "\n",
                         encoding="utf-8")
    os.replace(temporary, folder / MANIFEST)


def prepare_folder(output: Path, force: bool) -> Path:
    """The output folder, marked as a campaign output, holding at most the table of an earlier
    campaign (and its waiting parts): the state a run of the engine resumes from."""
    output = check_output(output, CAMPAIGN_OUTPUT, force)
    table = output / TABLE
    parts = engine.parts_folder(table)
    with signals_held():
        output.mkdir(exist_ok=True)
        manifest = read_manifest(output)
        ours = set(manifest["entries"]) if manifest and manifest["kind"] == \
            CAMPAIGN_OUTPUT.folder else set()
        for name in sorted(ours - {TABLE, parts.name}):
            entry = output / name
            if entry.is_file() or entry.is_symlink():
                entry.unlink()
        _write_manifest(output, {TABLE, parts.name})
    return output


def _header(spec: CampaignSpec, table_rows: int, wall_time: float, workers, scheduler) -> dict:
    runs = spec.runs
    return {
        "campaign": spec.source.name, "plant": spec.plant.name, "plant_fmu": spec.plant_fmu.name,
        "plant_sha256": spec.plant_sha256,
        "surrogates": [{"fmu": s.name, "file": s.path.name, "sha256": s.sha256}
                       for s in spec.surrogates],
        "step_s": spec.step, "runs": len(runs), "rows": table_rows, "table": TABLE,
        "manoeuvres": list(dict.fromkeys(r.manoeuvre for r in runs)),
        "shaft_speeds_rpm": sorted({r.shaft_speed for r in runs}),
        "depths": list(dict.fromkeys(r.depth_label for r in runs)),
        "sides": list(dict.fromkeys(r.side for r in runs)),
        "initial_headings_deg": sorted({r.initial_heading for r in runs}),
        "execution": {"workers": workers, "scheduler": scheduler,
                      "wall_time_s": wall_time},
        "vesselfmu_version": version()}


def run_campaign(spec_path, output=DEFAULT_OUTPUT, workers: int | None = None,
                 scheduler: str | None = None, force: bool = False, progress=None) -> dict:
    """Fly the campaign file ``spec_path`` into the folder ``output`` (module docstring);
    ``workers``/``scheduler`` as :func:`validation.engine.run_table` takes them. Returns the
    report document."""
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    spec = read_spec(spec_path)
    engine.check_execution(workers, scheduler)
    output = Path(output)
    check_output(output, CAMPAIGN_OUTPUT, force)
    if scheduler is not None:
        engine.reach_scheduler(scheduler)
    work = tasks(spec)
    started = time.perf_counter()
    where = ("in this process" if workers == 1 and scheduler is None else
             f"on the Dask cluster at {scheduler}" if scheduler else
             f"on {workers or engine.machine_workers()} local Dask workers")
    progress(f"campaign {spec.source.name}: {len(spec.runs)} runs x {len(spec.surrogates)} "
             f"surrogate FMUs = {len(work)} comparisons {where}")
    folder = prepare_folder(output, force)
    table = engine.run_table(fly_task, work, folder / TABLE, workers=workers,
                             scheduler=scheduler, label="campaign runs")
    wall_time = time.perf_counter() - started
    rows = table.to_pylist()
    header = _header(spec, len(rows), wall_time, workers, scheduler)
    entries = report.summary(rows)
    with atomic_directory(output, CAMPAIGN_OUTPUT, force) as final:
        pq.write_table(table, final / TABLE)
        plot_files = report.plots(rows, final)
        (final / "report.md").write_text(report.markdown(header, entries, rows, plot_files))
        document = report.document(header, entries, rows, plot_files)
        (final / "report.json").write_text(common.json_text(document))
    failed = sum(1 for r in rows if r.get("plant_failure"))
    progress(f"report written to {output}/report.md ({len(rows)} rows in {TABLE}) in "
             f"{wall_time:.1f} s")
    if failed:
        raise PlantRunsFailed(f"the plant FMU refused {failed} of the campaign's runs (see the "
                              "failure column of the table); the report was written")
    return document


class PlantRunsFailed(RuntimeError):
    """Runs the campaign needs failed on the plant FMU: the report says which (exit 1)."""
