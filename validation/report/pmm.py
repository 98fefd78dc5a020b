"""The report of the captive (PMM) job: correlation and NRMSE of the force surrogate per
split, linear derivatives of plant and surrogate, and a plot of test runs."""

from __future__ import annotations

from pathlib import Path

from .common import plt, save


def markdown(comparison: dict) -> str:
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


def plot(comparison: dict, path: Path) -> str:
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
    return save(figure, path)


def document(comparison: dict) -> dict:
    return {k: comparison[k] for k in ("pooled", "test_runs", "derivatives", "identifier")}
