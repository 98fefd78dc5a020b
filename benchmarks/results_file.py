"""Where the benchmarks write their JSON (benchmarks/results/, git-ignored)."""

from __future__ import annotations

import json
from pathlib import Path


def write_results(results: dict, path) -> Path:
    """Write ``results`` as indented JSON to ``path`` (folders created) and say so."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2, default=float))
    print(f"written {path}")
    return path
