"""The report of a campaign (`vesselfmu campaign`): heat maps of the surrogates' errors over the
matrix, a Markdown summary and a JSON document, from the campaign's results table.

Each heat map shows one error measure over approach shaft speed (columns) and water depth
(rows), one panel per surrogate FMU (rows of panels) and manoeuvre (columns of panels); a cell
is the worst value over the runs it holds (both sides, every initial heading), so a cell that
looks good is good for all of them. "div" marks a cell where a replay diverged (the error is
unbounded there).
"""

from __future__ import annotations

import math
import statistics
import textwrap
from pathlib import Path

from .common import fmt, plt

# (column of the results table, what it is): the error measures summed up and plotted.
MEASURES = (
    ("replay_final_position_error_per_length",
     "replay: position error at the end of the run [ship lengths]"),
    ("replay_max_heading_error_deg", "replay: largest heading error [deg]"),
    ("primary_index_error_percent",
     "closed loop: |relative error| of the tactical diameter (turns) or first overshoot "
     "(zig-zags) [%]"),
)


def _depth_order(label: str) -> tuple:
    """Deep water first, then by decreasing h/T."""
    return (0, 0.0) if label == "deep" else (1, -float(label.split("=")[1]))


def _worst(values) -> float | None:
    """The largest of ``values`` (None where there is no value; +inf for a divergence)."""
    present = [v for v in values if v is not None and not math.isnan(v)]
    return max(present) if present else None


def _median(values) -> float | None:
    present = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(present) if present else None


def _grouped(rows, *columns) -> dict:
    groups: dict = {}
    for row in rows:
        groups.setdefault(tuple(row[c] for c in columns), []).append(row)
    return groups


def summary(rows: list[dict]) -> list[dict]:
    """Per surrogate FMU and manoeuvre: runs, failures, the worst (and median) of each measure,
    the smallest fraction of a replay in the training envelope."""
    out = []
    for (fmu, manoeuvre), group in _grouped(rows, "fmu", "manoeuvre").items():
        entry = {"fmu": fmu, "manoeuvre": manoeuvre, "runs": len(group),
                 "failures": sum(1 for r in group if r.get("failure"))}
        for column, _ in MEASURES:
            values = [r.get(column) for r in group]
            entry[f"worst_{column}"] = _worst(values)
            entry[f"median_{column}"] = _median(values)
        fractions = [r.get("fraction_in_envelope") for r in group
                     if r.get("fraction_in_envelope") is not None]
        entry["smallest_fraction_in_envelope"] = min(fractions) if fractions else None
        out.append(entry)
    return out


def _cell_text(value) -> str:
    if value is None:
        return ""
    if math.isinf(value):
        return "div"
    return f"{value:.3g}"


def heat_map(rows: list[dict], column: str, title: str, path: Path) -> str:
    """One measure over shaft speed x depth, a panel per surrogate (rows) and manoeuvre
    (columns), one colour scale per manoeuvre (shared by the surrogates, which it compares);
    returns the file name."""
    fmus = list(dict.fromkeys(r["fmu"] for r in rows))
    manoeuvres = list(dict.fromkeys(r["manoeuvre"] for r in rows))
    speeds = sorted({r["shaft_speed_rpm"] for r in rows})
    depths = sorted({r["depth_label"] for r in rows}, key=_depth_order)
    cells = {key: _worst(r.get(column) for r in group)
             for key, group in _grouped(rows, "fmu", "manoeuvre", "depth_label",
                                        "shaft_speed_rpm").items()}
    width = max(2.8, 0.8 * len(speeds) + 1.8)
    height = max(1.8, 0.4 * len(depths) + 1.2)
    figure, axes = plt.subplots(len(fmus), len(manoeuvres), squeeze=False, layout="constrained",
                                figsize=(width * len(manoeuvres), height * len(fmus) + 0.8))
    for j, manoeuvre in enumerate(manoeuvres):
        finite = [v for (_, m, _, _), v in cells.items()
                  if m == manoeuvre and v is not None and math.isfinite(v)]
        top = max(finite) if finite and max(finite) > 0 else 1.0
        image = None
        for i, fmu in enumerate(fmus):
            axis = axes[i, j]
            grid = [[cells.get((fmu, manoeuvre, depth, speed)) for speed in speeds]
                    for depth in depths]
            shown = [[math.nan if v is None else min(v, top) for v in line] for line in grid]
            image = axis.imshow(shown, cmap="viridis", vmin=0.0, vmax=top, aspect="auto")
            for y, line in enumerate(grid):
                for x, value in enumerate(line):
                    dark = value is not None and math.isfinite(value) and value < 0.6 * top
                    axis.text(x, y, _cell_text(value), ha="center", va="center", fontsize=7,
                              color="white" if dark else "black")
            axis.set_xticks(range(len(speeds)), [f"{s:g}" for s in speeds], fontsize=7)
            axis.set_yticks(range(len(depths)), depths, fontsize=7)
            axis.set_title(f"{fmu}: {manoeuvre}", fontsize=8)
        axes[-1, j].set_xlabel("approach shaft speed [rpm]", fontsize=7)
        bar = figure.colorbar(image, ax=axes[:, j].tolist(), location="bottom", shrink=0.8,
                              aspect=30)
        bar.ax.tick_params(labelsize=7)
    # Wrapped to the figure's width (about 12 characters of 9-point text per inch).
    columns = max(30, int(12 * width * len(manoeuvres)))
    figure.suptitle(textwrap.fill(f"{title}, worst over sides and initial headings", columns),
                    fontsize=9)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path.name


def plots(rows: list[dict], folder: Path) -> list[str]:
    """The heat maps of :data:`MEASURES` (those with any value) in ``folder``."""
    compared = [r for r in rows if r.get("plant_failure") is None]
    return [heat_map(compared, column, title, folder / f"heatmap_{column}.png")
            for column, title in MEASURES
            if any(r.get(column) is not None for r in compared)]


def markdown(header: dict, entries: list[dict], rows: list[dict], plot_files: list[str],
             failures_shown: int = 20) -> str:
    """report.md: what was flown, the worst errors per surrogate and manoeuvre, the heat maps,
    the failed runs."""
    lines = [f"# Campaign `{header['campaign']}`: {header['plant']} plant FMU "
             f"`{header['plant_fmu']}` against {len(header['surrogates'])} surrogate "
             f"FMU{'s' if len(header['surrogates']) > 1 else ''}", "",
             f"{header['runs']} runs x {len(header['surrogates'])} surrogates = "
             f"{header['rows']} comparisons (closed loop and replay, as `vesselfmu validate` "
             f"flies them) at a communication step of {header['step_s']:g} s; the whole table "
             f"is `{header['table']}` (one row per run and surrogate). Manoeuvres "
             f"{', '.join(header['manoeuvres'])}; approach shaft speeds "
             f"{', '.join(f'{s:g}' for s in header['shaft_speeds_rpm'])} rpm; water "
             f"{', '.join(header['depths'])}; sides {', '.join(header['sides'])}; initial "
             f"headings {', '.join(f'{h:g}' for h in header['initial_headings_deg'])} deg.", "",
             "| surrogate | manoeuvre | runs | failed | final position error [L] worst (median)"
             " | max heading error [deg] worst (median) | index error [%] worst (median) | "
             "least time in envelope |", "|---|---|---|---|---|---|---|---|"]

    def cell(entry, column):
        worst, median = entry[f"worst_{column}"], entry[f"median_{column}"]
        if worst is None:
            return "n/a"
        worst_text = "diverged" if math.isinf(worst) else fmt(worst, 3)
        return f"{worst_text} ({fmt(median, 3)})"

    for e in entries:
        fraction = e["smallest_fraction_in_envelope"]
        lines.append(f"| {e['fmu']} | {e['manoeuvre']} | {e['runs']} | {e['failures']} | "
                     + " | ".join(cell(e, column) for column, _ in MEASURES) + " | "
                     + ("n/a" if fraction is None else f"{100 * fraction:.0f} %") + " |")
    lines.append("")
    for name in plot_files:
        lines += [f"![{name}]({name})", ""]
    failed = [r for r in rows if r.get("failure")]
    if failed:
        shown = min(len(failed), failures_shown)
        lines += [f"Runs with a failure ({len(failed)}; the first {shown} here, all in the "
                  "table's `failure` column):", "",
                  "| run | surrogate | failure |", "|---|---|---|"]
        lines += [f"| {r['run']} | {r['fmu']} | {r['failure']} |"
                  for r in failed[:failures_shown]]
        lines.append("")
    return "\n".join(lines)


def document(header: dict, entries: list[dict], rows: list[dict], plot_files: list[str]) -> dict:
    """report.json: the header, the summary per surrogate and manoeuvre, the failed runs and the
    plots (every figure per run is in the table)."""
    return {**header, "summary": entries, "plots": plot_files,
            "failed_runs": [{"key": r["key"], "fmu": r["fmu"], "failure": r["failure"]}
                            for r in rows if r.get("failure")]}
