"""Throughput of `vesselfmu campaign` on the engine: a 500-run matrix with 1 and 2 workers.

    python -m benchmarks.bench_campaign [--workers 1 2] [--repeats 2] [--step 1.0]
                                        [--samples 3000]
                                        [--output benchmarks/results/campaign.json]

The matrix: zig-zags 10/10 and 20/20 x 5 approach shaft speeds (50-80 rpm) x 5 depths (deep,
h/T 3, 2, 1.5, 1.2) x both sides x 5 initial headings = 500 runs of the tanker's plant FMU
against one native surrogate FMU (abkowitz trained on ``--samples`` samples of the ``random``
recipe), at a communication step of ``--step`` seconds (short runs: the engine's cost is what
is measured, not the FMUs'). Each worker count flies the whole campaign into a fresh folder
through :func:`vesselfmu.pipelines.campaign_job.run_campaign` (1 worker: in this process, no
Dask; more: a local Dask cluster of process workers, one thread each).

Per worker count: runs per second over the whole engine run (cluster start included), the
speed-up against 1 worker, and the per-run overhead: the worker-seconds the engine spent per run
beyond the flight itself, (workers x engine wall time - sum of the runs' own wall_seconds) / runs,
which holds the cluster's start and stop, shipping tasks and rows, and persisting the table.
The cluster start is also timed alone. The tables of every worker count are checked to be the
same row for row (but for wall_seconds). The worker counts take turns, ``--repeats`` times, and
the table shows each one's fastest campaign: other processes on the machine only ever slow a
campaign down (the load average before each campaign is recorded with it).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.pipelines.campaign_job import TABLE, run_campaign
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation import engine

from benchmarks.results_file import record_output, write_results

MATRIX = {"manoeuvres": ["zigzag10_10", "zigzag20_20"], "shaft_speeds": [50, 57.5, 65, 72.5, 80],
          "depth_ratios": ["deep", 3.0, 2.0, 1.5, 1.2], "sides": ["starboard", "port"],
          "initial_headings": [0, 45, 90, 180, 270]}


def campaign_text(step: float) -> str:
    lines = [f"step = {step!r}", "", "[fmus]", 'plant = "tanker.fmu"',
             'surrogates = ["tanker_abkowitz.fmu"]', "", "[matrix]"]
    lines += [f"{name} = {values!r}".replace("'", '"') for name, values in MATRIX.items()]
    return "\n".join(lines) + "\n"


def cluster_start_seconds(workers: int) -> float:
    """Start and stop of the engine's local cluster with ``workers`` workers, alone."""
    started = time.perf_counter()
    with engine._client(workers, None):
        pass
    return time.perf_counter() - started


def fly(spec: Path, workers: int, repeat: int) -> dict:
    output = spec.parent / f"out_{workers}_{repeat}"
    load = os.getloadavg()[0]
    started = time.perf_counter()
    document = run_campaign(spec, output, workers=workers, progress=lambda text: None)
    total = time.perf_counter() - started
    table = pq.read_table(output / TABLE)
    flights = sum(table.column("wall_seconds").to_pylist())
    runs = table.num_rows
    elapsed = document["execution"]["wall_time_s"]
    return {"workers": workers, "runs": runs, "engine_wall_s": elapsed,
            "report_s": total - elapsed, "flight_s_sum": flights,
            "runs_per_s": runs / elapsed,
            "overhead_per_run_s": (workers * elapsed - flights) / runs,
            "flight_per_run_s": flights / runs,
            "failures": len(document["failed_runs"]), "load_average_before": load,
            "repeat": repeat, "table": output / TABLE}


def main(argv=None) -> int:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--step", type=float, default=1.0)
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--output", default="benchmarks/results/campaign.json")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as scratch:
        folder = Path(scratch)
        build_plant_fmu("tanker", folder / "tanker.fmu")
        trained = train_surrogate("abkowitz", make_dataset("random", samples=args.samples))
        save(trained, folder / "tanker_abkowitz.onnx")
        build_surrogate_fmu(folder / "tanker_abkowitz.onnx", folder / "tanker_abkowitz.fmu",
                            native=True)
        spec = folder / "campaign.toml"
        spec.write_text(campaign_text(args.step))
        starts = {w: cluster_start_seconds(w) for w in args.workers if w > 1}
        flown = []
        for repeat in range(1, args.repeats + 1):
            for workers in args.workers:
                print(f"  {workers} worker{'s' if workers > 1 else ''}, campaign {repeat} of "
                      f"{args.repeats} ...", flush=True)
                flown.append(fly(spec, workers, repeat))
        tables = [pq.read_table(r.pop("table")).drop_columns(["wall_seconds"]) for r in flown]
        identical = all(t.equals(tables[0]) for t in tables[1:])
    load_after = os.getloadavg()
    rows = [max((r for r in flown if r["workers"] == w), key=lambda r: r["runs_per_s"])
            for w in args.workers]
    base = rows[0]["runs_per_s"]
    print(f"\n{rows[0]['runs']} runs (tanker plant FMU against a native abkowitz surrogate, "
          f"step {args.step:g} s) on {platform.processor() or platform.machine()}, "
          f"{engine.machine_workers()} cores; load average before {load_before[0]:.2f}, "
          f"after {load_after[0]:.2f}\n")
    print(f"fastest of {args.repeats} campaigns per worker count:\n")
    print("| workers | engine wall [s] | runs/s | speed-up | flight per run [s] | "
          "overhead per run [s] | cluster start [s] | report [s] | failures | load before |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        start = starts.get(r["workers"])
        print(f"| {r['workers']} | {r['engine_wall_s']:.1f} | {r['runs_per_s']:.3f} | "
              f"{r['runs_per_s'] / base:.2f} | {r['flight_per_run_s']:.3f} | "
              f"{r['overhead_per_run_s']:.4f} | {'n/a' if start is None else f'{start:.1f}'} | "
              f"{r['report_s']:.1f} | {r['failures']} | {r['load_average_before']:.2f} |")
    print("\nevery campaign: " + ", ".join(
        f"{r['workers']} w #{r['repeat']} {r['runs_per_s']:.3f} runs/s (load "
        f"{r['load_average_before']:.2f})" for r in flown))
    print(f"\ntables identical row for row (wall_seconds aside): {identical}")
    write_results({"step_s": args.step, "samples": args.samples, "matrix": MATRIX,
                   "cores": engine.machine_workers(), "load_average_before": load_before,
                   "load_average_after": load_after, "cluster_start_s": starts,
                   "tables_identical": identical,
                   "results": [{**r, "speed_up": r["runs_per_s"] / base} for r in rows],
                   "campaigns": flown},
                  args.output)
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
