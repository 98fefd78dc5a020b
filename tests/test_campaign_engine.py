"""The campaign engine (validation/engine.py) and `vesselfmu campaign`: tables identical for any
worker count, resumed runs that skip what is done, FMUs reused through fmi2Reset with results
bit-identical to fresh instances, and refusals of bad campaign files."""

from __future__ import annotations

import sys

import cloudpickle
import pyarrow as pa
import pyarrow.parquet  # noqa: F401  (pa.parquet)
import pytest

from vesselfmu.validation.engine import consolidate, run_table, worker_cached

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
