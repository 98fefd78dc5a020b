"""The campaign engine (validation/engine.py) and `vesselfmu campaign`: tables identical for any
worker count, resumed runs that skip what is done, FMUs reused through fmi2Reset with results
bit-identical to fresh instances, and refusals of bad campaign files."""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import time

import cloudpickle
import numpy as np
import pyarrow as pa
import pyarrow.parquet  # noqa: F401  (pa.parquet)
import pytest

from vesselfmu.plants import ConfigurationError, get_plant
from vesselfmu.validation.campaign_matrix import HeadedApproach
from vesselfmu.validation.comparison import channels_of, compare
from vesselfmu.validation.cosim import ScenarioRunner
from vesselfmu.validation import engine
from vesselfmu.validation.engine import consolidate, run_table, worker_cached
from vesselfmu.validation.scenarios import Approach, TurningCircle, ZigZag

from .command import VESSELFMU, cli, vesselfmu

# The tasks below are this module's functions: Dask's process workers cannot import a test
# module, so they receive them by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _counted_square(task: dict) -> list[dict]:
    """Rows of a task, leaving a file per call in the task's folder (to count the calls)."""
    import os
    from pathlib import Path

    calls = worker_cached("calls", lambda: [0])
    calls[0] += 1
    marker = Path(task["folder"]) / f"{task['x']}-{os.getpid()}-{calls[0]}"
    marker.write_text("")
    return [{"x": task["x"], "square": task["x"] ** 2, "half": task["x"] / 2.0,
             "odd": bool(task["x"] % 2), "note": None if task["x"] % 3 else "three"},
            {"x": task["x"], "square": -1, "half": 0.0, "odd": False, "note": "second row"}]


def _tasks(folder, count: int) -> dict:
    return {f"t{x:03d}": {"x": x, "folder": str(folder)} for x in range(count)}


def test_the_table_is_the_same_for_one_and_two_workers_and_resumes(tmp_path):
    calls = tmp_path / "calls"
    calls.mkdir()
    one = run_table(_counted_square, _tasks(calls, 12), tmp_path / "one.parquet", workers=1)
    assert one.column("key").to_pylist() == [f"t{x // 2:03d}" for x in range(24)]
    assert one.column("square").to_pylist()[:4] == [0, -1, 1, -1]
    assert one.column("note").to_pylist()[:2] == ["three", "second row"]
    assert len(list(calls.iterdir())) == 12
    for marker in calls.iterdir():
        marker.unlink()
    # Cut short, then the whole list: the first 5 tasks are not run again.
    run_table(_counted_square, _tasks(calls, 5), tmp_path / "two.parquet", workers=2)
    two = run_table(_counted_square, _tasks(calls, 12), tmp_path / "two.parquet", workers=2)
    assert sorted(int(m.name.split("-")[0]) for m in calls.iterdir()) == list(range(12))
    assert two.equals(one)
    # Everything done: nothing runs, the same table comes back.
    for marker in calls.iterdir():
        marker.unlink()
    again = run_table(_counted_square, _tasks(calls, 12), tmp_path / "two.parquet", workers=1)
    assert again.equals(one) and not list(calls.iterdir())
    # A shorter task list returns its own rows; the file keeps the others.
    part = run_table(_counted_square, _tasks(calls, 3), tmp_path / "two.parquet", workers=1)
    assert part.num_rows == 6
    assert pa.parquet.read_table(tmp_path / "two.parquet").num_rows == 24


def _not_flat(task):
    return [{"values": [1, 2]}]


def test_rows_must_be_flat_scalars(tmp_path):
    with pytest.raises(TypeError, match="column 'values' holds a list"):
        run_table(_not_flat, {"a": 1}, tmp_path / "t.parquet", workers=1)
    assert not (tmp_path / "t.parquet").exists()


def test_a_cluster_given_by_address_runs_the_tasks_and_threaded_workers_are_refused(tmp_path):
    from distributed import LocalCluster

    calls = tmp_path / "calls"
    calls.mkdir()
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster:
        table = run_table(_counted_square, _tasks(calls, 4), tmp_path / "t.parquet",
                          scheduler=cluster.scheduler_address)
    assert table.column("x").to_pylist() == [0, 0, 1, 1, 2, 2, 3, 3]
    with LocalCluster(n_workers=1, threads_per_worker=2, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster:
        with pytest.raises(ConfigurationError, match="run several threads"):
            run_table(_counted_square, _tasks(calls, 5), tmp_path / "t.parquet",
                      scheduler=cluster.scheduler_address)
    with pytest.raises(ConfigurationError, match="not both"):
        run_table(_counted_square, {}, tmp_path / "t.parquet", workers=2, scheduler="tcp://x:1")


def _fails_on_three(task):
    if task == 3:
        raise ValueError("three is refused")
    return [{"x": task}]


def test_a_failing_task_ends_the_run_and_keeps_the_finished_rows(tmp_path):
    table = tmp_path / "t.parquet"
    with pytest.raises(ValueError, match="three is refused") as raised:
        run_table(_fails_on_three, {f"k{x}": x for x in range(6)}, table, workers=2)
    assert "(in task k3)" in raised.value.__notes__
    assert consolidate(table).num_rows >= 1  # the finished ones are kept
    with pytest.raises(ValueError, match="three is refused"):
        run_table(_fails_on_three, {f"k{x}": x for x in range(6)}, table, workers=1)
    done = run_table(_fails_on_three, {f"k{x}": x for x in range(3)}, table, workers=1)
    assert done.column("x").to_pylist() == [0, 1, 2]


# ------------------------------------------------------------------ FMUs reused through reset
STEP = 1.0  # [s]: short runs (a zig-zag 20/20 of the tanker in about 750 steps)


def _flights(path, reuse: bool) -> tuple[list, int]:
    """Two runs in a row (another heading, side, speed and depth) and the number of instances
    they took."""
    first = ZigZag(rudder=20.0, heading=20.0, side="starboard",
                   approach=HeadedApproach(shaft_speed=70.0, initial_heading=30.0))
    second = TurningCircle(rudder=35.0, side="port", heading_change=360.0,
                           approach=Approach(shaft_speed=80.0, water_depth=30.0))
    with ScenarioRunner(path, step=2 * STEP, reuse_instance=reuse) as runner:
        runs = [runner.run(scenario) for scenario in (first, second)]
        return runs, runner.file._instances


@pytest.mark.parametrize("kind", ["plant", "python surrogate", "onnxruntime surrogate",
                                  "native surrogate"])
def test_a_reset_instance_flies_bit_identically_to_fresh_ones(kind, request, tanker_fmu):
    """Every kind of FMU: the pythonfmu plant, the pythonfmu surrogate with its compiled step
    and on onnxruntime, the native surrogate."""
    path = {"plant": tanker_fmu, "python surrogate": "python_surrogate_fmu",
            "onnxruntime surrogate": "onnxruntime_surrogate_fmu",
            "native surrogate": "native_surrogate_fmu"}[kind]
    if isinstance(path, str):
        path = request.getfixturevalue(path)
    reused, instances = _flights(path, reuse=True)
    fresh, fresh_instances = _flights(path, reuse=False)
    assert (instances, fresh_instances) == (1, 2)
    for a, b in zip(reused, fresh):
        assert a.series.dtype == b.series.dtype and len(a.series) == len(b.series) > 50
        for name in a.series.dtype.names:
            assert np.array_equal(a.series[name], b.series[name]), name
        assert a.executes == b.executes
    # The reset went back to the start values: heading 30 deg only where the approach set it.
    assert reused[0].series["psi"][0] == pytest.approx(math.radians(30.0), abs=1e-12)
    assert reused[1].series["psi"][0] == 0.0


# ------------------------------------------------------------------ vesselfmu campaign
CAMPAIGN = """\
step = 1.0

[fmus]
plant = "{plant}"
surrogates = ["{python}", "{native}"]

[matrix]
manoeuvres = ["zigzag20_20"]
shaft_speeds = [70]
depth_ratios = ["deep"]
sides = ["starboard"]

[[runs]]
manoeuvre = "zigzag20_20"
shaft_speed = 70
initial_heading = 90
"""
UNCHANGED = "wall_seconds"  # the one column that differs between two flights of a run


def _campaign_file(folder, tanker_fmu, python_fmu, native_fmu):
    """The campaign file above in ``folder``, with the FMUs copied beside it (relative paths)."""
    for source, name in ((tanker_fmu, "tanker.fmu"), (python_fmu, "py.fmu"),
                         (native_fmu, "native.fmu")):
        shutil.copy(source, folder / name)
    path = folder / "campaign.toml"
    path.write_text(CAMPAIGN.format(plant="tanker.fmu", python="py.fmu", native="native.fmu"))
    return path


def _rows(folder) -> list[dict]:
    return pa.parquet.read_table(folder / "results.parquet").to_pylist()


def _without_times(rows) -> list[dict]:
    return [{k: v for k, v in row.items() if k != UNCHANGED} for row in rows]


@pytest.fixture(scope="module")
def flown(tmp_path_factory, tanker_fmu, python_surrogate_fmu, native_surrogate_fmu):
    """The campaign flown by the executable on two local Dask workers."""
    folder = tmp_path_factory.mktemp("campaign")
    spec = _campaign_file(folder, tanker_fmu, python_surrogate_fmu, native_surrogate_fmu)
    done = vesselfmu("campaign", spec, "-o", "two", "--workers", "2", cwd=folder)
    assert done.returncode == 0, done.stderr[-3000:]
    return folder, spec, done


def test_the_campaign_writes_one_table_heat_maps_and_a_report(flown):
    folder, _, done = flown
    out = folder / "two"
    assert {"results.parquet", "report.md", "report.json", ".vesselfmu-output.json",
            "heatmap_replay_final_position_error_per_length.png",
            "heatmap_replay_max_heading_error_deg.png"} <= {p.name for p in out.iterdir()}
    assert "Traceback" not in done.stderr and "campaign runs" in done.stderr
    rows = _rows(out)
    assert len(rows) == 4 and [r["fmu"] for r in rows] == ["py", "native"] * 2
    for column in ("key", "manoeuvre", "rudder_deg", "heading_deg", "side", "shaft_speed_rpm",
                   "depth_ratio", "initial_heading_deg", "fmu", "plant_first_overshoot",
                   "surrogate_first_overshoot", "error_first_overshoot",
                   "replay_psi_max_relative_error", "fraction_in_envelope", "failure",
                   "wall_seconds"):
        assert column in rows[0], column
    assert [r["initial_heading_deg"] for r in rows] == [0, 0, 90, 90]
    assert all(r["failure"] is None and r["wall_seconds"] > 0 for r in rows)
    document = json.loads((out / "report.json").read_text())
    assert document["runs"] == 2 and document["rows"] == 4 and document["failed_runs"] == []
    assert "| py | zigzag20_20 | 2 | 0 |" in (out / "report.md").read_text()


def test_the_campaign_computes_what_compare_computes(flown, tanker_fmu):
    """Each row holds the figures of a direct compare() of its scenario (same FMU files)."""
    folder, _, _ = flown
    rows = _rows(folder / "two")
    length = get_plant("tanker").default_parameters.length
    for row in rows[:2]:
        scenario = ZigZag(rudder=20.0, heading=20.0, side="starboard",
                          approach=Approach(shaft_speed=row["shaft_speed_rpm"]))
        direct, = compare(folder / "tanker.fmu", folder / f"{row['fmu']}.fmu",
                          [(None, scenario)], length, step=STEP,
                          channels=channels_of(get_plant("tanker")), progress=lambda _: None)
        for index in ("first_overshoot", "second_overshoot", "initial_turning_time"):
            assert row[f"plant_{index}"] == direct["plant"].metrics[index]
            assert row[f"surrogate_{index}"] == direct["surrogate"].metrics[index]
            assert row[f"error_{index}"] == direct["index_errors"][index]["error"]
        for channel, errors in direct["series_errors"].items():
            for field, value in errors.items():
                assert row[f"replay_{channel}_{field}"] == value, (channel, field)
        assert row["fraction_in_envelope"] == direct["fraction_in_envelope"]
    # On heading 90 deg the same zig-zag, turned: the same indices, a track rotated.
    for headed, level in zip(rows[2:], rows[:2]):
        assert headed["initial_heading_deg"] == 90.0 and level["initial_heading_deg"] == 0.0
        for index in ("first_overshoot", "second_overshoot", "initial_turning_time"):
            assert headed[f"plant_{index}"] == pytest.approx(level[f"plant_{index}"], rel=1e-9)
            assert headed[f"surrogate_{index}"] == pytest.approx(level[f"surrogate_{index}"],
                                                                 rel=1e-6)


def test_one_worker_gives_the_table_of_two_and_a_rerun_flies_nothing(flown):
    folder, spec, _ = flown
    done = cli("campaign", spec, "-o", "one", "--workers", "1", cwd=folder)
    assert done.returncode == 0, done.stderr[-3000:]
    one = _rows(folder / "one")
    assert _without_times(one) == _without_times(_rows(folder / "two"))
    again = cli("campaign", spec, "-o", "one", "--workers", "1", cwd=folder)
    assert again.returncode == 0 and "4 of 4 already in the table" in again.stderr
    assert _rows(folder / "one") == one  # nothing flown again: the same wall times


def test_an_interrupted_campaign_resumes_where_it_stopped(flown):
    """SIGTERM once a run is persisted: exit 143; started again it flies only the rest (the rows
    persisted before keep their wall times) and ends with the uninterrupted table. The runs
    step 0.1 s here (a second or so each), so that the signal lands before the last one ends."""
    folder, fast, _ = flown
    spec = folder / "slow.toml"
    spec.write_text(fast.read_text().replace("step = 1.0", "step = 0.1", 1))
    full = vesselfmu("campaign", spec, "-o", "slow", "--workers", "1", cwd=folder)
    assert full.returncode == 0, full.stderr[-3000:]
    process = subprocess.Popen([str(VESSELFMU), "campaign", str(spec), "-o", "cut",
                                "--workers", "1"], cwd=folder, stderr=subprocess.PIPE, text=True)
    parts = folder / "cut" / ".results.parquet.parts"
    deadline = time.monotonic() + 120
    while not (parts.is_dir() and any(parts.iterdir())) and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 143, stderr[-3000:]
    assert "Traceback" not in stderr and not (folder / "cut" / "report.md").exists()
    before = consolidate(folder / "cut" / "results.parquet").to_pylist()
    # The interruption is only tested if it kept some runs and lost others.
    assert before, "the signal landed before the first run was persisted"
    assert len(before) < 4, "the signal landed after the last run: nothing was interrupted"
    done = vesselfmu("campaign", spec, "-o", "cut", "--workers", "1", cwd=folder)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"{len(before)} of 4 already in the table" in done.stderr
    after = _rows(folder / "cut")
    assert _without_times(after) == _without_times(_rows(folder / "slow"))
    kept = {r["key"]: r["wall_seconds"] for r in before}
    assert {r["key"]: r["wall_seconds"] for r in after if r["key"] in kept} == kept


BAD_CAMPAIGNS = [
    ("colour = 1\n", "unknown key colour; allowed: step, fmus, matrix, runs"),
    ("[matrix]\nmanoeuvres = ['zigzag20_20']\nspeeds = [60]\n",
     "[matrix]: unknown key speeds; allowed: manoeuvres, shaft_speeds, depth_ratios, sides, "
     "initial_headings"),
    ("[matrix]\nmanoeuvres = ['figure8']\n", "unknown manoeuvre 'figure8'"),
    ("[matrix]\nmanoeuvres = ['turn40']\n", "beyond the plant's rudder_limit of 35 deg"),
    ("[matrix]\nmanoeuvres = ['turn35']\nshaft_speeds = [90]\n",
     "at most the plant's shaft_speed_limit of 80 rpm"),
    ("[matrix]\nmanoeuvres = ['turn35']\ndepth_ratios = [1.001]\n",
     "at or below the shallowest water the plant accepts"),
    ("[matrix]\nmanoeuvres = ['turn35']\ndepth_ratios = ['shallow']\n",
     "must be \"deep\" or a number h/T > 1"),
    ("[matrix]\nmanoeuvres = ['turn35']\nsides = ['left']\n",
     "must be one of starboard, port"),
    ("[matrix]\nmanoeuvres = ['turn35']\ninitial_headings = [true]\n",
     "initial_headings[0]: must be a finite number [deg]"),
    ("[[runs]]\nside = 'port'\n", "needs a manoeuvre"),
    ("[[runs]]\nmanoeuvre = 'turn35'\nrudder = 20\n", "[[runs]] entry 1: unknown key rudder"),
    ("step = 0\n[[runs]]\nmanoeuvre = 'turn35'\n", "must be > 0 s"),
    ("[matrix\n", "is not valid TOML"),
    ("", "has no runs: give a [matrix] table, [[runs]] entries, or both"),
]


@pytest.mark.parametrize("body, message", BAD_CAMPAIGNS)
def test_bad_campaign_files_exit_2_and_write_nothing(tanker_fmu, native_surrogate_fmu, tmp_path,
                                                     body, message):
    fmus = (f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = ['{native_surrogate_fmu}']\n"
            if "[fmus]" not in body else "")
    top, _, tables = body.partition("[")
    if "=" in top and not top.startswith("["):  # top-level keys go before the first table
        text = top + fmus + ("[" + tables if tables else "")
    else:
        text = fmus + body
    (tmp_path / "campaign.toml").write_text(text)
    done = cli("campaign", "campaign.toml", "-o", "out", cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


def test_bad_fmus_and_options_exit_2_and_write_nothing(tanker_fmu, native_surrogate_fmu,
                                                       tmp_path, monkeypatch):
    monkeypatch.setattr(engine, "SCHEDULER_TIMEOUT", "1s")  # no scheduler at the address below
    runs = "[[runs]]\nmanoeuvre = 'turn35'\n"
    cases = [
        (f"[fmus]\nplant = 'missing.fmu'\nsurrogates = ['{native_surrogate_fmu}']\n", (),
         f"[fmus] plant: FMU {tmp_path / 'missing.fmu'} does not exist"),
        (f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = ['{tanker_fmu}']\n", (),
         "[fmus] surrogates[0]: the second FMU must be a surrogate FMU"),
        (f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = []\n", (),
         "surrogates: must be a non-empty list"),
        (f"[fmus]\nplant = '{tanker_fmu}'\n"
         f"surrogates = ['{native_surrogate_fmu}', '{native_surrogate_fmu}']\n", (),
         "two surrogate FMUs are named tanker_lm_native"),
        (f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = ['{native_surrogate_fmu}']\n",
         ("--workers", "0"), "the number of workers must be an integer >= 1"),
        (f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = ['{native_surrogate_fmu}']\n",
         ("--workers", "2", "--scheduler", "tcp://127.0.0.1:1"), "not both"),
        (f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = ['{native_surrogate_fmu}']\n",
         ("--scheduler", "tcp://127.0.0.1:1"), "cannot reach the Dask scheduler at"),
    ]
    for fmus, options, message in cases:
        (tmp_path / "campaign.toml").write_text(fmus + runs)
        done = cli("campaign", "campaign.toml", "-o", "out", *options, cwd=tmp_path)
        assert done.returncode == 2 and message in done.stderr, (message, done.stderr)
        assert not (tmp_path / "out").exists()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    (tmp_path / "campaign.toml").write_text(
        f"[fmus]\nplant = '{tanker_fmu}'\nsurrogates = ['{native_surrogate_fmu}']\n" + runs)
    done = cli("campaign", "campaign.toml", "-o", "mine", cwd=tmp_path)
    assert done.returncode == 2 and "is not a vesselfmu campaign output folder" in done.stderr
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]
    # A campaign folder whose table was damaged: refused, the damaged table left as it was.
    (tmp_path / "ours").mkdir()
    (tmp_path / "ours" / ".vesselfmu-output.json").write_text(
        json.dumps({"kind": "campaign", "entries": ["results.parquet"]}))
    (tmp_path / "ours" / "results.parquet").write_bytes(b"not parquet")
    done = cli("campaign", "campaign.toml", "-o", "ours", "--workers", "1", cwd=tmp_path)
    assert done.returncode == 2 and "cannot read the results table" in done.stderr
    assert (tmp_path / "ours" / "results.parquet").read_bytes() == b"not parquet"
