"""The report of a surrogate against its plant: replay errors per channel and closed-loop
indices and criteria as Markdown and JSON, tracks, heading time series and error box plots."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..uncertainty import spread_error_correlation
from .common import fmt, fmt_percent, plt, save, track_axes

# The goal of the equivalent coefficient error [%] (docs/surrogates.md): a surrogate as close as
# a model whose yaw-sway coefficient is a thousandth off.
EQUIVALENT_GOAL_PERCENT = 0.1


def document(comparisons) -> list[dict]:
    """The JSON-able part of :func:`validation.comparison.compare` results."""
    document = []
    for c in comparisons:
        document.append({
            "scenario": c["scenario"], "depth_ratio": c["depth_ratio"],
            "series_errors": c["series_errors"], "index_errors": c["index_errors"],
            "plant_metrics": c["plant"].metrics, "surrogate_metrics": c["surrogate"].metrics,
            "criteria": [{"name": p.name, "limit": p.limit, "unit": p.unit, "applies": p.applies,
                          "plant": p.value, "plant_passed": p.passed,
                          "surrogate": None if s is None else s.value,
                          "surrogate_passed": None if s is None else s.passed}
                         for p, s in c["criteria"]],
            "fraction_in_envelope": c["fraction_in_envelope"], "spread": c.get("spread", {}),
            "one_step_ahead": c.get("one_step_ahead"),
            "equivalent_coefficient_error": c.get("equivalent_coefficient_error"),
            "failures": c["failures"]})
    return document


def channels(comparisons) -> list[str]:
    """The channels the replays were compared on."""
    return list(comparisons[0]["series_errors"]) if comparisons else []


def markdown(name: str, comparisons, title: str | None = None, intro: str = "") -> str:
    """Markdown section for one surrogate against the plant (headed ``title``, opening with
    ``intro``; one-step-ahead errors where the comparisons have them)."""
    compared = channels(comparisons)
    lines = [f"## {title or f'Surrogate `{name}` against the plant'}", ""]
    if intro:
        lines += [intro, ""]
    lines += ["Replay (surrogate fed the plant's inputs from the plant's initial state): "
              "max|e|/max|y| [percent] per channel; NRMSE by range in brackets.", "",
             "| water | run | in envelope | " + " | ".join(compared) + " |",
             "|---|---|---|" + "---|" * len(compared)]
    for c in comparisons:
        errors = c["series_errors"]
        cells = [f"{fmt_percent(errors[ch]['max_relative_error'])} "
                 f"({fmt(errors[ch]['nrmse'], 3)})"
                 for ch in compared]
        fraction = c["fraction_in_envelope"]
        if c["failures"]["replay"]:
            cells = [f"diverged ({c['failures']['replay']})"] + [""] * (len(compared) - 1)
        lines.append(f"| {c['depth_label']} | {c['scenario']} | "
                     f"{'n/a' if fraction is None else f'{100 * fraction:.0f} %'} | "
                     + " | ".join(cells) + " |")
    lines += one_step_markdown(comparisons, compared)
    lines += equivalent_markdown(comparisons)
    lines += ["", "Closed loop (each FMU with its own controller): manoeuvre indices"
              + (" and IMO criteria." if any(c["criteria"] for c in comparisons) else "."), "",
              "| water | run | index | plant | surrogate | error | relative error [%] |",
              "|---|---|---|---|---|---|---|"]
    for c in comparisons:
        for index, e in c["index_errors"].items():
            lines.append(f"| {c['depth_label']} | {c['scenario']} | {index} | "
                         f"{fmt(e['plant'], 3)} | {fmt(e['surrogate'], 3)} | "
                         f"{fmt(e['error'], 3)} | {fmt_percent(e['relative_error_percent'])} |")
    if any(c["criteria"] for c in comparisons):
        lines += ["", "| water | run | criterion | limit | plant | surrogate |",
                  "|---|---|---|---|---|---|"]
    for c in comparisons:
        if c["failures"]["closed_loop"]:
            lines.append(f"| {c['depth_label']} | {c['scenario']} | all | | | diverged: "
                         f"{c['failures']['closed_loop']} |")
            continue
        for p, s in c["criteria"]:
            lines.append(f"| {c['depth_label']} | {c['scenario']} | {p.name} | {p.limit:.2f} "
                         f"{p.unit} | {fmt(p.value)} ({fmt(p.passed)}) | {fmt(s.value)} "
                         f"({fmt(s.passed)}) |")
    lines += spread_markdown(comparisons)
    lines.append("")
    return "\n".join(lines)


def one_step_markdown(comparisons, compared) -> list[str]:
    """The free-run errors beside the one-step-ahead ones, per run and channel."""
    ahead = [c for c in comparisons if c.get("one_step_ahead")]
    if not ahead:
        return []
    horizon = ahead[0]["one_step_ahead"]["horizon_s"]
    lines = ["", f"Free run against one-step-ahead prediction (from every state of the plant's "
             f"run, {horizon:g} s ahead: the model's sample time): max|e|/max|y| [percent], "
             "free run / one step.", "",
             "| water | run | " + " | ".join(compared) + " |",
             "|---|---|" + "---|" * len(compared)]

    def percent(value):
        return fmt_percent(value) if math.isfinite(value) else "diverged"

    for c in ahead:
        free = ("diverged" if c["failures"]["replay"] else None)
        cells = [f"{free or percent(c['series_errors'][ch]['max_relative_error'])} / "
                 f"{percent(c['one_step_ahead']['errors'][ch]['max_relative_error'])}"
                 for ch in compared]
        lines.append(f"| {c['depth_label']} | {c['scenario']} | " + " | ".join(cells) + " |")
    return lines


def equivalent_markdown(comparisons) -> list[str]:
    """Each zig-zag's equivalent coefficient error (:mod:`validation.sensitivity`)."""
    rated = [c for c in comparisons if c.get("equivalent_coefficient_error")]
    if not rated:
        return []
    names = " + ".join(rated[0]["equivalent_coefficient_error"]["coefficients"])
    lines = ["", f"Equivalent coefficient error: the change of the plant's {names} (its linear "
             "yaw-sway coefficient at the run's depth) that gives the plant the surrogate's y "
             f"error, percent (goal <= {EQUIVALENT_GOAL_PERCENT:g}).", "",
             "| water | run | equivalent error [%] |", "|---|---|---|"]
    for c in rated:
        percent = c["equivalent_coefficient_error"]["percent"]
        lines.append(f"| {c['depth_label']} | {c['scenario']} | "
                     f"{fmt_percent(percent, 3) if math.isfinite(percent) else 'diverged'} |")
    return lines


def spread_markdown(comparisons) -> list[str]:
    """An ensemble's spread against its replay error per run, with the rank correlations."""
    correlation = spread_error_correlation(comparisons)
    if correlation is None:
        return []
    spread_channels = list(correlation["per_channel"])
    lines = ["", "Ensemble spread (max over the replay of the members' standard deviation, "
             "percent of max|y|) against the replay error (max|e|/max|y|, percent):", "",
             "| water | run | " + " | ".join(f"{ch} spread | {ch} error" for ch in spread_channels)
             + " |", "|---|---|" + "---|---|" * len(spread_channels)]
    for c in comparisons:
        if c["failures"]["replay"]:
            continue
        lines.append(f"| {c['depth_label']} | {c['scenario']} | " + " | ".join(
            f"{fmt_percent(c['spread'][ch])} | "
            f"{fmt_percent(c['series_errors'][ch]['max_relative_error'])}"
            for ch in spread_channels) + " |")
    ranks = ", ".join(f"{ch} {fmt(rho, 3)}" for ch, rho in correlation["per_channel"].items())
    lines += ["", f"Spearman rank correlation of spread and error over {correlation['runs']} "
              f"runs: {ranks}; pooled {fmt(correlation['pooled'], 3)} (goal >= "
              f"{correlation['goal']:g}: {'met' if correlation['met'] else 'not met'})."]
    return lines


def plots(name: str, comparisons, folder: Path, length: float) -> list[str]:
    """Track overlays, heading time series and error box plots; returns the file names."""
    files = []
    turns = [c for c in comparisons if c["plant"].scenario.kind == "turning_circle"]
    if turns:
        figure, axis = plt.subplots(figsize=(7, 6))
        for c in turns:
            p, s = c["reference"].series, c["surrogate"].series
            axis.plot(p["y"] / length, p["x"] / length, color="black", linewidth=1.0)
            axis.plot(s["y"] / length, s["x"] / length, linestyle="--", linewidth=1.0,
                      label=f"{c['scenario']} {c['depth_label']}")
        track_axes(axis, f"turning circles: plant (black) and {name} (dashed)", 6)
        files.append(save(figure, folder / f"{name}_tracks.png"))
    zigzags = [c for c in comparisons if c["plant"].scenario.kind == "zigzag"]
    if zigzags:
        figure, axes = plt.subplots(len(zigzags), 1, figsize=(9, 1.9 * len(zigzags)),
                                    squeeze=False)
        for axis, c in zip(axes[:, 0], zigzags):
            p, s = c["reference"].series, c["replay"].series
            axis.plot(p["time"], np.degrees(p["psi"] - p["psi"][0]), color="black",
                      label="plant")
            axis.plot(s["time"], np.degrees(s["psi"] - s["psi"][0]), linestyle="--",
                      label=f"{name} (replay)")
            axis.set_ylabel("heading [deg]")
            axis.set_title(f"{c['scenario']} {c['depth_label']}", fontsize=8)
            axis.grid(True, alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 0].set_xlabel("time [s]")
        files.append(save(figure, folder / f"{name}_zigzag_headings.png"))
    figure, axis = plt.subplots(figsize=(8, 4))
    samples = []
    compared = channels(comparisons)
    for channel in compared:
        pooled = [(c["replay"].series[channel][:len(c["reference"].series)]
                   - c["reference"].series[channel][:len(c["replay"].series)])
                  / max(np.ptp(c["reference"].series[channel]), 1e-12) for c in comparisons]
        samples.append(100.0 * np.concatenate(pooled))
    axis.boxplot(samples, showfliers=False)
    axis.set_xticks(range(1, len(compared) + 1), compared)
    axis.set_ylabel("replay error / range of the run [%]")
    axis.set_title(f"{name}: error distribution over all replayed manoeuvres")
    axis.grid(True, alpha=0.3)
    files.append(save(figure, folder / f"{name}_error_boxplot.png"))
    return files
