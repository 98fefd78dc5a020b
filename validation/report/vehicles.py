"""The campaign report of a craft steered by thrust (USV, AUV): turning circles, spiral and
vertical zig-zags as Markdown, every metric as JSON, and their plots."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .common import fmt, plot_turning_tracks, plt, save


def markdown(results, header: dict) -> str:
    length = header["length_m"]
    lines = [f"# Manoeuvring report: {header['title']}", "",
             f"FMU `{header['fmu']}`; communication step {header['communication_step_s']:g} s; "
             f"L = {length:g} m; approach: {header['approach']}, from the steady straight run. "
             "Positive yaw turns to starboard; time zero is the first order. IMO MSC.137(76) "
             "applies to ships, not to this craft: no IMO checks.", ""]
    turns = [r for r in results if r.scenario.kind == "turning_circle"]
    if turns:
        depth = "z" in turns[0].series.dtype.names
        lines += ["## Turning circles", "",
                  "| run | U0 [m/s] | advance [L] | transfer [L] | tactical diameter [L] | "
                  "steady diameter [L] | U/U0 steady | steady r [deg/s] | time to 90 deg [s] |"
                  + (" depth change [m] |" if depth else ""),
                  "|---|---|---|---|---|---|---|---|---|" + ("---|" if depth else "")]
        for r in turns:
            m = r.metrics
            lines.append(f"| {r.scenario.name} | {r.run.approach_speed:.3f} | "
                         f"{fmt(m['advance_per_length'])} | {fmt(m['transfer_per_length'])} | "
                         f"{fmt(m['tactical_diameter_per_length'])} | "
                         f"{fmt(m['steady_turning_diameter_per_length'])} | "
                         f"{fmt(m['steady_speed_ratio'], 3)} | {fmt(m['steady_yaw_rate'], 3)} | "
                         f"{fmt(m['time_to_90'], 1)} |"
                         + (f" {fmt(m['depth_change'])} |" if depth else ""))
        lines.append("")
    for r in (r for r in results if r.scenario.kind == "spiral"):
        m = r.metrics
        lines += [f"## Spiral ({r.scenario.name}, each level held {r.scenario.hold:g} s)", "",
                  "Level: (port - starboard) / 2 in percent of the approach thruster speed.", "",
                  "| step | level [%] | steady r [deg/s] |", "|---|---|---|"]
        lines += [f"| {k + 1} | {level:+g} | {fmt(rate, 3)} |"
                  for k, (level, rate) in enumerate(zip(m["levels"], m["steady_yaw_rates"]))]
        lines += ["", f"Loop width (down against up at one level): {fmt(m['loop_width'], 3)} "
                  "deg/s (0: directionally stable).", ""]
    zigzags = [r for r in results if r.scenario.kind == "vertical_zigzag"]
    if zigzags:
        lines += ["## Vertical zig-zags", "",
                  "| run | U0 [m/s] | 1st overshoot [deg] | 2nd overshoot [deg] | "
                  "time to trigger [s] | time to check pitch [s] | period [s] | "
                  "largest depth change [m] |", "|---|---|---|---|---|---|---|---|"]
        for r in zigzags:
            m = r.metrics
            lines.append(f"| {r.scenario.name} | {r.run.approach_speed:.3f} | "
                         f"{fmt(m['first_overshoot'])} | {fmt(m['second_overshoot'])} | "
                         f"{fmt(m['initial_turning_time'], 1)} | "
                         f"{fmt(m['time_to_check_yaw'], 1)} | {fmt(m['period'], 1)} | "
                         f"{fmt(m['largest_depth_change'])} |")
        lines.append("")
    lines += ["## Plots", ""] + [f"![{name}]({name})" for name in header.get("plots", [])]
    lines.append("")
    return "\n".join(lines)


def plot_spiral(result, path: Path) -> str:
    """Steady yaw rate against the differential level, down and up the staircase."""
    m = result.metrics
    half = len(m["levels"]) // 2
    figure, axis = plt.subplots(figsize=(6, 4.5))
    axis.plot(m["levels"][:half + 1], m["steady_yaw_rates"][:half + 1], "o-", label="down")
    axis.plot(m["levels"][half:], m["steady_yaw_rates"][half:], "s--", label="up")
    axis.axhline(0.0, color="grey", linewidth=0.6)
    axis.axvline(0.0, color="grey", linewidth=0.6)
    axis.set_xlabel("differential thrust level [% of approach speed] (+: port faster)")
    axis.set_ylabel("steady yaw rate [deg/s]")
    axis.set_title(f"spiral test, {result.scenario.name}")
    axis.grid(True, alpha=0.3)
    axis.legend()
    return save(figure, path)


def plot_vertical_zigzags(results, path: Path) -> str:
    """Pitch angle change, pitch deflection and depth change against time."""
    figure, (pitch, depth) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for r, colour in zip(results, ("tab:blue", "tab:orange", "tab:green", "tab:red")):
        s = r.series
        pitch.plot(s["time"], np.degrees(s["theta"] - s["theta"][0]), color=colour,
                   label=f"pitch change, {r.scenario.name}")
        pitch.plot(s["time"], np.degrees(s["thrust_pitch_command"]), color=colour,
                   linestyle="--", linewidth=0.9, label="pitch deflection command")
        depth.plot(s["time"], s["z"] - s["z"][0], color=colour, label=r.scenario.name)
    pitch.set_ylabel("[deg]")
    pitch.grid(True, alpha=0.3)
    pitch.legend(fontsize=7, ncol=2)
    depth.set_ylabel("depth change [m] (down +)")
    depth.set_xlabel("time since first order [s]")
    depth.invert_yaxis()
    depth.grid(True, alpha=0.3)
    depth.legend(fontsize=7)
    return save(figure, path)


def campaign_report(plant, results, folder: Path, header: dict) -> tuple[dict, str]:
    """Plot into ``folder``; the JSON document and the Markdown of the campaign ``results``
    (``header``: title, plant, FMU, version, step, quick; the craft's length and approach are
    added)."""
    approach = results[0].scenario.approach
    header = {**header, "length_m": plant.default_parameters.length,
              "approach": ", ".join(f"{k} = {v:g}" for k, v in
                                    dataclasses.asdict(approach).items())}
    plots = []
    if plot_turning_tracks(results, folder / "turning_tracks.png", header["length_m"]):
        plots.append("turning_tracks.png")
    plots += [plot_spiral(r, folder / f"{r.scenario.name}.png")
              for r in results if r.scenario.kind == "spiral"]
    zigzags = [r for r in results if r.scenario.kind == "vertical_zigzag"]
    if zigzags:
        plots.append(plot_vertical_zigzags(zigzags, folder / "vertical_zigzags.png"))
    header = {**header, "plots": plots}
    return {**header, "runs": [r.as_dict() for r in results]}, markdown(results, header)
