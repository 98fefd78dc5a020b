"""`vesselfmu validate`: a surrogate FMU co-simulated against the plant FMU it imitates, with
pass/fail gates for CI.

Before anything is flown the pair is checked from the FMUs themselves: the first must be a
vesselfmu plant FMU, the second a vesselfmu surrogate FMU (pythonfmu or native) of the same
plant, and the surrogate must have the plant's inputs and outputs with the same units. The
campaign is the plant's (:func:`campaign.plant_campaign`, with the plant FMU's own parameters:
its rudder limit, draft and shallowest depth); the gated channels are the surrogate's motion
outputs (:func:`comparison.channels_of`).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

from vesselfmu import plants
from vesselfmu.fmu_build.archive import read_model_card
from vesselfmu.plants import ConfigurationError
from vesselfmu.plants.atomic import OutputKind, atomic_directory
from vesselfmu.surrogates.fmu_runner import read_description
from vesselfmu.validation import campaign, comparison, sensitivity, thresholds
from vesselfmu.validation.accuracy import ahead_errors
from vesselfmu.validation.report import common, surrogate
from vesselfmu.validation.uncertainty import spread_error_correlation

VALIDATION_OUTPUT = OutputKind("validation report folder", folder="validate")


@dataclass(frozen=True)
class ValidationPair:
    """A checked plant FMU and surrogate FMU: the imitated plant, the plant FMU's parameters
    and the channels the replays are compared (and gated) on."""

    plant_fmu: Path
    surrogate_fmu: Path
    plant: plants.Plant
    params: object
    channels: tuple[str, ...]


def _card(path: Path, role: str) -> dict:
    if not path.is_file():
        raise ConfigurationError(f"{role} {path} does not exist or is not a file")
    card = read_model_card(path)
    if card is None:
        raise ConfigurationError(f"{role} {path} is not a vesselfmu FMU (it has no vesselfmu "
                                 "model card, resources/model_card.json)")
    return card


def _variables(path: Path) -> dict[str, tuple[str, str]]:
    """name -> (causality, unit) of an FMU's variables."""
    variables = read_description(path).modelVariables
    return {v.name: (v.causality, v.unit or (v.declaredType.unit if v.declaredType else "") or "")
            for v in variables}


def _interface_differences(plant: dict, surrogate: dict) -> list[str]:
    differences = []
    for name, (causality, unit) in plant.items():
        if causality not in ("input", "output"):
            continue
        if name not in surrogate:
            differences.append(f"the surrogate has no {causality} {name}")
        elif surrogate[name] != (causality, unit):
            differences.append(f"{name} is {causality} [{unit}] in the plant FMU but "
                               f"{surrogate[name][0]} [{surrogate[name][1]}] in the surrogate")
    extra = [n for n, (c, _) in surrogate.items() if c == "input" and n not in plant]
    differences += [f"the surrogate has an input {n} the plant FMU lacks" for n in extra]
    return differences


def plant_parameters(plant, card: dict):
    """The plant FMU's parameters: the plant's defaults with the values on its model card."""
    names = {f.name for f in dataclasses.fields(plant.default_parameters)}
    values = {p["name"]: p["value"] for p in card.get("parameters", []) if p.get("name") in names}
    return plants.base.replace_parameters(plant.default_parameters, values)


def check_pair(plant_fmu, surrogate_fmu) -> ValidationPair:
    """The checked pair (module docstring); :class:`ConfigurationError` says what is wrong."""
    plant_fmu, surrogate_fmu = Path(plant_fmu), Path(surrogate_fmu)
    plant_card = _card(plant_fmu, "plant FMU")
    surrogate_card = _card(surrogate_fmu, "surrogate FMU")
    if plant_card.get("kind") != "plant":
        raise ConfigurationError(f"the first FMU must be a plant FMU: {plant_fmu} is a "
                                 f"{plant_card.get('kind')} FMU of '{plant_card.get('plant')}'")
    if surrogate_card.get("kind") != "surrogate":
        raise ConfigurationError(f"the second FMU must be a surrogate FMU: {surrogate_fmu} is a "
                                 f"{surrogate_card.get('kind')} FMU of "
                                 f"'{surrogate_card.get('plant')}'")
    if surrogate_card.get("plant") != plant_card.get("plant"):
        raise ConfigurationError(f"{surrogate_fmu} is a surrogate of "
                                 f"'{surrogate_card.get('plant')}'"
                                 f", not of the plant FMU's '{plant_card.get('plant')}' "
                                 f"({plant_fmu}); compare a surrogate with its own plant")
    differences = _interface_differences(_variables(plant_fmu), _variables(surrogate_fmu))
    if differences:
        raise ConfigurationError(f"the interfaces of {plant_fmu} and {surrogate_fmu} differ: "
                                 + "; ".join(differences))
    plant = plants.get_plant(plant_card["plant"])
    return ValidationPair(plant_fmu, surrogate_fmu, plant, plant_parameters(plant, plant_card),
                          comparison.channels_of(plant))


def surrogate_section(name: str, comparisons, folder: Path, length: float, channels,
                      title: str | None = None, intro: str = "", one_step=None,
                      yardstick=None) -> str:
    """What `vesselfmu validate` reports of one surrogate's comparisons with the plant: its
    plots written into ``folder`` and its Markdown section titled ``title``, opening with
    ``intro``, linking the plots. ``one_step`` = (the Python surrogate, horizon [s]) adds to each
    comparison its one-step-ahead errors over the plant's run
    (:func:`validation.accuracy.ahead_errors`); ``yardstick`` = (plant, its sensitivities from
    :func:`validation.sensitivity.coefficient_sensitivities`) adds each zig-zag's equivalent
    coefficient error."""
    if yardstick is not None:
        plant, sensitivities = yardstick
        equivalent = sensitivity.equivalent_errors(comparisons, sensitivities)
        for c in comparisons:
            if (label := sensitivity.run_label(c)) in equivalent:
                c["equivalent_coefficient_error"] = {
                    "coefficients": list(plant.yaw_sway_coefficients),
                    "percent": equivalent[label]}
    if one_step is not None:
        model, horizon = one_step
        for c in comparisons:
            errors = ahead_errors(model, c["reference"], horizon)
            c["one_step_ahead"] = {"horizon_s": horizon,
                                   "errors": {ch: errors[ch] for ch in channels if ch in errors}}
    plots = surrogate.plots(name, comparisons, folder, length)
    section = surrogate.markdown(name, comparisons, title=title, intro=intro)
    return section + "\n" + "\n".join(f"![{p}]({p})" for p in plots) + "\n"


def validate_surrogate(plant_fmu, surrogate_fmu, name: str, pairs, length: float, folder: Path,
                       step: float = 0.1, progress=None, channels=comparison.CHANNELS,
                       title: str | None = None, intro: str = "",
                       one_step=None, plant_model=None) -> tuple[list, str]:
    """Compare one surrogate FMU with the plant FMU; (comparisons, :func:`surrogate_section`).
    ``plant_model`` = (the plant, the plant FMU's parameters) adds the equivalent coefficient
    errors."""
    comparisons = comparison.compare(plant_fmu, surrogate_fmu, pairs, length, step=step,
                                     progress=progress, channels=channels)
    yardstick = None
    if plant_model is not None:
        plant, params = plant_model
        yardstick = (plant, sensitivity.coefficient_sensitivities(plant, params, comparisons))
    return comparisons, surrogate_section(name, comparisons, folder, length, channels, title,
                                          intro, one_step, yardstick)


def run_validation(pair: ValidationPair, output, limits: dict, manoeuvres=None,
                   depth_ratios=None, step: float = 0.1, progress=None,
                   force: bool = False) -> bool:
    """Compare the checked ``pair`` on the plant's campaign, write the report into ``output``;
    True when every gate in ``limits`` ({channel: percent}) passes."""
    progress = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    pairs = campaign.plant_campaign(pair.plant, pair.params, manoeuvres, depth_ratios)
    name = pair.surrogate_fmu.stem
    with atomic_directory(Path(output), VALIDATION_OUTPUT, force) as folder:
        comparisons, section = validate_surrogate(pair.plant_fmu, pair.surrogate_fmu, name,
                                                  pairs, pair.params.length, folder, step,
                                                  progress, pair.channels,
                                                  plant_model=(pair.plant, pair.params))
        gates = thresholds.evaluate(comparisons, limits)
        lines = ["| channel | worst max|e|/max|y| [%] | limit [%] | result |", "|---|---|---|---|"]
        lines += [f"| {g['channel']} | {g['worst_percent']:.3f} | {g['limit_percent']:g} | "
                  f"{'pass' if g['passed'] else 'FAIL'} |" for g in gates]
        (folder / "report.md").write_text(
            f"# Validation of {pair.surrogate_fmu.name} against {pair.plant_fmu.name}\n\n"
            + ("## Gates\n\n" + "\n".join(lines) + "\n\n" if gates else "") + section)
        (folder / "report.json").write_text(common.json_text(
            {"plant": pair.plant.name, "plant_fmu": str(pair.plant_fmu),
             "surrogate_fmu": str(pair.surrogate_fmu), "gates": gates,
             "comparisons": surrogate.document(comparisons),
             "spread_error_correlation": spread_error_correlation(comparisons)}))
    for gate in gates:
        print(f"{gate['channel']:6s} worst {gate['worst_percent']:9.3f} %  limit "
              f"{gate['limit_percent']:g} %  {'pass' if gate['passed'] else 'FAIL'}")
    print(f"report written to {output}/report.md")
    return all(g["passed"] for g in gates)
