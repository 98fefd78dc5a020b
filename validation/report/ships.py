"""The campaign report of a ship (rudder-steered): turning circles, zig-zags and the IMO
MSC.137(76) criteria as Markdown, every metric as JSON, tracks and heading plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import depth_labels, fmt, plot_turning_tracks, plt, side_of, SIDE_STYLE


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
            lines.append(f"| {r.depth_label} | {side_of(r)} | {r.scenario.rudder:g} | "
                         f"{r.run.approach_speed:.3f} | {fmt(m['advance_per_length'])} | "
                         f"{fmt(m['transfer_per_length'])} | "
                         f"{fmt(m['tactical_diameter_per_length'])} | "
                         f"{fmt(m['steady_turning_diameter_per_length'])} | "
                         f"{fmt(m['steady_speed_ratio'], 3)} | {fmt(m['steady_yaw_rate'], 3)} | "
                         f"{fmt(m['time_to_90'], 1)} |")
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
                         f"{side_of(r)} | {r.run.approach_speed:.3f} | "
                         f"{fmt(m['first_overshoot'])} | {fmt(m['second_overshoot'])} | "
                         f"{fmt(m['initial_turning_time'], 1)} | "
                         f"{fmt(None if track is None else track / length)} | "
                         f"{fmt(m['time_to_check_yaw'], 1)} | {fmt(m['period'], 1)} |")
        lines.append("")
    lines += ["## IMO MSC.137(76) criteria", "",
              "Deep water only; shallow-water rows are for information.", "",
              "| water | run | criterion | value | limit | result |", "|---|---|---|---|---|---|"]
    for r in results:
        for c in r.criteria:
            verdict = fmt(c.passed) if c.applies else f"({fmt(c.passed)}, info)"
            lines.append(f"| {r.depth_label} | {r.scenario.name} | {c.name} | "
                         f"{fmt(c.value)} {c.unit} | {c.limit:.2f} {c.unit} | {verdict} |")
    lines += ["", "## Plots", ""]
    lines += [f"![{name}]({name})" for name in header.get("plots", [])]
    lines.append("")
    return "\n".join(lines)


def plot_zigzags(results, path: Path, rudder: float, heading: float) -> bool:
    """Heading change and rudder angle against time for one zig-zag type, a panel per depth."""
    runs = [r for r in results if r.scenario.kind == "zigzag" and r.scenario.rudder == rudder
            and r.scenario.heading == heading]
    if not runs:
        return False
    labels = depth_labels(runs)
    figure, axes = plt.subplots(len(labels), 1, figsize=(10, 3.2 * len(labels)), squeeze=False)
    for axis, label in zip(axes[:, 0], labels):
        for r in (r for r in runs if r.depth_label == label):
            s = r.series
            colour = SIDE_STYLE.get(side_of(r))
            axis.plot(s["time"], np.degrees(s["psi"] - s["psi"][0]), color=colour,
                      label=f"heading change, first {side_of(r)}")
            axis.plot(s["time"], np.degrees(s["rudder_angle"]), color=colour,
                      linestyle="--", linewidth=0.9, label=f"rudder angle, first {side_of(r)}")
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


def campaign_report(plant, results, folder: Path, header: dict) -> tuple[dict, str]:
    """Plot into ``folder``; the JSON document and the Markdown of the campaign ``results``
    (``header``: title, plant, FMU, version, step, quick; the ship's particulars are added)."""
    params = plant.default_parameters
    header = {**header, "length_m": params.length, "draft_m": params.draft,
              "shaft_speed_rpm": results[0].scenario.approach.shaft_speed}
    plots = []
    if plot_turning_tracks(results, folder / "turning_tracks.png", params.length):
        plots.append("turning_tracks.png")
    for rudder, heading in sorted({(r.scenario.rudder, r.scenario.heading) for r in results
                                   if r.scenario.kind == "zigzag"}):
        name = f"zigzag_{rudder:g}_{heading:g}.png"
        if plot_zigzags(results, folder / name, rudder, heading):
            plots.append(name)
    header = {**header, "plots": plots}
    return {**header, "runs": [r.as_dict() for r in results]}, markdown(results, header)
