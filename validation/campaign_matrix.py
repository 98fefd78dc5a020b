"""A campaign file: a matrix of manoeuvres flown on one plant FMU against surrogate FMUs, and the
function that flies one of its runs (a task of :func:`validation.engine.run_table`).

The file (TOML; paths relative to the file)::

    step = 0.1                                  # communication step [s] (default 0.1)

    [fmus]
    plant = "tanker.fmu"                        # a vesselfmu plant FMU of a rudder-steered ship
    surrogates = ["tanker_abk.fmu", "tanker_abk_native.fmu"]

    [matrix]                                    # every combination of these
    manoeuvres = ["turn35", "zigzag10_10"]      # as validation.campaign.manoeuvre names them
    shaft_speeds = [60, 80]                     # approach shaft speeds [rpm]
    depth_ratios = ["deep", 2.0, 1.2]           # "deep" (1000 m) or h/T
    sides = ["starboard", "port"]
    initial_headings = [0, 90]                  # [deg], the FMUs' initial_heading

    [[runs]]                                    # and single runs besides the matrix
    manoeuvre = "zigzag20_20"
    shaft_speed = 70
    depth_ratio = 1.5
    side = "port"
    initial_heading = 45

Defaults: the matrix's manoeuvres are the standard ones, its shaft speeds the plant's approach
(the plant's start value of shaft_speed_command), its depth ratios the standard ones the plant
accepts, both sides, heading 0; a single run is to starboard, at the plant's approach, in deep
water, on heading 0. Every value is checked before anything is flown, by the rules of
:func:`validation.campaign.standard_scenarios` (rudder limit, shallowest depth) and against the
plant FMU's shaft speed limit.

Each run is flown once per surrogate FMU by :func:`validation.comparison.compare_scenario`, the
harness of `vesselfmu validate`: plant run, surrogate closed loop, surrogate replay; its row
(:func:`fly_task`) holds the flat scalars of that comparison. A run's key names the run, the
communication step and the content hashes (SHA-256) of the plant and surrogate FMU files, so
that a resumed campaign skips exactly the runs whose inputs are unchanged.

:func:`fly_to_file` and :func:`compare_to_file` are tasks for reports that plot whole runs (the
main job's): they pickle the whole Result or comparison to a file the task names, the row saying
only how long it took.

The initial heading is the FMUs' ``initial_heading`` parameter (plant and surrogate FMUs have
it): :class:`HeadedApproach` adds it to the approach's start values, so that the plant run, the
closed loop and the replay all start on it.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import pickle
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vesselfmu.plants import ConfigurationError

from . import campaign, comparison
from .cosim import ScenarioRunner, SimulationError
from .engine import worker_cached
from .scenarios import DEEP_WATER, SIDES, Approach

DEFAULT_STEP = 0.1
TOP_KEYS = ("step", "fmus", "matrix", "runs")
FMU_KEYS = ("plant", "surrogates")
MATRIX_KEYS = ("manoeuvres", "shaft_speeds", "depth_ratios", "sides", "initial_headings")
RUN_KEYS = ("manoeuvre", "shaft_speed", "depth_ratio", "side", "initial_heading")
# The closed-loop indices of a ship's turning circles and zig-zags (of comparison.INDICES).
SHIP_INDICES = ("advance_per_length", "transfer_per_length", "tactical_diameter_per_length",
                "steady_turning_diameter_per_length", "steady_speed_ratio", "first_overshoot",
                "second_overshoot", "initial_turning_time", "time_to_check_yaw")
# The closed-loop index that sums up each kind of manoeuvre.
PRIMARY_INDEX = {"turning_circle": "tactical_diameter_per_length", "zigzag": "first_overshoot"}
ERROR_FIELDS = ("rmse", "nrmse", "fit", "max_abs_error", "max_relative_error", "correlation")
SPREAD_CHANNELS = ("u", "v", "r")
HASH_DIGITS = 16  # of the SHA-256 in a run key: 64 bits


@dataclass(frozen=True)
class HeadedApproach(Approach):
    """An approach on an initial heading [deg] (0: north, the FMUs' default), set through the
    FMUs' ``initial_heading`` parameter [rad] with the other start values."""

    initial_heading: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        if not (isinstance(self.initial_heading, (int, float))
                and math.isfinite(self.initial_heading)):
            raise ConfigurationError(f"initial_heading must be a finite angle in deg, got "
                                     f"{self.initial_heading!r}")

    def start_values(self) -> dict:
        return {**super().start_values(), "initial_heading": math.radians(self.initial_heading)}


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: manoeuvre name, side, approach shaft speed [rpm], depth ratio h/T
    (None: deep water) and initial heading [deg]."""

    manoeuvre: str
    side: str
    shaft_speed: float
    depth_ratio: float | None
    initial_heading: float

    @property
    def depth_label(self) -> str:
        return "deep" if self.depth_ratio is None else f"h/T={self.depth_ratio:g}"

    @property
    def name(self) -> str:
        """The run's readable part of its key."""
        return (f"{self.manoeuvre}_{self.side}|n={self.shaft_speed:g}rpm|{self.depth_label}|"
                f"psi0={self.initial_heading:g}deg")


@dataclass(frozen=True)
class SurrogateFile:
    """A surrogate FMU of the campaign: its path, name (the file's stem) and SHA-256."""

    path: Path
    name: str
    sha256: str


@dataclass(frozen=True)
class CampaignSpec:
    """A checked campaign file: the FMUs (plant: its path, SHA-256, plant, parameters from its
    model card), the communication step [s] and the runs (matrix first, then the single runs,
    each once)."""

    source: Path
    plant_fmu: Path
    plant_sha256: str
    plant: object
    params: object
    surrogates: tuple[SurrogateFile, ...]
    step: float
    runs: tuple[RunSpec, ...]
    channels: tuple[str, ...]


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's content (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ------------------------------------------------------------------ reading the file
def _refuse(where: str, message: str):
    raise ConfigurationError(f"{where}: {message}")


def _check_keys(where: str, table, allowed) -> None:
    if not isinstance(table, dict):
        _refuse(where, f"must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        _refuse(where, f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                f"allowed: {', '.join(allowed)}")


def _number(where: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _refuse(where, f"must be a finite number [{unit}], got {value!r}")
    return float(value)


def _depth_ratio(where: str, value) -> float | None:
    if value == "deep":
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 1.0):
        _refuse(where, f"must be \"deep\" or a number h/T > 1, got {value!r}")
    return float(value)


def _side(where: str, value) -> str:
    if value not in SIDES:
        _refuse(where, f"must be one of {', '.join(SIDES)}, got {value!r}")
    return value


def _heading(where: str, value) -> float:
    heading = _number(where, value, "deg")
    if not -360.0 <= heading <= 360.0:
        _refuse(where, f"must be an angle from -360 to 360 deg, got {heading:g}")
    return heading


def _manoeuvre(where: str, value) -> str:
    if not isinstance(value, str):
        _refuse(where, f"must be a manoeuvre name such as turn35 or zigzag10_10, got {value!r}")
    try:
        campaign.manoeuvre(value, SIDES[0], Approach())
    except ConfigurationError as error:
        _refuse(where, str(error))
    return value


def _listed(where: str, values, parse) -> list:
    if not isinstance(values, list) or not values:
        _refuse(where, f"must be a non-empty list, got {values!r}")
    parsed = [parse(f"{where}[{index}]", value) for index, value in enumerate(values)]
    return list(dict.fromkeys(parsed))  # in order, each once


def _fmu_path(where: str, value, folder: Path) -> Path:
    if not isinstance(value, str) or not value:
        _refuse(where, f"must be the path of an FMU file (relative to the campaign file), got "
                f"{value!r}")
    path = (folder / value).resolve()
    if not path.is_file():
        _refuse(where, f"FMU {path} does not exist or is not a file")
    return path


def _checked_run(where: str, run: RunSpec, params) -> RunSpec:
    """``run`` with its rudder angle and depth checked against the plant's limits."""
    try:
        campaign.standard_scenarios(params, run.shaft_speed, depth_ratios=[run.depth_ratio],
                                    manoeuvres=[run.manoeuvre])
    except ConfigurationError as error:
        _refuse(where, str(error))
    limit = getattr(params, "shaft_speed_limit", math.inf)
    if not 0.0 < run.shaft_speed <= limit:
        _refuse(where, f"shaft speed {run.shaft_speed:g} rpm must be > 0 and at most the plant's "
                f"shaft_speed_limit of {limit:g} rpm")
    return run


def _matrix_runs(table: dict, approach: float, params) -> list[RunSpec]:
    _check_keys("[matrix]", table, MATRIX_KEYS)
    where = "[matrix] "
    manoeuvres = _listed(where + "manoeuvres", table.get("manoeuvres",
                                                         list(campaign.STANDARD_MANOEUVRES)),
                         _manoeuvre)
    speeds = _listed(where + "shaft_speeds", table.get("shaft_speeds", [approach]),
                     lambda w, v: _number(w, v, "rpm"))
    default_depths = ["deep" if r is None else r for r in campaign.accepted_depth_ratios(params)]
    depths = _listed(where + "depth_ratios", table.get("depth_ratios", default_depths),
                     _depth_ratio)
    sides = _listed(where + "sides", table.get("sides", list(SIDES)), _side)
    headings = _listed(where + "initial_headings", table.get("initial_headings", [0.0]),
                       _heading)
    runs = [RunSpec(m, side, n, ratio, psi) for m, ratio, n, side, psi
            in itertools.product(manoeuvres, depths, speeds, sides, headings)]
    return [_checked_run(f"[matrix] {run.name}", run, params) for run in runs]


def _single_run(where: str, table: dict, approach: float, params) -> RunSpec:
    _check_keys(where, table, RUN_KEYS)
    if "manoeuvre" not in table:
        _refuse(where, "needs a manoeuvre (e.g. manoeuvre = \"turn35\")")
    run = RunSpec(manoeuvre=_manoeuvre(f"{where} manoeuvre", table["manoeuvre"]),
                  side=_side(f"{where} side", table.get("side", SIDES[0])),
                  shaft_speed=_number(f"{where} shaft_speed", table.get("shaft_speed", approach),
                                      "rpm"),
                  depth_ratio=_depth_ratio(f"{where} depth_ratio",
                                           table.get("depth_ratio", "deep")),
                  initial_heading=_heading(f"{where} initial_heading",
                                           table.get("initial_heading", 0.0)))
    return _checked_run(where, run, params)


def _surrogates(fmus: dict, folder: Path, plant_fmu: Path) -> tuple[list[SurrogateFile], object]:
    """The surrogate FMUs, each checked against the plant FMU (as `vesselfmu validate` does);
    (surrogates, the last checked pair)."""
    from vesselfmu.pipelines.validate_job import check_pair

    listed = fmus.get("surrogates")
    if not isinstance(listed, list) or not listed:
        _refuse("[fmus] surrogates", f"must be a non-empty list of surrogate FMU paths, got "
                f"{listed!r}")
    surrogates, pair = [], None
    for index, value in enumerate(listed):
        where = f"[fmus] surrogates[{index}]"
        path = _fmu_path(where, value, folder)
        try:
            pair = check_pair(plant_fmu, path)
        except ConfigurationError as error:
            _refuse(where, str(error))
        surrogates.append(SurrogateFile(path, path.stem, file_sha256(path)))
    names = [s.name for s in surrogates]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        _refuse("[fmus] surrogates", f"two surrogate FMUs are named {', '.join(twice)} (the file "
                "name without .fmu names a surrogate in the table); rename one")
    return surrogates, pair


def read_spec(path) -> CampaignSpec:
    """The checked campaign file at ``path`` (module docstring); ConfigurationError names the
    first problem and what is allowed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigurationError(f"cannot read campaign file {path}: {error}") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigurationError(f"campaign file {path} is not valid TOML: {error}") from None
    where = f"campaign file {path}"
    _check_keys(where, document, TOP_KEYS)
    if "fmus" not in document:
        _refuse(where, "needs an [fmus] table with plant = \"PLANT.fmu\" and surrogates = "
                "[\"SURROGATE.fmu\", ...]")
    fmus = document["fmus"]
    _check_keys("[fmus]", fmus, FMU_KEYS)
    folder = path.resolve().parent
    if "plant" not in fmus:
        _refuse("[fmus]", "needs plant = \"PLANT.fmu\" (a vesselfmu plant FMU)")
    plant_fmu = _fmu_path("[fmus] plant", fmus["plant"], folder)
    surrogates, pair = _surrogates(fmus, folder, plant_fmu)
    if campaign.steered_by_thrust(pair.plant):
        _refuse("[fmus] plant", f"{plant_fmu.name} is a plant FMU of '{pair.plant.name}', a craft "
                "steered by thrust; campaigns fly rudder manoeuvres on ships (tanker, kvlcc2)")
    step = _number("step", document.get("step", DEFAULT_STEP), "s")
    if not step > 0:
        _refuse("step", f"the communication step must be > 0 s, got {step:g}")
    approach = pair.plant.input_start("shaft_speed_command")
    runs = []
    if "matrix" in document:
        runs += _matrix_runs(document["matrix"], approach, pair.params)
    singles = document.get("runs", [])
    if not isinstance(singles, list):
        _refuse("runs", "must be an array of tables ([[runs]] entries)")
    runs += [_single_run(f"[[runs]] entry {index + 1}", table, approach, pair.params)
             for index, table in enumerate(singles)]
    if not runs:
        _refuse(where, "has no runs: give a [matrix] table, [[runs]] entries, or both")
    return CampaignSpec(source=path, plant_fmu=plant_fmu, plant_sha256=file_sha256(plant_fmu),
                        plant=pair.plant, params=pair.params, surrogates=tuple(surrogates),
                        step=step, runs=tuple(dict.fromkeys(runs)), channels=pair.channels)


# ------------------------------------------------------------------ tasks
def run_key(spec: CampaignSpec, run: RunSpec, surrogate: SurrogateFile) -> str:
    """The stable key of one run against one surrogate: the run, the step and both FMUs' content
    hashes (so a changed FMU file is flown again)."""
    return (f"{run.name}|dt={spec.step:g}s|plant={spec.plant_sha256[:HASH_DIGITS]}|"
            f"{surrogate.name}={surrogate.sha256[:HASH_DIGITS]}")


def tasks(spec: CampaignSpec) -> dict[str, dict]:
    """The engine's tasks (plain data), by key: each run against each surrogate, in order."""
    params = spec.params
    out = {}
    for run in spec.runs:
        depth = DEEP_WATER if run.depth_ratio is None else run.depth_ratio * params.draft
        for surrogate in spec.surrogates:
            out[run_key(spec, run, surrogate)] = {
                "run": run.name, "manoeuvre": run.manoeuvre, "side": run.side,
                "shaft_speed": run.shaft_speed, "depth_ratio": run.depth_ratio,
                "water_depth": depth, "initial_heading": run.initial_heading,
                "step": spec.step, "length": params.length, "channels": list(spec.channels),
                "plant_fmu": str(spec.plant_fmu), "plant_sha256": spec.plant_sha256,
                "surrogate_fmu": str(surrogate.path), "surrogate": surrogate.name,
                "surrogate_sha256": surrogate.sha256}
    return out


def _runner(path: str, sha256: str, step: float) -> ScenarioRunner:
    """This worker's runner of an FMU file (extracted once, one instance reset between runs),
    refused if the file changed since the campaign was read."""
    def open_runner():
        if file_sha256(Path(path)) != sha256:
            raise ConfigurationError(f"FMU {path} changed while the campaign ran (its SHA-256 is "
                                     "not the one read at the start); start the campaign again")
        return ScenarioRunner(path, step=step, reuse_instance=True)
    return worker_cached(f"runner:{sha256}:{step!r}", open_runner)


# ------------------------------------------------------------------ one run's row
def _imo_passed(criteria) -> bool | None:
    """True when every IMO criterion that applies passed (None: none applies, or not measured)."""
    applied = [c for c in criteria if c is not None and c.applies and c.passed is not None]
    return all(c.passed for c in applied) if applied else None


def replay_track_errors(reference, replay, length: float) -> dict:
    """Position error at the end of the plant's run, per ship length, and the largest heading
    error [deg] of a replay; +inf for a replay that stopped before the plant's run ended."""
    ref, rep = reference.series, replay.series
    if len(rep) < len(ref) or not all(np.all(np.isfinite(rep[c])) for c in ("x", "y", "psi")):
        return {"replay_final_position_error_per_length": math.inf,
                "replay_max_heading_error_deg": math.inf}
    end = len(ref) - 1
    position = math.hypot(rep["x"][end] - ref["x"][end], rep["y"][end] - ref["y"][end])
    heading = float(np.max(np.abs(rep["psi"][:end + 1] - ref["psi"])))
    return {"replay_final_position_error_per_length": position / length,
            "replay_max_heading_error_deg": math.degrees(heading)}


def comparison_row(c: dict, channels, length: float) -> dict:
    """The flat scalars of one :func:`comparison.compare_scenario` result."""
    failed = c["failures"]["closed_loop"] is not None
    plant, closed = c["plant"].metrics, c["surrogate"].metrics
    kind = c["plant"].scenario.kind
    row = {"plant_approach_speed_m_s": c["reference"].approach_speed,
           "plant_duration_s": float(c["reference"].series["time"][-1])}
    for name in SHIP_INDICES:
        error = c["index_errors"].get(name)
        row[f"plant_{name}"] = plant.get(name)
        row[f"surrogate_{name}"] = None if failed else closed.get(name)
        row[f"error_{name}"] = None if error is None else error["error"]
        row[f"relative_error_{name}_percent"] = (None if error is None
                                                 else error["relative_error_percent"])
    primary = c["index_errors"].get(PRIMARY_INDEX.get(kind))
    row["primary_index"] = PRIMARY_INDEX.get(kind)
    row["primary_index_error_percent"] = (
        None if primary is None or primary["relative_error_percent"] is None
        else abs(primary["relative_error_percent"]))
    row["plant_imo_passed"] = _imo_passed([p for p, _ in c["criteria"]])
    row["surrogate_imo_passed"] = None if failed else _imo_passed([s for _, s in c["criteria"]])
    for channel in channels:
        for field in ERROR_FIELDS:
            row[f"replay_{channel}_{field}"] = c["series_errors"][channel][field]
    row.update(replay_track_errors(c["reference"], c["replay"], length))
    for channel in SPREAD_CHANNELS:
        row[f"spread_{channel}_percent"] = c["spread"].get(channel)
    row["fraction_in_envelope"] = c["fraction_in_envelope"]
    row["closed_loop_failure"] = c["failures"]["closed_loop"]
    row["replay_failure"] = c["failures"]["replay"]
    return row


def _failure_text(row: dict) -> str | None:
    parts = [f"{what}: {row[column]}" for what, column in
             (("plant", "plant_failure"), ("closed loop", "closed_loop_failure"),
              ("replay", "replay_failure")) if row.get(column)]
    return "; ".join(parts) or None


def fly_task(task: dict) -> list[dict]:
    """One run against one surrogate (a task of :func:`tasks`): the row of its comparison. A
    plant FMU that refuses a call is a result too (its text in ``plant_failure``, the
    comparison's columns empty): one broken run does not end a campaign. ``wall_seconds`` is
    the time of the flights and their measurement, without the worker's one-off opening of the
    FMUs."""
    plant = _runner(task["plant_fmu"], task["plant_sha256"], task["step"])
    other = _runner(task["surrogate_fmu"], task["surrogate_sha256"], task["step"])
    started = time.perf_counter()
    approach = HeadedApproach(shaft_speed=task["shaft_speed"], water_depth=task["water_depth"],
                              initial_heading=task["initial_heading"])
    scenario = campaign.manoeuvre(task["manoeuvre"], task["side"], approach)
    row = {"run": task["run"], "manoeuvre": task["manoeuvre"], "scenario": scenario.name,
           "kind": scenario.kind, "rudder_deg": scenario.rudder,
           "heading_deg": getattr(scenario, "heading", None), "side": task["side"],
           "shaft_speed_rpm": task["shaft_speed"], "depth_ratio": task["depth_ratio"],
           "depth_label": "deep" if task["depth_ratio"] is None else
           f"h/T={task['depth_ratio']:g}",
           "water_depth_m": task["water_depth"], "initial_heading_deg": task["initial_heading"],
           "step_s": task["step"], "fmu": task["surrogate"],
           "fmu_sha256": task["surrogate_sha256"], "plant_fmu": Path(task["plant_fmu"]).name,
           "plant_sha256": task["plant_sha256"]}
    try:
        c = comparison.compare_scenario(plant, other, task["depth_ratio"], scenario,
                                        task["length"], tuple(task["channels"]))
        row.update(comparison_row(c, task["channels"], task["length"]))
        row["plant_failure"] = None
    except SimulationError as error:
        row["plant_failure"] = str(error)
    row["failure"] = _failure_text(row)
    row["wall_seconds"] = time.perf_counter() - started
    return [row]


# ------------------------------------------------------------------ whole results, for reports
def _pickled(path: str, value) -> None:
    temporary = f"{path}.partial"
    with open(temporary, "wb") as handle:
        pickle.dump(value, handle, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(temporary, path)


def fly_to_file(task: dict) -> list[dict]:
    """A task of a report that plots whole runs (the main job's campaign): fly ``scenario`` on
    the FMU, measure it (:func:`campaign.measure`) and pickle the Result to ``file``; the row
    says how many steps it took and how long [s]."""
    runner = _runner(task["fmu"], task["sha256"], task["step"])
    started = time.perf_counter()
    result = campaign.measure(runner.run(task["scenario"]), task["length"], task["ratio"])
    seconds = time.perf_counter() - started
    _pickled(task["file"], result)
    return [{"steps": len(result.series) - 1, "seconds": seconds}]


def compare_to_file(task: dict) -> list[dict]:
    """A task of a report that plots whole comparisons (the main job's surrogates): one
    :func:`comparison.compare_scenario`, pickled to ``file``; the row says how long it took [s]."""
    plant = _runner(task["plant_fmu"], task["plant_sha256"], task["step"])
    other = _runner(task["surrogate_fmu"], task["surrogate_sha256"], task["step"])
    started = time.perf_counter()
    compared = comparison.compare_scenario(plant, other, task["ratio"], task["scenario"],
                                           task["length"], tuple(task["channels"]))
    seconds = time.perf_counter() - started
    _pickled(task["file"], compared)
    return [{"seconds": seconds}]


def load_pickled(path) -> object:
    """What :func:`fly_to_file` or :func:`compare_to_file` wrote to ``path``."""
    with open(path, "rb") as handle:
        return pickle.load(handle)
