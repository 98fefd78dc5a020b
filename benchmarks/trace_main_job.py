"""How the main job walks through the package: module entries, re-entries and plant look-ups.

    python -m benchmarks.trace_main_job [--plant tanker] [--full]
                                        [--output benchmarks/results/trace_main_job.json]

Runs the main job (the quick one unless --full) under a profile hook that sees every Python
call whose caller and callee both lie in vesselfmu's own modules (the code vendored into FMUs,
run by pythonfmu in this process, is left out), and reports:

* the modules entered and the module edges (caller module -> callee module) the walk takes,
  each with the number of calls along it (inner loops, such as a plant's derivatives calling its
  actuator model, count once per call);
* re-entries: edges into a module that is already on the call stack below the caller (the walk
  returns to a module it has left, through a module that called back into it);
* plant look-ups: calls of the plant registry's look-up function (``get_plant``).

Written for the architecture notes of the tidy-up issue: the same command before and after a
restructuring shows whether the walk became simpler.
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
from pathlib import Path

from benchmarks.results_file import record_output, write_results

PACKAGES = ("plants", "surrogates", "fmu_build", "validation", "vesselfmu")


def _ours(module: str | None) -> bool:
    return bool(module) and module.split(".")[0] in PACKAGES


class Walk:
    """The profile hook: a module stack of our frames and the counters."""

    def __init__(self):
        self.edges = collections.Counter()
        self.reentries = collections.Counter()
        self.lookups = 0
        self.stack: list[str] = []

    def __call__(self, frame, event, _argument):
        if event not in ("call", "return"):
            return
        module = frame.f_globals.get("__name__")
        if not _ours(module):
            return
        if event == "return":
            if self.stack:
                self.stack.pop()
            return
        caller = self.stack[-1] if self.stack else None
        if caller is not None and module != caller:
            self.edges[f"{caller} -> {module}"] += 1
            if module in self.stack[:-1]:
                self.reentries[f"{caller} -> {module}"] += 1
        if frame.f_code.co_name == "get_plant":
            self.lookups += 1
        self.stack.append(module)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", default="tanker")
    parser.add_argument("--full", action="store_true", help="the full job, not --quick")
    parser.add_argument("--output", default="benchmarks/results/trace_main_job.json")
    options = parser.parse_args(argv)
    record_output()
    try:
        from vesselfmu.pipelines.main_job import run_main_job
    except ImportError:  # the layout before the vesselfmu namespace
        from validation.main_job import run_main_job
    walk = Walk()
    with tempfile.TemporaryDirectory(prefix="vesselfmu-trace-") as folder:
        sys.setprofile(walk)
        try:
            run_main_job(options.plant, Path(folder) / "out", quick=not options.full,
                         progress=lambda _text: None)
        finally:
            sys.setprofile(None)
    entered = sorted({edge.split(" -> ")[1] for edge in walk.edges})
    result = {"plant": options.plant, "quick": not options.full,
              "modules_entered": len(entered), "module_edges": len(walk.edges),
              "reentry_edges": len(walk.reentries), "get_plant_calls": walk.lookups,
              "modules": entered, "edges": dict(sorted(walk.edges.items())),
              "reentries": dict(sorted(walk.reentries.items()))}
    print(f"{len(entered)} modules entered along {len(walk.edges)} module edges; "
          f"{len(walk.reentries)} edges re-enter a module on the stack; "
          f"{walk.lookups} get_plant calls")
    for edge, count in sorted(walk.reentries.items()):
        print(f"  re-entry  {edge}  ({count} calls)")
    write_results(result, options.output)
    return result


if __name__ == "__main__":
    main()
