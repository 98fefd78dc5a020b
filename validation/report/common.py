"""What every report shares: strict JSON, number formatting, the plot backend and the
turning-circle plot used by ships and by craft steered by thrust.

Report writers take a folder (the caller makes it atomic) and the results of
:func:`vesselfmu.validation.campaign.fly` or :func:`vesselfmu.validation.comparison.compare`;
they write PNG plots there and return JSON documents and Markdown text, which the pipeline
writes once.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

SIDE_STYLE = {"starboard": "tab:green", "port": "tab:red"}


def side_of(result) -> str:
    return getattr(result.scenario, "side", "")


def fmt(value, digits: int = 2) -> str:
    """``value`` with ``digits`` decimals; a non-zero value that these would round to zero
    with two significant digits instead (a surrogate's error of 3e-05 % is not no error)."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "pass" if value else "FAIL"
    if value != 0 and abs(value) < 0.5 * 10.0 ** -digits:
        return f"{value:.1e}"
    return f"{value:.{digits}f}"


# Relative errors beyond this [percent] say only that the surrogate is far off: printed as such.
PERCENT_CEILING = 1000.0


def fmt_percent(value, digits: int = 2) -> str:
    """A relative error in percent; beyond :data:`PERCENT_CEILING` (either sign) "> 1000 %"."""
    if value is not None and not isinstance(value, bool) and math.isfinite(value) \
            and abs(value) > PERCENT_CEILING:
        return f"{'> ' if value > 0 else '< -'}{PERCENT_CEILING:.0f}"
    if value is not None and not math.isfinite(value):
        return "n/a"
    return fmt(value, digits)


def strict(value):
    """``value`` with numpy scalars as Python numbers and non-finite floats as None (null)."""
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def json_text(document) -> str:
    """Strict JSON (RFC 8259: no NaN or Infinity tokens; a diverged run's errors become null)."""
    return json.dumps(strict(document), indent=2, allow_nan=False)


def depth_labels(results) -> list[str]:
    labels = []
    for result in results:
        if result.depth_label not in labels:
            labels.append(result.depth_label)
    return labels


def save(figure, path: Path, dpi: int = 100) -> str:
    figure.tight_layout()
    figure.savefig(path, dpi=dpi)
    plt.close(figure)
    return path.name


def track_axes(axis, title: str, legend_size: float) -> None:
    """Title, labels in ship lengths, equal scales, grid and legend of a track plot."""
    axis.set_title(title)
    axis.set_xlabel("east / L")
    axis.set_ylabel("north / L")
    axis.set_aspect("equal", adjustable="datalim")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=legend_size)


def plot_turning_tracks(results, path: Path, length: float) -> bool:
    """Midship tracks of the turning circles in ship lengths, one panel per water depth."""
    turns = [r for r in results if r.scenario.kind == "turning_circle"]
    if not turns:
        return False
    labels = depth_labels(turns)
    figure, axes = plt.subplots(1, len(labels), figsize=(5 * len(labels), 5), squeeze=False)
    for axis, label in zip(axes[0], labels):
        for r in (r for r in turns if r.depth_label == label):
            s = r.series
            axis.plot(s["y"] / length, s["x"] / length, color=SIDE_STYLE.get(side_of(r)),
                      label=r.scenario.name)
            tactical = r.metrics["tactical_diameter_per_length"]
            if tactical is not None:
                axis.axvline(tactical * r.scenario.side_sign,
                             color=SIDE_STYLE.get(side_of(r)), linestyle=":", linewidth=0.8)
        track_axes(axis, f"turning circles, {label}", 8)
    save(figure, path, dpi=110)
    return True
