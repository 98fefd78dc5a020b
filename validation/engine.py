"""Run many independent tasks on Dask and keep their results in one Parquet table, resumably.

:func:`run_table` runs ``function(task) -> list[dict]`` (rows of flat scalars) for each task not
yet in the table, on a Dask cluster of process workers (or in this process), and persists the
rows as tasks complete: the driver buffers finished rows and writes them as small Parquet part
files beside the table (``.<table name>.parts/``, each written to a temporary name and renamed),
at most about a second apart, so an interrupted run loses at most the last second's tasks. When
the run ends, and whenever one starts, the part files are consolidated into the table (written
atomically the same way). Every row carries the task's key in the column ``key``; a task whose
key already has rows in the table or its parts is not run again, which is what makes a campaign
resumable. A task that returns no rows is therefore run again next time.

Workers, not the driver, read the tasks' input files, so on a cluster (``scheduler``) the files
a task names must be reachable from every worker (a shared file system). The rows travel back
to the driver, which alone writes the table.

:func:`worker_cached` keeps one object per name per worker process (an extracted FMU with its
reused instance), so that a worker pays a set-up once, not per task. Those objects are closed
(their ``close()`` method) when the worker leaves the cluster or the run ends. They are not
shared between threads safely: the local cluster runs one thread per worker, and a cluster given
by ``scheduler`` must too (``dask worker --nthreads 1``).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import signal
import sys
import threading
import time
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from vesselfmu.plants import ConfigurationError

KEY = "key"
# Finished rows are written to a part file at most this far apart [s] (and when a run ends).
FLUSH_SECONDS = 1.0
# Tasks kept submitted per worker thread: enough to keep every worker busy while the driver
# persists results, few enough that a campaign of a million runs is not held in memory.
IN_FLIGHT_PER_THREAD = 4
SCALARS = (str, float, int, bool, type(None))
PLUGIN_NAME = "vesselfmu-worker-cache"

_CACHE: dict[str, object] = {}
_CACHE_LOCK = threading.RLock()


def worker_cached(name: str, factory):
    """A per-process cache (one object per name per worker process, e.g. an extracted FMU with one
    instance), created by factory() on first use."""
    with _CACHE_LOCK:
        if name not in _CACHE:
            _CACHE[name] = factory()
        return _CACHE[name]


def clear_worker_cache() -> None:
    """Close (``close()``, where an object has it) and forget every object of this process's
    :func:`worker_cached` cache."""
    with _CACHE_LOCK:
        objects = list(_CACHE.values())
        _CACHE.clear()
    for value in objects:
        with contextlib.suppress(Exception):
            getattr(value, "close", lambda: None)()


def machine_workers() -> int:
    """The cores this process may run on: the default number of local workers."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def check_execution(workers: int | None, scheduler: str | None) -> None:
    """ConfigurationError unless ``workers`` (None, or an integer >= 1) and ``scheduler`` (None,
    or an address) make one way to run."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigurationError(f"workers must be an integer >= 1 (1: in this process), got "
                                 f"{workers!r}")
    if scheduler is not None and workers is not None:
        raise ConfigurationError("give either a number of local workers or the address of an "
                                 "existing Dask scheduler, not both (the cluster at the "
                                 "address has its own workers)")
    if scheduler is not None and not (isinstance(scheduler, str) and scheduler.strip()):
        raise ConfigurationError(f"scheduler must be an address such as tcp://host:8786, got "
                                 f"{scheduler!r}")


SCHEDULER_TIMEOUT = "10s"  # to reach a scheduler given by address


def reach_scheduler(scheduler: str) -> None:
    """ConfigurationError unless the Dask scheduler at ``scheduler`` answers (a check to make
    before writing anything, so that a wrong address writes nothing)."""
    from distributed import Client

    try:
        Client(scheduler, timeout=SCHEDULER_TIMEOUT).close()
    except (OSError, ValueError, TypeError) as error:
        raise ConfigurationError(f"cannot reach the Dask scheduler at {scheduler}: "
                                 f"{error}") from None


# ------------------------------------------------------------------ the table on disk
def parts_folder(table: Path) -> Path:
    """Where the part files of ``table`` wait to be consolidated."""
    return table.with_name(f".{table.name}.parts")


def _write_atomically(data: pa.Table, path: Path) -> None:
    temporary = path.with_name(f".{path.name}.{uuid.uuid4().hex}.partial")
    try:
        pq.write_table(data, temporary)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise


def _concatenated(tables: list[pa.Table]) -> pa.Table | None:
    """One table of ``tables`` (columns missing in some filled with nulls, ints widened to
    floats where another part has floats), the rows of a key taken from the first table that
    has it (a part consolidated before an interruption may be read twice)."""
    seen: set[str] = set()
    kept = []
    for part in tables:
        keys = part.column(KEY)
        fresh = pc.invert(pc.is_in(keys, value_set=pa.array(sorted(seen), pa.string())))
        kept.append(part.filter(fresh))
        seen.update(keys.to_pylist())
    if not kept:
        return None
    return pa.concat_tables(kept, promote_options="permissive")


def _read(path: Path) -> pa.Table:
    try:
        data = pq.read_table(path)
    except (pa.ArrowException, OSError) as error:
        raise ConfigurationError(f"cannot read the results table {path} ({error}); move it "
                                 "away to start afresh") from None
    if KEY not in data.column_names:
        raise ConfigurationError(f"{path} is not a results table of this engine (it has no "
                                 f"{KEY!r} column); move it away to start afresh")
    return data


def finished_keys(table: Path) -> set[str]:
    """The task keys already in the table at ``table`` and its waiting part files (read without
    merging them: what a run started now would skip)."""
    table = Path(table)
    sources = ([table] if table.exists() else []) + sorted(
        parts_folder(table).glob("part-*.parquet"))
    keys: set[str] = set()
    for source in sources:
        keys.update(pq.read_table(source, columns=[KEY]).column(KEY).to_pylist())
    return keys


def consolidate(table: Path) -> pa.Table | None:
    """The table at ``table`` with its waiting part files merged in (written back, parts
    removed); None when there is neither."""
    table = Path(table)
    parts = sorted(parts_folder(table).glob("part-*.parquet"))
    sources = ([_read(table)] if table.exists() else []) + [_read(p) for p in parts]
    merged = _concatenated(sources)
    if parts:
        _write_atomically(merged, table)
        for part in parts:
            part.unlink()
    with contextlib.suppress(OSError):
        parts_folder(table).rmdir()
    return merged


def _scalar(key: str, column: str, value):
    if hasattr(value, "item") and not isinstance(value, SCALARS):  # a numpy scalar
        value = value.item()
    if not isinstance(value, SCALARS):
        raise TypeError(f"task {key}: column {column!r} holds a {type(value).__name__}; rows "
                        "hold flat scalars only (str, float, int, bool, None)")
    return value


def _checked_rows(key: str, rows) -> list[dict]:
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise TypeError(f"task {key}: the function must return a list of dicts (rows), got "
                        f"{type(rows).__name__}")
    checked = []
    for row in rows:
        if KEY in row:
            raise TypeError(f"task {key}: a row may not set the column {KEY!r} (the engine "
                            "adds the task's key)")
        checked.append({KEY: key, **{str(c): _scalar(key, c, v) for c, v in row.items()}})
    return checked


class _PartWriter:
    """Buffers finished rows and writes them as part files, at most FLUSH_SECONDS apart."""

    def __init__(self, table: Path):
        self.folder = parts_folder(table)
        self.rows: list[dict] = []
        self.written = time.monotonic()
        self.serial = 0

    def add(self, rows: list[dict]) -> None:
        self.rows += rows
        if time.monotonic() - self.written >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        if self.rows:
            self.folder.mkdir(exist_ok=True)
            self.serial += 1
            name = f"part-{time.time_ns():020d}-{os.getpid()}-{self.serial:06d}.parquet"
            _write_atomically(pa.Table.from_pylist(self.rows), self.folder / name)
            self.rows = []
        self.written = time.monotonic()


def _ordered(data: pa.Table | None, keys: list[str]) -> pa.Table:
    """The rows of ``data`` whose key is among ``keys``, in the order of ``keys`` (a task's
    rows in the order its function returned them)."""
    if data is None:
        return pa.table({KEY: pa.array([], pa.string())})
    position = {key: index for index, key in enumerate(keys)}
    order = [position.get(key, -1) for key in data.column(KEY).to_pylist()]
    data = data.append_column("__order", pa.array(order, pa.int64()))
    data = data.append_column("__row", pa.array(range(len(order)), pa.int64()))
    data = data.filter(pc.greater_equal(data.column("__order"), 0))
    data = data.sort_by([("__order", "ascending"), ("__row", "ascending")])
    return data.drop_columns(["__order", "__row"])


# ------------------------------------------------------------------ progress
class _Progress:
    """A progress bar over tasks on standard error: tqdm's bar on a terminal, else one line of
    the same figures per tenth of the tasks (logs stay readable)."""

    def __init__(self, label: str, total: int, done: int):
        from tqdm import tqdm

        self.label, self.total, self.done, self.initial = label, total, done, done
        self.started = time.monotonic()
        self.interactive = sys.stderr.isatty()
        self.tenth = -1
        self.bar = (tqdm(total=total, initial=done, desc=label, file=sys.stderr, unit="task",
                         dynamic_ncols=True) if self.interactive else None)
        self._format = tqdm.format_meter
        if done:
            print(f"{label}: {done} of {total} already in the table", file=sys.stderr,
                  flush=True)

    def update(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
            return
        tenth = math.floor(10 * self.done / self.total) if self.total else 10
        if tenth > self.tenth or self.done == self.total:
            self.tenth = tenth
            print(self._format(self.done, self.total, time.monotonic() - self.started,
                               prefix=self.label, unit="task", initial=self.initial),
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------ execution
def _in_process(function, tasks: dict):
    try:
        for key, task in tasks.items():
            yield key, function(task)
    finally:
        clear_worker_cache()


def _cache_cleanup():
    """A Dask worker plugin that closes the worker's cached objects when it leaves (made here:
    distributed is imported only when a run uses Dask; cloudpickle sends the class by value)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class CacheCleanup(WorkerPlugin):
        def teardown(self, worker):
            clear_worker_cache()

    return CacheCleanup()


def dask_setup(worker) -> None:
    """Run by Dask in each local worker process as it starts (this module is the workers'
    preload): Ctrl-C reaches the whole process group, and the command stops its workers
    itself, so a worker ignores SIGINT (it would die with a traceback of its own)."""
    with contextlib.suppress(ValueError):  # not the main thread: nothing to do
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _signals_deferred():
    """SIGINT and SIGTERM that arrive inside the block are delivered when it ends (to the
    handlers in place before it), so that the block is never cut short: blocking them in this
    thread would not do, another thread of the process would take them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    wanted = (signal.SIGINT, signal.SIGTERM)
    previous = {signum: signal.signal(signum, lambda number, _frame: received.append(number))
                for signum in wanted}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(received):
            signal.raise_signal(signum)


def _start_method() -> str:
    """How local workers are started: forked from a fork server where the platform has one
    (Dask preloads its own imports there, which makes a worker quick to start), else spawned."""
    import multiprocessing

    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


@contextlib.contextmanager
def _main_script_not_rerun():
    """While local workers start, the main module reads as if it had been run as a module named
    __main__, which multiprocessing does not run again in a new process: otherwise each worker
    would run the main script itself (the vesselfmu command imports torch, which no task needs;
    a script without a __main__ guard would start its work again). Tasks need nothing of the
    main module: functions defined there travel pickled by value."""
    import importlib.machinery

    main = sys.modules.get("__main__")
    if main is None or getattr(getattr(main, "__spec__", None), "name", None) is not None:
        yield
        return
    saved = main.__spec__
    main.__spec__ = importlib.machinery.ModuleSpec("__main__", None)
    try:
        yield
    finally:
        main.__spec__ = saved


@contextlib.contextmanager
def _local_cluster(workers: int | None):
    """A LocalCluster of ``workers`` single-threaded process workers (None: one per core).

    No dashboard, and the scheduler's own HTTP endpoint on a free port: several campaigns (and
    test processes) may run side by side. Dask's own log records are not ours to show, errors
    included (a worker stopped mid-task by an interruption; a heartbeat that an overloaded
    machine delays past its timeout, logged with a traceback): a task's failure reaches the
    campaign through its future. SIGINT and SIGTERM wait until the cluster has
    started and until it has stopped (a few seconds): interrupted half way, its worker processes
    would be left to die with their resources unreleased."""
    import dask
    from distributed import LocalCluster

    cluster = None
    with _main_script_not_rerun():  # for workers restarted later too
        try:
            with (dask.config.set({"distributed.worker.multiprocessing-method":
                                   _start_method()}),
                  _signals_deferred()):  # a signal held here arrives once ``cluster`` is set
                cluster = LocalCluster(n_workers=workers or machine_workers(),
                                       threads_per_worker=1, processes=True,
                                       dashboard_address=None,
                                       scheduler_kwargs={"dashboard_address": ":0"},
                                       silence_logs=logging.CRITICAL, preload=[__name__])
            yield cluster
        finally:
            if cluster is not None:
                with _signals_deferred():
                    cluster.close()


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None):
    """A Dask client of a local cluster (``scheduler`` None) or of the cluster at
    ``scheduler``, with the workers' caches closed when it is done."""
    from distributed import Client

    with contextlib.ExitStack() as stack:
        cluster = stack.enter_context(_local_cluster(workers)) if scheduler is None else None
        try:
            client = (Client(cluster) if cluster is not None
                      else Client(scheduler, timeout=SCHEDULER_TIMEOUT))
        except (OSError, ValueError, TypeError) as error:
            raise ConfigurationError(f"cannot reach the Dask scheduler at {scheduler}: "
                                     f"{error}") from None
        try:
            threads = client.nthreads()
            crowded = sorted(address for address, count in threads.items() if count > 1)
            if crowded:
                raise ConfigurationError(
                    f"the Dask workers {', '.join(crowded)} run several threads; tasks keep one "
                    "reused FMU instance per worker process, which threads may not share: "
                    "start the workers with one thread each (dask worker --nthreads 1)")
            client.register_plugin(_cache_cleanup(), name=PLUGIN_NAME)
            yield client
        finally:
            with _signals_deferred():
                with contextlib.suppress(Exception):
                    if cluster is None:
                        client.unregister_worker_plugin(PLUGIN_NAME)  # closes the caches
                client.close()


def _apply(pickled_function: bytes, task):
    """On a worker: the task's rows. The function travels pickled by the driver, so that one
    a worker cannot load fails as its task (an error here) instead of stalling the run."""
    import cloudpickle

    return cloudpickle.loads(pickled_function)(task)


def _on_dask(function, tasks: dict, workers: int | None, scheduler: str | None):
    import cloudpickle
    from distributed import as_completed

    pickled = cloudpickle.dumps(function)

    with _client(workers, scheduler) as client:
        threads = max(1, sum(client.nthreads().values()))
        window = max(16, IN_FLIGHT_PER_THREAD * threads)
        pending = iter(tasks.items())
        token = uuid.uuid4().hex[:12]
        keys = {}
        serial = itertools.count()

        def submit(count: int) -> list:
            futures = []
            for key, task in pending:
                future = client.submit(_apply, pickled, task,
                                       key=f"task-{token}-{next(serial)}", pure=False)
                keys[future.key] = key
                futures.append(future)
                if len(futures) == count:
                    break
            return futures

        running = as_completed(submit(window))
        try:
            for future in running:
                key = keys.pop(future.key)
                try:
                    rows = future.result()
                except Exception as error:
                    error.add_note(f"(in task {key})")
                    raise
                finally:
                    future.release()
                for more in submit(1):
                    running.add(more)
                yield key, rows
        finally:
            running.clear()


def run_table(function, tasks: dict[str, object], table: Path, workers: int | None = None,
              scheduler: str | None = None, label: str = "runs") -> pa.Table:
    """Run function(task) -> list[dict] (rows of flat scalars: str, float, int, bool, None) for each
    task not already in the Parquet table at `table` (column "key" = the task's key), on Dask
    (workers=None: LocalCluster sized to the machine; workers=1: in-process; scheduler: an
    address of an existing cluster); persists rows as tasks complete, shows a progress bar
    labelled `label`, returns the whole table (old and new rows) sorted by task key order.
    The engine adds the "key" column itself.

    The returned table holds the rows of the keys of ``tasks``; rows of other keys stay in the
    file (never deleted) but are not returned. An exception in a task ends the run (after the
    finished rows are persisted) and is raised here with the task's key in a note.
    """
    check_execution(workers, scheduler)
    table = Path(table)
    keys = [str(key) for key in tasks]
    if len(set(keys)) != len(keys):
        raise ConfigurationError("task keys must be unique as strings")
    if not table.parent.is_dir():
        raise ConfigurationError(f"cannot write the table {table}: folder {table.parent} does "
                                 "not exist")
    existing = consolidate(table)
    finished = set(existing.column(KEY).to_pylist()) if existing is not None else set()
    pending = {str(key): task for key, task in tasks.items() if str(key) not in finished}
    progress = _Progress(label, len(keys), len(keys) - len(pending))
    writer = _PartWriter(table)
    try:
        if pending:
            results = (_in_process(function, pending) if workers == 1 and scheduler is None
                       else _on_dask(function, pending, workers, scheduler))
            try:
                for key, rows in results:
                    writer.add(_checked_rows(key, rows))
                    progress.update()
            finally:
                results.close()
    finally:
        writer.flush()
        progress.close()
    return _ordered(consolidate(table), keys)
