"""The report of a training sweep: its table as Markdown and JSON, the Pareto sets of accuracy
against step cost and against training time, and their plot.

Rows are the sweep table's (:mod:`vesselfmu.pipelines.sweep_job`), one per point. Only points
that were trained, built and validated (status "ok") with a finite accuracy take part in the
Pareto sets; a point whose replay diverged, or that was refused or failed, is listed with its
reason and left out of the plot (the plot says how many). Relative errors beyond
:data:`common.PERCENT_CEILING` are printed as "> 1000" and drawn at the ceiling.
"""

from __future__ import annotations

import io
import math

from ..sweep import SCORE, pareto_optimal
from .common import PERCENT_CEILING, fmt, fmt_percent, plt

OK, REFUSED, FAILED = "ok", "refused", "failed"
# The two Pareto sets: accuracy against each of these costs (column, axis label, unit).
COSTS = {"step_cost": ("step_cost_us", "step cost (fmpy loop)", "us per step"),
         "training_time": ("training_seconds", "training time", "s")}


def accuracy_column(measure: str) -> str:
    """The table column of an accuracy measure (``score`` or a channel name)."""
    return "score_percent" if measure == SCORE else f"worst_{measure}_percent"


def accuracy_label(measure: str, channels) -> str:
    """What an accuracy measure is, for axis labels and the report."""
    if measure == SCORE:
        scored = ", ".join(c for c in channels if c != "speed")
        return f"mean over {scored} of the worst replay max|e|/max|y| [%]"
    return f"worst replay max|e|/max|y| of {measure} [%]"


def _number(value) -> float:
    return math.nan if value is None else float(value)


def pareto_sets(rows, measure: str) -> dict[str, list[bool]]:
    """Per cost (:data:`COSTS`), whether each row is Pareto-optimal in (cost, accuracy)."""
    column = accuracy_column(measure)
    errors = [_number(r.get(column)) if r["status"] == OK else math.nan for r in rows]
    return {name: pareto_optimal([_number(r.get(cost)) for r in rows], errors)
            for name, (cost, _, _) in COSTS.items()}


def document(settings: dict, rows, channels, optimal: dict) -> dict:
    """The JSON document (strict JSON is written by :func:`common.json_text`)."""
    measure = settings["accuracy"]
    counts = {status: sum(1 for r in rows if r["status"] == status)
              for status in (OK, REFUSED, FAILED)}
    return {"spec": settings, "points": len(rows), "counts": counts,
            "accuracy": {"measure": measure, "column": accuracy_column(measure),
                         "label": accuracy_label(measure, channels)},
            "pareto": {name: [r["name"] for r, keep in zip(rows, flags) if keep]
                       for name, flags in optimal.items()},
            "rows": [dict(r) for r in rows]}


def _percent(value) -> str:
    """A relative error for a table cell: a diverged one (infinite) says so."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if math.isinf(value):
        return "diverged"
    return fmt_percent(value)


def _seconds(value, digits: int = 1) -> str:
    value = _number(value)
    return "" if not math.isfinite(value) else fmt(value, digits)


def markdown(report: dict, channels, plot_name: str) -> str:
    """The Markdown report of a sweep (its JSON ``report``)."""
    spec, rows = report["spec"], report["rows"]
    campaign = spec["campaign"]
    column = report["accuracy"]["column"]
    pareto = {name: set(names) for name, names in report["pareto"].items()}
    counts = report["counts"]
    lines = [f"# Training sweep on `{spec['plant']}`: {report['points']} points", "",
             f"{counts[OK]} trained, built and validated; {counts[REFUSED]} refused (the "
             f"trained model's free run diverged, nothing exported); {counts[FAILED]} failed.",
             "", f"Campaign: {len(campaign['runs'])} runs ("
             + ", ".join(f"{run['scenario']} "
                         + ("deep" if run["depth_ratio"] is None else f"h/T={run['depth_ratio']:g}")
                         for run in campaign["runs"])
             + f"), communication step {campaign['step_s']:g} s; "
             f"{'native (C)' if spec['native'] else 'pythonfmu'} FMUs; step cost over "
             f"{spec['step_cost_steps']} steps of an fmpy loop.", "",
             f"Accuracy: {report['accuracy']['label']}. Pareto-optimal (no other point at most "
             "as costly and as wrong, and better in one): S against step cost, T against "
             "training time.", "",
             "| point | status | training [s] | step cost [us] | accuracy [%] | "
             + " | ".join(f"worst {c}" for c in channels)
             + " | diverged replays | refused closed loop | Pareto |",
             "|---|---|---|---|---|" + "---|" * len(channels) + "---|---|---|"]
    for r in rows:
        marks = "".join(mark for mark, name in (("S", "step_cost"), ("T", "training_time"))
                        if r["name"] in pareto[name])
        validated = r.get("runs", 0) > 0
        lines.append(
            f"| {r['name']} | {r['status']} | {_seconds(r.get('training_seconds'), 2)} | "
            f"{_seconds(r.get('step_cost_us'))} | {_percent(r.get(column))} | "
            + " | ".join(_percent(r.get(f"worst_{c}_percent")) for c in channels)
            + f" | {r.get('diverged_replays', '') if validated else ''} | "
            f"{r.get('refused_closed_loop', '') if validated else ''} | {marks} |")
    lines += ["", "Median over the runs of the replay max|e|/max|y| [%]:", "",
              "| point | " + " | ".join(channels) + " |", "|---|" + "---|" * len(channels)]
    for r in rows:
        if r.get("runs", 0) > 0:
            lines.append(f"| {r['name']} | " + " | ".join(
                _percent(r.get(f"median_{c}_percent")) for c in channels) + " |")
    troubled = [r for r in rows if r["status"] != OK]
    if troubled:
        lines += ["", "Refused and failed points:", ""]
        lines += [f"- `{r['name']}` ({r['status']}): {r['failure']}" for r in troubled]
    lines += ["", "## Pareto-optimal points", ""]
    for name, (_, label, _) in COSTS.items():
        chosen = report["pareto"][name]
        lines.append(f"- accuracy against {label}: "
                     + (", ".join(f"`{n}`" for n in chosen) if chosen else "none"))
    lines += ["", f"![accuracy against step cost and training time]({plot_name})", ""]
    return "\n".join(lines)


def _spans_decades(values) -> bool:
    """True for positive values spanning more than a factor of ten: drawn on a log scale
    (a narrower range reads better on a linear one)."""
    return bool(values) and min(values) > 0 and max(values) > 10 * min(values)


def pareto_png(rows, measure: str, channels, optimal: dict) -> bytes:
    """The Pareto plot as PNG bytes: accuracy against step cost (left) and training time
    (right), each on a log scale where it spans more than a decade, the Pareto-optimal points
    marked, joined and labelled by name."""
    column = accuracy_column(measure)
    figure, axes = plt.subplots(1, len(COSTS), figsize=(13, 5.5))
    for axis, (name, (cost_column, label, unit)) in zip(axes, COSTS.items()):
        points = [(i, _number(r.get(cost_column)), _number(r.get(column)))
                  for i, r in enumerate(rows) if r["status"] == OK]
        shown = [(i, c, e) for i, c, e in points if math.isfinite(c) and math.isfinite(e)]
        left_out = ", ".join(f"{count} {what}" for count, what in (
            (len(points) - len(shown), "diverged"),
            (len(rows) - len(points), "refused or failed")) if count)
        capped = [(i, c, min(e, PERCENT_CEILING)) for i, c, e in shown]
        plain = [p for p in capped if not optimal[name][p[0]]]
        best = sorted((p for p in capped if optimal[name][p[0]]), key=lambda p: p[1])
        for group, style in ((plain, {"color": "0.6", "label": "dominated"}),
                             (best, {"color": "tab:red", "label": "Pareto-optimal",
                                     "zorder": 3})):
            low = [p for p in group if p[2] < PERCENT_CEILING]
            high = [p for p in group if p[2] >= PERCENT_CEILING]
            if low:
                axis.scatter([p[1] for p in low], [p[2] for p in low], s=36, **style)
            if high:
                axis.scatter([p[1] for p in high], [p[2] for p in high], s=48, marker="^",
                             **{**style, "label": f"{style['label']} (> 1000 %)"})
        if best:
            axis.step([p[1] for p in best], [p[2] for p in best], where="post",
                      color="tab:red", linewidth=1.0, alpha=0.6)
            for rank, (i, c, e) in enumerate(best):  # the costlier half labelled leftwards
                leftwards = rank >= len(best) / 2 and len(best) > 1
                axis.annotate(rows[i]["name"], (c, e), textcoords="offset points",
                              xytext=(-4 if leftwards else 4, 4), fontsize=7,
                              ha="right" if leftwards else "left")
        if _spans_decades([p[1] for p in capped]):
            axis.set_xscale("log")
        if _spans_decades([p[2] for p in capped]):
            axis.set_yscale("log")
        if not capped:
            axis.text(0.5, 0.5, "no validated point with a finite accuracy",
                      transform=axis.transAxes, ha="center")
        axis.set_xlabel(f"{label} [{unit}]")
        axis.set_ylabel(accuracy_label(measure, channels), fontsize=8)
        axis.set_title(f"accuracy against {label}"
                       + (f" (not plotted: {left_out})" if left_out else ""), fontsize=9)
        axis.grid(True, which="both", alpha=0.3)
        if capped:
            axis.legend(fontsize=7)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    plt.close(figure)
    return buffer.getvalue()
