"""Wall time of the main job, full and quick, through the `vesselfmu` command a user runs.

    python -m benchmarks.bench_main_job [--plant tanker] [--repeats 1]
                                        [--output benchmarks/results/main_job.json]

The test suite runs only `vesselfmu run --quick` (tests/test_main_job.py); the full job is
timed here, with the time of each phase (from the progress lines on standard error: building and
flying the plant FMU, training and co-simulating each surrogate, the PMM job), so that a slower
machine or a slower release shows where the time went.
"""

from __future__ import annotations

import argparse
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.results_file import record_output, write_results

VESSELFMU = Path(sys.executable).parent / "vesselfmu"
# Progress lines that open a phase (the rest of a phase's lines are its per-run lines).
PHASE = re.compile(r"^(building |flying |training |co-simulating |PMM: )")


def timed_run(plant: str, quick: bool) -> dict:
    """One `vesselfmu run` in a fresh folder: wall time and the seconds of each phase."""
    folder = Path(tempfile.mkdtemp(prefix="vesselfmu-bench-"))
    command = [str(VESSELFMU), "run", "--plant", plant, "-o", str(folder / "out")]
    command += ["--quick"] if quick else []
    started = time.perf_counter()
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                               text=True)
    phases, current, opened = [], None, started
    for line in process.stderr:
        if PHASE.match(line):
            now = time.perf_counter()
            if current:
                phases.append({"phase": current, "seconds": now - opened})
            current, opened = line.strip(), now
    process.wait()
    wall = time.perf_counter() - started
    if current:
        phases.append({"phase": current, "seconds": started + wall - opened})
    shutil.rmtree(folder, ignore_errors=True)
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} exited {process.returncode}")
    return {"quick": quick, "wall_time_s": wall, "phases": phases}


def main(argv=None) -> dict:
    record_output()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", default="tanker")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--output", default=str(Path(__file__).with_name("results")
                                                / "main_job.json"))
    options = parser.parse_args(argv)
    runs = [timed_run(options.plant, quick) for quick in (False, True)
            for _ in range(options.repeats)]
    for run in runs:
        print(f"vesselfmu run {'--quick ' if run['quick'] else ''}--plant {options.plant}: "
              f"{run['wall_time_s']:.1f} s")
        for phase in run["phases"]:
            print(f"    {phase['seconds']:7.1f} s  {phase['phase']}")
    results = {"plant": options.plant, "machine": platform.platform(),
               "processor": platform.processor(), "runs": runs}
    write_results(results, options.output)
    return results


if __name__ == "__main__":
    main()
