"""The campaign report: JSON of every metric, a Markdown summary, PNG plots.

Writers take a folder (the caller makes it atomic) and a list of :class:`campaign.Result`.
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


def _side(result) -> str:
    return getattr(result.scenario, "side", "")


def _fmt(value, digits: int = 2) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "pass" if value else "FAIL"
    return f"{value:.{digits}f}"


def _strict(value):
    """``value`` with numpy scalars as Python numbers and non-finite floats as None (null)."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def json_text(document) -> str:
    """Strict JSON (RFC 8259: no NaN or Infinity tokens; a diverged run's errors become null)."""
    return json.dumps(_strict(document), indent=2, allow_nan=False)


def write_json(results, path: Path, header: dict) -> None:
    path.write_text(json_text({**header, "runs": [r.as_dict() for r in results]}))


def _depth_labels(results) -> list[str]:
    labels = []
    for result in results:
        if result.depth_label not in labels:
            labels.append(result.depth_label)
    return labels


def markdown(results, header: dict) -> str:
    """The Markdown report: particulars, turning and zig-zag tables, IMO criteria."""
    length = header["length_m"]
    lines = [f"# Manoeuvring report: {header['title']}", "",
             f"FMU `{header['fmu']}`; communication step {header['communication_step_s']:g} s; "
             f"L = {length:g} m, T = {header['draft_m']:g} m; approach at "
             f"{header['shaft_speed_rpm']:g} rpm from the straight-line equilibrium. "
             "Rudder sign: positive turns to starboard. Time zero is the rudder order; positions "
             "are midship; crossings are interpolated.", ""]
    if header.get("quick"):
        lines += ["Quick job (`vesselfmu run --quick`): fewer manoeuvres and depths, a fifth of "
                  "the training samples, a smaller PMM matrix.", ""]
    turns = [r for r in results if r.scenario.kind == "turning_circle"]
    if turns:
        lines += ["## Turning circles", "",
                  "| water | side | rudder [deg] | U0 [m/s] | advance [L] | transfer [L] | "
                  "tactical diameter [L] | steady diameter [L] | U/U0 steady | "
                  "steady r [deg/s] | time to 90 deg [s] |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in turns:
            m = r.metrics
            lines.append(f"| {r.depth_label} | {_side(r)} | {r.scenario.rudder:g} | "
                         f"{r.run.approach_speed:.3f} | {_fmt(m['advance_per_length'])} | "
                         f"{_fmt(m['transfer_per_length'])} | "
                         f"{_fmt(m['tactical_diameter_per_length'])} | "
                         f"{_fmt(m['steady_turning_diameter_per_length'])} | "
                         f"{_fmt(m['steady_speed_ratio'], 3)} | {_fmt(m['steady_yaw_rate'], 3)} | "
                         f"{_fmt(m['time_to_90'], 1)} |")
        lines.append("")
    zigzags = [r for r in results if r.scenario.kind == "zigzag"]
    if zigzags:
        lines += ["## Zig-zags", "",
                  "| water | test | first execute | U0 [m/s] | 1st overshoot [deg] | "
                  "2nd overshoot [deg] | initial turning time [s] | initial turning track [L] | "
                  "time to check yaw [s] | period [s] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in zigzags:
            m = r.metrics
            track = m["initial_turning_distance"]
            lines.append(f"| {r.depth_label} | {r.scenario.rudder:g}/{r.scenario.heading:g} | "
                         f"{_side(r)} | {r.run.approach_speed:.3f} | "
                         f"{_fmt(m['first_overshoot'])} | {_fmt(m['second_overshoot'])} | "
                         f"{_fmt(m['initial_turning_time'], 1)} | "
                         f"{_fmt(None if track is None else track / length)} | "
                         f"{_fmt(m['time_to_check_yaw'], 1)} | {_fmt(m['period'], 1)} |")
        lines.append("")
    lines += ["## IMO MSC.137(76) criteria", "",
              "Deep water only; shallow-water rows are for information.", "",
              "| water | run | criterion | value | limit | result |", "|---|---|---|---|---|---|"]
    for r in results:
        for c in r.criteria:
            verdict = _fmt(c.passed) if c.applies else f"({_fmt(c.passed)}, info)"
            lines.append(f"| {r.depth_label} | {r.scenario.name} | {c.name} | "
                         f"{_fmt(c.value)} {c.unit} | {c.limit:.2f} {c.unit} | {verdict} |")
    lines += ["", "## Plots", ""]
    lines += [f"![{name}]({name})" for name in header.get("plots", [])]
    lines.append("")
    return "\n".join(lines)


def plot_turning_tracks(results, path: Path, length: float) -> bool:
    """Midship tracks of the turning circles in ship lengths, one panel per water depth."""
    turns = [r for r in results if r.scenario.kind == "turning_circle"]
    if not turns:
        return False
    labels = _depth_labels(turns)
    figure, axes = plt.subplots(1, len(labels), figsize=(5 * len(labels), 5), squeeze=False)
    for axis, label in zip(axes[0], labels):
        for r in (r for r in turns if r.depth_label == label):
            s = r.series
            axis.plot(s["y"] / length, s["x"] / length, color=SIDE_STYLE.get(_side(r)),
                      label=r.scenario.name)
            tactical = r.metrics["tactical_diameter_per_length"]
            if tactical is not None:
                axis.axvline(tactical * r.scenario.side_sign,
                             color=SIDE_STYLE.get(_side(r)), linestyle=":", linewidth=0.8)
        axis.set_title(f"turning circles, {label}")
        axis.set_xlabel("east / L")
        axis.set_ylabel("north / L")
        axis.set_aspect("equal", adjustable="datalim")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return True


def plot_zigzags(results, path: Path, rudder: float, heading: float) -> bool:
    """Heading change and rudder angle against time for one zig-zag type, a panel per depth."""
    runs = [r for r in results if r.scenario.kind == "zigzag" and r.scenario.rudder == rudder
            and r.scenario.heading == heading]
    if not runs:
        return False
    labels = _depth_labels(runs)
    figure, axes = plt.subplots(len(labels), 1, figsize=(10, 3.2 * len(labels)), squeeze=False)
    for axis, label in zip(axes[:, 0], labels):
        for r in (r for r in runs if r.depth_label == label):
            s = r.series
            colour = SIDE_STYLE.get(_side(r))
            axis.plot(s["time"], np.degrees(s["psi"] - s["psi"][0]), color=colour,
                      label=f"heading change, first {_side(r)}")
            axis.plot(s["time"], np.degrees(s["rudder_angle"]), color=colour,
                      linestyle="--", linewidth=0.9, label=f"rudder angle, first {_side(r)}")
        for level in (heading, -heading):
            axis.axhline(level, color="grey", linewidth=0.6, linestyle=":")
        axis.set_title(f"zig-zag {rudder:g}/{heading:g}, {label}")
        axis.set_xlabel("time since first execute [s]")
        axis.set_ylabel("[deg]")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return True


def write_report(results, folder: Path, header: dict) -> dict:
    """Write report.json, report.md and the plots into ``folder``; return the header used."""
    length = header["length_m"]
    plots = []
    if plot_turning_tracks(results, folder / "turning_tracks.png", length):
        plots.append("turning_tracks.png")
    for rudder, heading in sorted({(r.scenario.rudder, r.scenario.heading) for r in results
                                   if r.scenario.kind == "zigzag"}):
        name = f"zigzag_{rudder:g}_{heading:g}.png"
        if plot_zigzags(results, folder / name, rudder, heading):
            plots.append(name)
    header = {**header, "plots": plots}
    write_json(results, folder / "report.json", header)
    (folder / "report.md").write_text(markdown(results, header))
    return header


# --------------------------------------------------------------------------- plant vs surrogate


def comparison_json(comparisons) -> list[dict]:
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
            "fraction_in_envelope": c["fraction_in_envelope"], "failures": c["failures"]})
    return document


def _channels(comparisons) -> list[str]:
    """The channels the replays were compared on."""
    return list(comparisons[0]["series_errors"]) if comparisons else []


def comparison_markdown(name: str, comparisons) -> str:
    """Markdown section for one surrogate against the plant."""
    compared = _channels(comparisons)
    lines = [f"## Surrogate `{name}` against the plant", "",
             "Replay (surrogate fed the plant's inputs from the plant's initial state): "
             "max|e|/max|y| [percent] per channel; NRMSE by range in brackets.", "",
             "| water | run | in envelope | " + " | ".join(compared) + " |",
             "|---|---|---|" + "---|" * len(compared)]
    for c in comparisons:
        errors = c["series_errors"]
        cells = [f"{_fmt(errors[ch]['max_relative_error'])} ({_fmt(errors[ch]['nrmse'], 3)})"
                 for ch in compared]
        fraction = c["fraction_in_envelope"]
        if c["failures"]["replay"]:
            cells = [f"diverged ({c['failures']['replay']})"] + [""] * (len(compared) - 1)
        lines.append(f"| {c['depth_label']} | {c['scenario']} | "
                     f"{'n/a' if fraction is None else f'{100 * fraction:.0f} %'} | "
                     + " | ".join(cells) + " |")
    lines += ["", "Closed loop (each FMU with its own controller): manoeuvre indices"
              + (" and IMO criteria." if any(c["criteria"] for c in comparisons) else "."), "",
              "| water | run | index | plant | surrogate | error | relative error [%] |",
              "|---|---|---|---|---|---|---|"]
    for c in comparisons:
        for index, e in c["index_errors"].items():
            lines.append(f"| {c['depth_label']} | {c['scenario']} | {index} | "
                         f"{_fmt(e['plant'], 3)} | {_fmt(e['surrogate'], 3)} | "
                         f"{_fmt(e['error'], 3)} | {_fmt(e['relative_error_percent'])} |")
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
                         f"{p.unit} | {_fmt(p.value)} ({_fmt(p.passed)}) | {_fmt(s.value)} "
                         f"({_fmt(s.passed)}) |")
    lines.append("")
    return "\n".join(lines)


def plot_comparison(name: str, comparisons, folder: Path, length: float) -> list[str]:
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
        axis.set_title(f"turning circles: plant (black) and {name} (dashed)")
        axis.set_xlabel("east / L")
        axis.set_ylabel("north / L")
        axis.set_aspect("equal", adjustable="datalim")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=6)
        files.append(_save(figure, folder / f"{name}_tracks.png"))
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
        files.append(_save(figure, folder / f"{name}_zigzag_headings.png"))
    figure, axis = plt.subplots(figsize=(8, 4))
    samples = []
    compared = _channels(comparisons)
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
    files.append(_save(figure, folder / f"{name}_error_boxplot.png"))
    return files


def _save(figure, path: Path) -> str:
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path.name


def pmm_markdown(comparison: dict) -> str:
    """Markdown section of the captive (PMM) comparison."""
    lines = ["## Captive (PMM) tests: force surrogate against the captive plant", "",
             f"Seed 001's matrix flown on both captive FMUs; force surrogate "
             f"`{comparison['identifier']['name']}` (set 1: kinematics, rudder, shaft speed, "
             "depth -> X, Y, N), trained on whole runs, validated and tested on held-out runs.",
             "", "| split | r X | r Y | r N | NRMSE X | NRMSE Y | NRMSE N |",
             "|---|---|---|---|---|---|---|"]
    for role, metrics in comparison["pooled"].items():
        lines.append(f"| {role} | " + " | ".join(f"{metrics[f]['correlation']:.5f}"
                                                  for f in "XYN") + " | "
                     + " | ".join(f"{metrics[f]['nrmse']:.5f}" for f in "XYN") + " |")
    lines += ["", "Linear derivatives (prime system: force / (U^2 L^2), moment / (U^2 L^3)), "
              "plant / surrogate:", ""]
    plant, surrogate = comparison["derivatives"]["plant"], comparison["derivatives"]["surrogate"]
    names = sorted({n for entry in plant.values() for n in entry})
    lines += ["| condition | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key in plant:
        lines.append(f"| {key} | " + " | ".join(
            f"{plant[key].get(n, float('nan')):.3f} / {surrogate[key].get(n, float('nan')):.3f}"
            for n in names) + " |")
    lines.append("")
    return "\n".join(lines)


def plot_pmm(comparison: dict, path: Path) -> str:
    """Y and N of the first pure-yaw and pure-sway test runs, plant against surrogate."""
    chosen = []
    for kind in ("pure_sway", "pure_yaw", "yaw_drift"):
        for flown, predicted in zip(comparison["flown"], comparison["predicted"]):
            if flown["run"].kind == kind and flown["run"].name in comparison["test_runs"]:
                chosen.append((flown, predicted))
                break
    figure, axes = plt.subplots(len(chosen), 2, figsize=(10, 2.6 * max(len(chosen), 1)),
                                squeeze=False)
    for row, (flown, predicted) in zip(axes, chosen):
        for axis, index, label in ((row[0], 1, "Y [MN]"), (row[1], 2, "N [GN m]")):
            scale = 1e-6 if index == 1 else 1e-9
            axis.plot(flown["time"], flown["forces"][:, index] * scale, color="black",
                      label="captive plant")
            axis.plot(predicted["time"], predicted["forces"][:, index] * scale, linestyle="--",
                      label="force surrogate")
            axis.set_title(flown["run"].name, fontsize=8)
            axis.set_ylabel(label)
            axis.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    return _save(figure, path)


def pmm_json(comparison: dict) -> dict:
    return {k: comparison[k] for k in ("pooled", "test_runs", "derivatives", "identifier")}
