"""Where the benchmarks write what they measured: ``benchmarks/results/<name>.json`` (every
figure) and ``benchmarks/RESULTS.md`` (each benchmark's printed tables, with the command, the
date and the machine), both committed, so that figures live here and not in docstrings.

A benchmark calls :func:`record_output` when it starts; from then on what it prints is kept, and
:func:`write_results` writes the JSON, keeps the printed text beside it (``<name>.md``) and
writes RESULTS.md anew from every benchmark's text.
"""

from __future__ import annotations

import datetime
import io
import json
import platform
import re
import sys
from pathlib import Path

RESULTS = Path(__file__).with_name("results")
SUMMARY = Path(__file__).with_name("RESULTS.md")


class _Tee(io.TextIOBase):
    """Standard output that also keeps what passes through it."""

    def __init__(self, stream):
        self.stream, self.kept = stream, io.StringIO()

    def write(self, text):
        self.kept.write(text)
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()


def record_output() -> None:
    """Keep what this benchmark prints from now on, for RESULTS.md."""
    if not isinstance(sys.stdout, _Tee):
        sys.stdout = _Tee(sys.stdout)


def _command() -> str:
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    name = spec.name if spec else Path(sys.argv[0]).stem
    return " ".join(["python -m", name, *sys.argv[1:]])


# Lines fmpy's logger prints for the FMUs' own messages ("[WARNING] ..."): not the benchmark's.
_FMU_LOG = re.compile(r"^\[(OK|WARNING|DISCARD|ERROR|FATAL|PENDING)\] ")


def _without_fmu_log(text: str) -> str:
    return "".join(line for line in text.splitlines(keepends=True) if not _FMU_LOG.match(line))


def write_results(results: dict, path) -> Path:
    """Write ``results`` as indented JSON to ``path`` (folders created) and say so; for a file
    in benchmarks/results/, keep what was printed beside it and rewrite RESULTS.md."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2, default=float))
    if isinstance(sys.stdout, _Tee) and path.resolve().parent == RESULTS.resolve():
        printed = _without_fmu_log(sys.stdout.kept.getvalue()).rstrip()
        sys.stdout = sys.stdout.stream
        stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
        path.with_suffix(".md").write_text(
            f"## {path.stem}\n\n`{_command()}`, {stamp}, {platform.platform()}, "
            f"{platform.processor() or platform.machine()}; every figure in "
            f"`benchmarks/results/{path.name}`.\n\n```text\n{printed}\n```\n")
        write_summary()
    print(f"written {path}")
    return path


def write_summary() -> Path:
    """benchmarks/RESULTS.md from every benchmark's kept output (results/*.md)."""
    sections = [p.read_text() for p in sorted(RESULTS.glob("*.md"))]
    SUMMARY.write_text("# Benchmark results\n\nWritten by the scripts in this folder "
                       "(`benchmarks/results_file.py`): each section is what one benchmark "
                       "printed, with its command, date and machine. Run a script again to "
                       "replace its section.\n\n" + "\n".join(sections))
    return SUMMARY
