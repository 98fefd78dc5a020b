"""The ``vesselfmu`` command line.

  vesselfmu run [--plant tanker] [-o vesselfmu-out] [--quick] [--manoeuvre zigzag20_20 ...]
                [--depth-ratio deep ...]                 build the FMU, fly the campaign, report
  vesselfmu build-plant tanker -o tanker.fmu [--native [--platforms linux64,win64]]
                                                     build a plant FMU (--native: compiled C)
  vesselfmu train --identifier mdrbfn --recipe seed000 -o model.onnx
                                                      identify a surrogate, export ONNX
  vesselfmu train --identifier abkowitz --vessel vessel.toml --trial runs/ -o model.onnx
                                                      identify one from recorded trials
  vesselfmu build-surrogate model.onnx -o tanker_mdrbfn.fmu [--native [--precision float32]]
                                                      build a surrogate FMU (--native: compiled C,
                                                      no Python or onnxruntime on the host)
  vesselfmu validate PLANT.fmu SURROGATE.fmu [--max-error psi=2 ...] [--thresholds t.toml]
                                                      compare them; exit 1 on a failed gate
  vesselfmu validate --trial run.csv SURROGATE.fmu    replay recorded trials on the surrogate
  vesselfmu host-env FMU                              what a non-Python host needs for the FMU;
                                                      exit 1 when something is missing here
  vesselfmu check FMU [--tolerance 1e-6]              replay the FMU's reference experiments;
                                                      exit 1 when one fails
  vesselfmu system plant.fmu [surrogate.fmu] [--heading DEG] -o DIR
                                                      an OSP and SSP system of the vessel
                                                      steered by an autopilot FMU
  vesselfmu plants                                    list the plants
  vesselfmu make-trials -o trials [--seed 0] [--no-wind] [--no-noise] [--true-wind]
                                                      write synthetic recorded trials (KVLCC2)
  vesselfmu campaign campaign.toml -o DIR [--workers N | --scheduler ADDRESS]
                                                      fly a matrix of runs on a plant FMU
                                                      against surrogate FMUs on Dask
  vesselfmu sweep sweep.toml -o DIR [--workers N | --scheduler ADDRESS]
                                                      train, build and validate every point of
                                                      a sweep; table, report, Pareto plot

Exit codes: 0 success; 1 a simulation failed, a trained model was refused (its free run
diverged), a validation gate failed or a host lacks what an FMU needs; 2 bad input (unknown
name, impossible value, an output that may not be written), with a message naming the problem
and what is allowed; 130 interrupted (SIGINT, Ctrl-C); 143 terminated (SIGTERM). Every check
on the input is made before any work starts; an interrupted or failed command leaves nothing
half-written.
"""

from __future__ import annotations

import _thread
import argparse
import json
import math
import os
import signal
import sys
import threading
from pathlib import Path

# Here only what the parser and the checks made before any work need, all of it quick to import;
# each command imports its machinery (the jobs, and with them torch, onnx, scipy.signal,
# matplotlib, Dask) in its own function, so that `vesselfmu --help`, `vesselfmu plants` and a
# refused command line start in a fraction of a second. tests/test_cli.py checks it.
from vesselfmu import plants
from vesselfmu.fmu_build import toolchains
from vesselfmu.fmu_build.archive import FMU_OUTPUT, read_model_card
from vesselfmu.fmu_build.builder import runs_fmu_code
from vesselfmu.pipelines.defaults import (CAMPAIGN_DEFAULT_OUTPUT, DEFAULT_PLANT,
                                          RUN_DEFAULT_OUTPUT, VALIDATE_DEFAULT_OUTPUT)
from vesselfmu.plants.atomic import check_output
from vesselfmu.surrogates.datasets import (MAXIMUM_SAMPLES, MINIMUM_SAMPLES, default_recipe,
                                           recipe_for)
from vesselfmu.surrogates.ensemble import MAXIMUM_MEMBERS
from vesselfmu.surrogates.errors import UnfitModelError
from vesselfmu.surrogates.identifiers import IDENTIFIERS, make_identifier
from vesselfmu.surrogates import synthetic_trials
from vesselfmu.surrogates.vessel import VesselDescription
from vesselfmu.validation import thresholds
from vesselfmu.validation.campaign import STANDARD_MANOEUVRES, plant_campaign
from vesselfmu.validation.cosim import SimulationError
from vesselfmu.validation.reference import DEFAULT_TOLERANCE

USAGE_ERROR = 2


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived: unwind (atomic outputs remove their temporaries), then exit
    with 128 + the signal number."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


_RECEIVED: list[int] = []


def _on_signal(signum, frame):
    """Unwind on SIGINT and SIGTERM (clean-ups hold further signals back,
    :func:`plants.atomic.signals_held`). Raised inside a pythonfmu FMU's Python code, the
    exception would end in pythonfmu (fmi2Fatal, the signal lost): there the signal is
    delivered again 10 ms later, until it arrives between FMU calls."""
    _RECEIVED.append(signum)
    if runs_fmu_code(frame):
        retry = threading.Timer(0.01, _thread.interrupt_main, (signum,))
        retry.daemon = True
        retry.start()
        return
    raise Interrupted(signum)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _parameter(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    number = _number(value)
    if not sep or not name or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"expected NAME=NUMBER, got '{text}'")
    return name, number


def _hyper_parameter(text: str) -> tuple[str, object]:
    name, sep, value = text.partition("=")
    try:
        parsed, valid = json.loads(value), True  # null is a value (e.g. depth_breakpoint=null)
    except json.JSONDecodeError:
        parsed, valid = None, False
    if not sep or not name or not valid:
        raise argparse.ArgumentTypeError(f"expected NAME=JSON (e.g. hidden=[10,8,5]), got '{text}'")
    return name, tuple(parsed) if isinstance(parsed, list) else parsed


def _step(text: str) -> float:
    value = _number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"communication step must be a number > 0 s, got '{text}'")
    return value


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"the number of workers must be an integer >= 1 (1: in "
                                         f"this process), got '{text}'")
    return value


def _members(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAXIMUM_MEMBERS:
        raise argparse.ArgumentTypeError(f"ensemble size must be an integer from 1 (a single "
                                         f"model) to {MAXIMUM_MEMBERS}, got '{text}'")
    return value


def _depth_ratio(text: str) -> float | None:
    if text == "deep":
        return None
    value = _number(text)
    if not (math.isfinite(value) and value > 1.0):
        raise argparse.ArgumentTypeError(f"depth ratio must be 'deep' or a number h/T > 1, got "
                                         f"'{text}'")
    return value


def _output_options(command, help_text: str, default: str | None = None) -> None:
    if default is None:
        command.add_argument("-o", "--output", required=True, help=help_text)
    else:
        command.add_argument("-o", "--output", default=default,
                             help=f"{help_text} (default ./{default})")
    command.add_argument("--force", action="store_true",
                         help="write even where something that vesselfmu did not write exists "
                              "(a file is replaced; in a folder, entries of other names are kept)")


def _native_options(command, what: str) -> None:
    command.add_argument("--native", action="store_true",
                         help=f"compile {what} and the FMI API to C (needs a C compiler "
                              "here; the FMU then needs no Python on the host)")
    command.add_argument("--fmi-version", default="2", metavar="{2,3}",
                         help="FMI version of the FMU (default 2; 3 needs --native: FMI 3.0 "
                              "co-simulation)")
    command.add_argument("--platforms", default=",".join(toolchains.DEFAULT_PLATFORMS),
                         help="with --native, the binaries to build, comma separated (default "
                              f"%(default)s; allowed: {', '.join(toolchains.TOOLCHAINS)}); a "
                              "platform whose cross compiler is missing is named and left out")


def _note(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _reference_option(command) -> None:
    command.add_argument("--no-references", action="store_true",
                         help="leave out the reference experiments (the standard manoeuvres "
                              "flown on the FMU, replayable with 'vesselfmu check')")


def _engine_options(command) -> None:
    """Where a command's runs go (validation.engine): local workers or an existing cluster."""
    command.add_argument("--workers", type=_workers, metavar="N",
                         help="local Dask worker processes, one thread each (1: in this "
                              "process, without Dask; default: one per core)")
    command.add_argument("--scheduler", metavar="ADDRESS",
                         help="run on the existing Dask cluster at this address "
                              "(tcp://host:8786) instead of local workers")


def _campaign_options(command) -> None:
    command.add_argument("--manoeuvre", dest="manoeuvres", action="append", metavar="NAME",
                         help="turn<rudder deg> or zigzag<rudder>_<heading>, each flown to both "
                              "sides, at most the plant's rudder limit; repeatable (default: "
                              f"{' '.join(STANDARD_MANOEUVRES)}; ships only)")
    command.add_argument("--depth-ratio", dest="depth_ratios", action="append",
                         type=_depth_ratio, metavar="H/T",
                         help="'deep' (1000 m) or water depth / draft; repeatable (default: "
                              "deep 2.0 1.2, those the plant accepts; ships only)")
    command.add_argument("--step", type=_step, default=0.1, help="communication step [s] (0.1)")


def parser() -> argparse.ArgumentParser:
    main = argparse.ArgumentParser(prog="vesselfmu", description=__doc__.split("\n\n")[0])
    commands = main.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="build the plant FMU, fly the standard campaign, report")
    run.add_argument("--plant", default=DEFAULT_PLANT, help=f"plant (default {DEFAULT_PLANT})")
    _output_options(run, "output folder", RUN_DEFAULT_OUTPUT)
    run.add_argument("--quick", action="store_true",
                     help="the reduced job: turn35 and zigzag10_10, deep and h/T 1.2, a fifth of "
                          "the training samples, a smaller PMM matrix")
    _campaign_options(run)
    build = commands.add_parser("build-plant", help="build a plant FMU")
    build.add_argument("plant", help="plant name (see 'vesselfmu plants')")
    _output_options(build, "FMU file to write (.fmu)")
    build.add_argument("--captive", action="store_true",
                       help="the captive (PMM) model: kinematics in, forces X, Y, N out")
    _native_options(build, "the plant's equations")
    _reference_option(build)
    build.add_argument("--set", dest="parameters", type=_parameter, action="append", default=[],
                       metavar="NAME=VALUE", help="override a plant parameter (SI units)")
    surrogate = commands.add_parser("build-surrogate", help="build a surrogate FMU from ONNX")
    surrogate.add_argument("model", help="ONNX file written by 'vesselfmu train'")
    _output_options(surrogate, "FMU file to write (.fmu)")
    _native_options(surrogate, "the step graph")
    surrogate.add_argument("--precision", default="float64", choices=toolchains.PRECISIONS,
                           help="with --native, the step graph's arithmetic (default float64: "
                                "the ONNX graph's numbers to rounding; float32: the products by "
                                "weight matrices and tanh in single precision, faster, about "
                                "1e-7 relative in the learned accelerations)")
    _reference_option(surrogate)
    validate = commands.add_parser(
        "validate", help="co-simulate a surrogate FMU against its plant FMU, or replay recorded "
                         "trials on it (--trial); exit 1 when a threshold fails")
    validate.add_argument("fmus", nargs="+", metavar="FMU",
                          help="PLANT.fmu SURROGATE.fmu (a plant FMU and a surrogate FMU of the "
                               "same plant), or SURROGATE.fmu alone with --trial")
    validate.add_argument("--trial", dest="trials", action="append", metavar="CSV",
                          help="replay this recorded trial (a CSV file, a folder of them or a "
                               "glob pattern; repeatable) on the surrogate FMU from its first "
                               "recorded state, instead of flying the campaign on a plant FMU")
    validate.add_argument("--water-depth", type=_number,
                          help="depth [m] for trials without a water_depth column")
    validate.add_argument("--max-error", dest="max_errors", action="append", default=[],
                          metavar="CHANNEL=PERCENT",
                          help="worst replay max|e|/max|y| allowed for a channel (the "
                               "surrogate's motion outputs and speed); repeatable")
    validate.add_argument("--thresholds", help="TOML file with a [max_error] table")
    _output_options(validate, "report folder", VALIDATE_DEFAULT_OUTPUT)
    _campaign_options(validate)
    train = commands.add_parser("train", help="identify a surrogate and export it to ONNX")
    train.add_argument("--plant", help="plant simulated by the recipe, or whose trials --trial "
                                       "gives (the surrogate takes its interface, actuators and "
                                       f"draft; default {DEFAULT_PLANT} for a recipe)")
    train.add_argument("--vessel", help="vessel.toml of a vessel with no plant in vesselfmu, "
                                        "whose trials --trial gives (docs/trials.md)")
    train.add_argument("--identifier", required=True, help="one of: " + ", ".join(IDENTIFIERS))
    train.add_argument("--recipe", help="the plant's recipes (docs/surrogates.md); 'random' is "
                       "its kind's own random excitation (default: seed000 for the tanker, random "
                       "for the others)")
    _output_options(train, "ONNX file to write (.onnx)")
    train.add_argument("--samples", type=int, help=f"samples in the dataset, {MINIMUM_SAMPLES} "
                                                   "or more (recipe default)")
    train.add_argument("--seed", type=int, help="random seed of the recipe, >= 0")
    train.add_argument("--fmu", help="run the recipe on this plant FMU instead of the Python plant")
    train.add_argument("--trial", dest="trials", action="append", metavar="CSV",
                       help="identify from recorded trials instead of a recipe: a CSV file, a "
                            "folder of them or a glob pattern; repeatable, each file a run of "
                            "its own")
    train.add_argument("--validation-trial", dest="validation_trials", action="append",
                       metavar="CSV", help="a trial held out for model selection (repeatable; "
                                           "default: a split by whole runs)")
    train.add_argument("--water-depth", type=_number,
                       help="depth [m] for trials without a water_depth column")
    train.add_argument("--sample-time", type=_number,
                       help="resample the trials to this sample time [s] (default theirs)")
    train.add_argument("--set", dest="hyper_parameters", type=_hyper_parameter, action="append",
                       default=[], metavar="NAME=JSON", help="identifier hyper-parameter")
    train.add_argument("--ensemble", type=_members, default=1, metavar="N",
                       help="train N members (seeds and block-bootstrap resamples); the FMU "
                            "outputs their mean and the spread of u, v, r (default 1)")
    host = commands.add_parser("host-env", help="print and check what a non-Python host needs "
                                                "to run an FMU")
    host.add_argument("fmu")
    check = commands.add_parser(
        "check", help="replay the reference experiments an FMU carries (FMI-LS-REF) and report "
                      "pass or fail against its stored results; exit 1 when one fails")
    check.add_argument("fmu", metavar="FMU", help="an FMU built by vesselfmu")
    check.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                       help="largest difference allowed, relative to each output's largest "
                            "magnitude in the reference (default %(default)g)")
    system = commands.add_parser(
        "system", help="write a co-simulation system (OSP system structure, SSP) of a vessel "
                       "FMU steered by an autopilot FMU vesselfmu builds, with a surrogate "
                       "beside it")
    system.add_argument("fmus", nargs="+", metavar="FMU",
                        help="the vessel's plant FMU, then optionally a surrogate FMU of it")
    _output_options(system, "output folder", "vesselfmu-system")
    system.add_argument("--autopilot", default="heading", choices=["heading"],
                        help="the controller (default %(default)s: PID heading and shaft speed "
                             "set point)")
    system.add_argument("--heading", type=float, default=0.0, metavar="DEG",
                        help="heading set point [deg, clockwise from north] (default 0)")
    system.add_argument("--shaft-speed", type=float, default=None, metavar="RPM",
                        help="shaft speed set point [rpm] (default: the vessel's approach)")
    system.add_argument("--step", type=float, default=0.1, help="communication step [s]")
    system.add_argument("--stop-time", type=float, default=1000.0,
                        help="the system's default experiment end [s] (default %(default)g)")
    commands.add_parser("plants", help="list the plants")
    trials = commands.add_parser(
        "make-trials", help="write synthetic recorded trials (random training runs, zig-zag and "
                            "turning test runs, vessel.toml, trials.json) of a model ship")
    _output_options(trials, "output folder")
    trials.add_argument("--plant", default="kvlcc2",
                        help="plant (allowed: " + ", ".join(synthetic_trials.SUPPORTED_PLANTS)
                             + "; default kvlcc2)")
    trials.add_argument("--seed", type=int, default=0, help="random seed, >= 0 (default 0)")
    trials.add_argument("--training-runs", type=int, default=synthetic_trials.DEFAULT_TRAINING_RUNS,
                        metavar="N", help="random training runs, 0 to "
                        f"{synthetic_trials.MAXIMUM_TRAINING_RUNS} (default "
                        f"{synthetic_trials.DEFAULT_TRAINING_RUNS})")
    trials.add_argument("--sample-time", type=_number, default=0.1, metavar="S",
                        help="logging interval [s] (default 0.1: 10 Hz)")
    trials.add_argument("--no-wind", action="store_true", help="calm: no wind on the model")
    trials.add_argument("--no-noise", action="store_true",
                        help="the true states: no sensor noise, no frozen GNSS fixes")
    trials.add_argument("--true-wind", action="store_true",
                        help="write the true wind (wind_speed, wind_direction) instead of the "
                             "apparent wind an on-board anemometer measures")
    campaign = commands.add_parser(
        "campaign", help="fly a campaign file's matrix of runs on a plant FMU against surrogate "
                         "FMUs on Dask: one results table, heat maps, report (resumable)")
    campaign.add_argument("spec", help="the campaign file, TOML (docs/campaigns.md)")
    _output_options(campaign, "campaign folder (resumed when it holds an earlier run of the "
                              "campaign)", CAMPAIGN_DEFAULT_OUTPUT)
    _engine_options(campaign)
    sweep = commands.add_parser(
        "sweep", help="train, build and validate every point of a sweep spec (identifiers x "
                      "hyper-parameters x recipes x samples x seeds): table, report, Pareto plot")
    sweep.add_argument("spec", help="the sweep spec, a TOML file (docs/sweeps.md)")
    _output_options(sweep, "sweep folder (resumed when it holds an earlier run of the sweep)")
    _engine_options(sweep)
    return main


class ProgressBar:
    """A one-line progress bar on standard error (a line per tenth when not a terminal)."""

    def __init__(self, label: str, width: int = 30):
        self.label, self.width, self.shown = label, width, -1
        self.interactive = sys.stderr.isatty()

    def __call__(self, fraction: float, message: str) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        if self.interactive:
            filled = int(round(fraction * self.width))
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                             f"{100 * fraction:5.1f}% {message[:60]:<60}")
            sys.stderr.flush()
        elif int(fraction * 10) > self.shown:
            self.shown = int(fraction * 10)
            print(f"{self.label} [{100 * fraction:5.1f}%] {message}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.interactive:
            sys.stderr.write("\n")


def _refuse(message: str):
    raise plants.ConfigurationError(message)


def _csv_header(path) -> list[str]:
    try:
        with open(path, encoding="utf-8", errors="replace") as handle:
            return [name.strip() for name in handle.readline().split(",")]
    except OSError:
        return []


def _trial_source(arguments) -> tuple[plants.Plant | None, VesselDescription | None, str]:
    """Check the trial options of ``train``; (plant or None, vessel or None, what the data
    are)."""
    from vesselfmu.surrogates.trials import expand_trial_paths

    given = [option for option, value in (("--fmu", arguments.fmu),
                                          ("--recipe", arguments.recipe),
                                          ("--samples", arguments.samples),
                                          ("--seed", arguments.seed)) if value is not None]
    if given:
        _refuse(f"--trial identifies from recorded trials: it cannot be combined with "
                f"{', '.join(given)} (they set up a simulated recipe)")
    if (arguments.plant is None) == (arguments.vessel is None):
        _refuse("recorded trials need the vessel they come from: give --plant NAME (a plant of "
                "vesselfmu, 'vesselfmu plants') or --vessel vessel.toml (a vessel with no plant "
                "here, docs/trials.md), not both" if arguments.plant else
                "recorded trials need the vessel they come from: give --plant NAME (a plant of "
                "vesselfmu, 'vesselfmu plants') or --vessel vessel.toml (its length, draft and "
                "actuator limits, docs/trials.md)")
    plant = vessel = None
    if arguments.vessel is not None:
        vessel = VesselDescription.read(arguments.vessel)
        shallowest = vessel.draft
    else:
        plant = plants.get_plant(arguments.plant)
        shallowest = getattr(plant.default_parameters, "minimum_water_depth", 0.0)
    depth = arguments.water_depth
    if depth is not None and not (math.isfinite(depth) and depth > shallowest):
        _refuse(f"--water-depth must be a finite depth in m greater than {shallowest:g} m (the "
                f"shallowest water of the vessel), got {depth:g}")
    if depth is None and vessel is not None:
        arguments.water_depth = vessel.depth
    sample_time = arguments.sample_time
    if sample_time is not None and not (math.isfinite(sample_time) and sample_time > 0):
        _refuse(f"--sample-time must be a number > 0 s, got {sample_time:g}")
    arguments.trials = expand_trial_paths(arguments.trials)
    arguments.validation_trials = expand_trial_paths(arguments.validation_trials or [])
    for path in arguments.trials + arguments.validation_trials:
        if depth is not None and "water_depth" in _csv_header(path):
            _refuse(f"--water-depth is for trials without a water_depth column; {path} has one")
    count = len(arguments.trials) + len(arguments.validation_trials)
    name = vessel.name if vessel is not None else plant.name
    return plant, vessel, f"reading {count} trial{'s' if count > 1 else ''} of {name}"


def _training_source(arguments) -> tuple[plants.Plant, str]:
    """Check the recipe options of ``train`` against each other; (plant, what the data come
    from)."""
    for option, value in (("--water-depth", arguments.water_depth),
                          ("--validation-trial", arguments.validation_trials),
                          ("--sample-time", arguments.sample_time),
                          ("--vessel", arguments.vessel)):
        if value is not None:
            _refuse(f"{option} applies to --trial (recorded trials); a recipe sets its own "
                    "depths and sample time on a plant (--plant)")
    plant = plants.get_plant(arguments.plant or DEFAULT_PLANT)
    arguments.recipe = arguments.recipe or default_recipe(plant)
    recipe, _ = recipe_for(arguments.recipe, plant)
    if arguments.samples is not None and not (MINIMUM_SAMPLES <= arguments.samples
                                              <= MAXIMUM_SAMPLES):
        _refuse(f"--samples must be between {MINIMUM_SAMPLES} (the fewest the training, "
                f"validation and test split takes) and {MAXIMUM_SAMPLES}, got {arguments.samples}")
    if arguments.seed is not None and arguments.seed < 0:
        _refuse(f"--seed must be an integer >= 0, got {arguments.seed}")
    if arguments.fmu is None:
        return plant, f"simulating recipe {recipe} on the Python {plant.name} plant"
    fmu = Path(arguments.fmu)
    if not fmu.is_file():
        _refuse(f"--fmu {fmu} does not exist or is not a file")
    card = read_model_card(fmu)
    if card is not None and (card.get("kind"), card.get("plant")) != ("plant", plant.name):
        _refuse(f"--fmu {fmu} is a {card.get('kind')} FMU of '{card.get('plant')}', not a plant "
                f"FMU of '{plant.name}' (--plant); give --plant {card.get('plant')} or the "
                f"{plant.name} plant FMU")
    return plant, f"simulating recipe {recipe} on the FMU {fmu.name} (a {plant.name} plant)"


def _train(arguments) -> None:
    from vesselfmu.surrogates.training import ONNX_OUTPUT, load_data, save, train_surrogate

    make_identifier(arguments.identifier, **dict(arguments.hyper_parameters))  # fail fast
    vessel = parts = None
    if arguments.trials:
        plant, vessel, what = _trial_source(arguments)
    else:
        plant, what = _training_source(arguments)
    check_output(arguments.output, ONNX_OUTPUT, arguments.force)
    print(what, file=sys.stderr, flush=True)
    if arguments.trials:
        from vesselfmu.surrogates.trials import load_trials  # (scipy.signal)

        trials = load_trials(arguments.trials, arguments.validation_trials,
                             water_depth=arguments.water_depth,
                             sample_time=arguments.sample_time)
        dataset, parts = trials.dataset, trials.parts
    else:
        settings = {k: v for k, v in (("samples", arguments.samples), ("seed", arguments.seed))
                    if v is not None}
        dataset = load_data(arguments.recipe, plant=plant, fmu=arguments.fmu, **settings)
    bar = ProgressBar(f"training {arguments.identifier}")
    try:
        result = train_surrogate(arguments.identifier, dataset, plant=plant,
                                 hyper_parameters=dict(arguments.hyper_parameters), progress=bar,
                                 ensemble=arguments.ensemble, parts=parts, vessel=vessel)
    finally:
        bar.close()
    save(result, arguments.output, arguments.force)
    summary = result.surrogate.summary
    members = len(result.surrogate.members)
    print(f"identifier      {arguments.identifier} {result.surrogate.identifier.get_params()}"
          + (f", ensemble of {members} members" if members > 1 else ""))
    print(f"dataset         {dataset.recipe.get('name')}: {len(dataset)} samples at "
          f"{dataset.sample_time:g} s, sha256 {dataset.sha256()[:16]}")
    if arguments.trials:
        for line in _conditioning_lines(trials.report):
            print(line)
    print(f"training        {result.seconds:.1f} s; " + ", ".join(
        _summary_item(k, v) for k, v in summary.items()))
    for part, m in result.metrics.items():
        print(f"{part:<15} free-run NRMSE {m['free_run_nrmse']:.4g}; one-step NMSE "
              f"{', '.join(result.surrogate.vehicle.learned)} "
              + ", ".join(f"{v:.3g}" for v in m["one_step_nmse"]))
    print(f"written         {arguments.output}")


def _conditioning_lines(report: dict) -> list[str]:
    """What the conditioning of recorded trials did, for the console."""
    split = report["split"]
    smoothing = report["smoothing"]
    resampled = ("" if report["sample_time"] == report["native_sample_time"] else
                 f", resampled from {report['native_sample_time']:g} s")
    roles = ("1 file, split into segments for training, validation and test" if split is None
             else f"{len(report['files'])} files: {split['train']} to train on, "
                  f"{split['validation']} for validation, {split['test']} for test"
                  f"{' (--validation-trial)' if report['validation_files'] else ' (whole runs)'}")
    return [f"trials          {roles}",
            f"conditioning    Savitzky-Golay order {smoothing['order']}, window "
            f"{smoothing['window_s']:g} s (leave-one-out cross-validation){resampled}; "
            f"{report['frozen_fixes']} frozen position fixes interpolated, "
            f"{report['long_freezes']} long freezes masking {report['masked_samples']} samples"]


def _summary_item(name: str, value) -> str:
    """One entry of a training summary for the console (nested tables by their size)."""
    if isinstance(value, float):
        return f"{name} {value:.4g}"
    if isinstance(value, (dict, list)):
        entries = value.values() if isinstance(value, dict) else value
        if any(isinstance(v, (dict, list)) for v in entries):
            return f"{name}: {len(value)} (in the model's metadata)"
    return f"{name} {value}"


def _run(arguments) -> None:
    from vesselfmu.pipelines.main_job import RUN_OUTPUT, job_campaign, run_main_job

    plant = plants.get_plant(arguments.plant)
    job_campaign(plant, arguments.manoeuvres, arguments.depth_ratios, arguments.quick)
    check_output(arguments.output, RUN_OUTPUT, arguments.force)
    run_main_job(plant, arguments.output, step=arguments.step,
                 manoeuvres=arguments.manoeuvres, depth_ratios=arguments.depth_ratios,
                 quick=arguments.quick, force=arguments.force)


def _validate_trials(arguments) -> int:
    from vesselfmu.pipelines import trial_validate_job, validate_job
    from vesselfmu.surrogates.trials import expand_trial_paths

    if len(arguments.fmus) != 1:
        _refuse(f"--trial replays recorded trials on one surrogate FMU; got {len(arguments.fmus)}"
                f" FMUs ({' '.join(arguments.fmus)})")
    for option, value in (("--manoeuvre", arguments.manoeuvres),
                          ("--depth-ratio", arguments.depth_ratios)):
        if value:
            _refuse(f"{option} sets up the campaign flown on a plant FMU; with --trial the "
                    "recorded runs are replayed as they are")
    depth = arguments.water_depth
    if depth is not None and not (math.isfinite(depth) and depth > 0):
        _refuse(f"--water-depth must be a finite depth > 0 m, got {depth:g}")
    fmu = arguments.fmus[0]
    trial_validate_job.surrogate_length(fmu)
    trials = expand_trial_paths(arguments.trials)
    limits = thresholds.parse(arguments.max_errors, arguments.thresholds,
                              trial_validate_job.CHANNELS)
    check_output(arguments.output, validate_job.VALIDATION_OUTPUT, arguments.force)
    passed = trial_validate_job.run_trial_validation(fmu, trials, arguments.output, limits,
                                                     water_depth=depth, force=arguments.force)
    return 0 if passed else 1


def _validate(arguments) -> int:
    from vesselfmu.pipelines import validate_job

    if arguments.trials:
        return _validate_trials(arguments)
    if arguments.water_depth is not None:
        _refuse("--water-depth applies to --trial (recorded trials without a water_depth "
                "column); the campaign sets its own depths")
    if len(arguments.fmus) != 2:
        _refuse(f"validate needs a plant FMU and a surrogate FMU (or --trial and one surrogate "
                f"FMU); got {len(arguments.fmus)} FMU{'s' if len(arguments.fmus) > 1 else ''}")
    pair = validate_job.check_pair(*arguments.fmus)
    limits = thresholds.parse(arguments.max_errors, arguments.thresholds, pair.channels)
    plant_campaign(pair.plant, pair.params, arguments.manoeuvres, arguments.depth_ratios)
    check_output(arguments.output, validate_job.VALIDATION_OUTPUT, arguments.force)
    passed = validate_job.run_validation(pair, arguments.output, limits,
                                         manoeuvres=arguments.manoeuvres,
                                         depth_ratios=arguments.depth_ratios,
                                         step=arguments.step, force=arguments.force)
    return 0 if passed else 1


def _make_trials(arguments) -> None:
    settings = {"plant": arguments.plant, "seed": arguments.seed,
                "training_runs": arguments.training_runs, "sample_time": arguments.sample_time}
    synthetic_trials.check_settings(**settings)
    check_output(arguments.output, synthetic_trials.TRIALS_OUTPUT, arguments.force)
    bar = ProgressBar("making trials")
    try:
        written = synthetic_trials.make_trials(
            arguments.output, wind=not arguments.no_wind, noise=not arguments.no_noise,
            true_wind=arguments.true_wind, force=arguments.force, progress=bar, **settings)
    finally:
        bar.close()
    runs = sum(path.suffix == ".csv" for path in written)
    print(f"written         {arguments.output}: {runs} trial CSV files, "
          f"{', '.join(p.name for p in written if p.suffix != '.csv')}")


def _sweep(arguments) -> None:
    from vesselfmu.pipelines import sweep_job
    from vesselfmu.validation.sweep import read_spec

    spec = read_spec(arguments.spec)
    sweep_job.check_sweep(spec, arguments.output, arguments.workers, arguments.scheduler,
                          arguments.force)
    report = sweep_job.run_sweep(spec, arguments.output, workers=arguments.workers,
                                 scheduler=arguments.scheduler, force=arguments.force)
    counts = report["counts"]
    print(f"points          {report['points']}: {counts['ok']} validated, {counts['refused']} "
          f"refused, {counts['failed']} failed")
    for name, points in report["pareto"].items():
        print(f"pareto {name.replace('_', ' '):<8} {', '.join(points) or 'none'}")
    print(f"written         {arguments.output}")


def _campaign(arguments) -> int:
    from vesselfmu.pipelines import campaign_job

    try:
        document = campaign_job.run_campaign(arguments.spec, arguments.output,
                                             workers=arguments.workers,
                                             scheduler=arguments.scheduler, force=arguments.force)
    except campaign_job.PlantRunsFailed as error:
        print(f"vesselfmu: {error}", file=sys.stderr)
        return 1
    failed = len(document["failed_runs"])
    print(f"campaign        {document['runs']} runs x {len(document['surrogates'])} surrogate "
          f"FMUs: {document['rows']} rows, {failed} with a failure")
    print(f"written         {arguments.output}")
    return 0


def _build_surrogate(arguments) -> None:
    from vesselfmu.fmu_build import native
    from vesselfmu.fmu_build.builder import build_surrogate_fmu
    from vesselfmu.pipelines import reference_job

    check_output(arguments.output, FMU_OUTPUT, arguments.force)
    built = build_surrogate_fmu(arguments.model, arguments.output, native=arguments.native,
                                force=arguments.force,
                                platforms=toolchains.parse_platforms(arguments.platforms),
                                fmi_version=native.parse_fmi_version(arguments.fmi_version),
                                precision=arguments.precision)
    if not arguments.no_references:
        reference_job.with_references(built, model=arguments.model, progress=_note)
    print(built)


def _build_plant(arguments) -> None:
    from vesselfmu.fmu_build import native
    from vesselfmu.fmu_build.builder import build_plant_fmu
    from vesselfmu.pipelines import reference_job

    plant = plants.get_plant(arguments.plant)
    built = build_plant_fmu(plant, arguments.output, dict(arguments.parameters),
                            captive=arguments.captive, native=arguments.native,
                            force=arguments.force,
                            platforms=toolchains.parse_platforms(arguments.platforms),
                            fmi_version=native.parse_fmi_version(arguments.fmi_version))
    if not (arguments.no_references or arguments.captive):
        reference_job.with_references(built, progress=_note)
    print(built)


def _host_env(arguments) -> int:
    from vesselfmu.fmu_build import host_env

    environment = host_env.inspect(arguments.fmu)
    print("\n".join(environment.lines()))
    return 1 if environment.missing else 0


def _system(arguments) -> None:
    from vesselfmu.fmu_build.system import write_system

    if len(arguments.fmus) > 2:
        raise plants.ConfigurationError(
            f"system takes a vessel FMU and at most one surrogate FMU, got "
            f"{len(arguments.fmus)} FMUs")
    print(write_system(arguments.fmus[0], arguments.output,
                       arguments.fmus[1] if len(arguments.fmus) > 1 else None,
                       arguments.autopilot, arguments.step, arguments.force,
                       heading_setpoint=math.radians(arguments.heading),
                       shaft_speed_setpoint=arguments.shaft_speed,
                       stop_time=arguments.stop_time, progress=_note))


def _check(arguments) -> int:
    from vesselfmu.pipelines import reference_job

    return 0 if reference_job.check(arguments.fmu, arguments.tolerance) else 1


def _command(arguments) -> int:
    if arguments.command == "run":
        _run(arguments)
    elif arguments.command == "train":
        _train(arguments)
    elif arguments.command == "validate":
        return _validate(arguments)
    elif arguments.command == "build-surrogate":
        _build_surrogate(arguments)
    elif arguments.command == "host-env":
        return _host_env(arguments)
    elif arguments.command == "build-plant":
        _build_plant(arguments)
    elif arguments.command == "system":
        _system(arguments)
    elif arguments.command == "check":
        return _check(arguments)
    elif arguments.command == "make-trials":
        _make_trials(arguments)
    elif arguments.command == "sweep":
        _sweep(arguments)
    elif arguments.command == "campaign":
        return _campaign(arguments)
    else:
        for name, plant in sorted(plants.PLANTS.items()):
            print(f"{name:10s} {plant.title}")
    return 0


def main(argv=None) -> int:
    """Run one command; returns its exit code (see the module docstring)."""
    arguments = parser().parse_args(argv)
    previous = {name: signal.signal(name, _on_signal) for name in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _command(arguments)
    except Interrupted as interruption:
        return _interrupted(interruption.signum)
    except (plants.ConfigurationError, plants.PlantDomainError) as error:
        if _RECEIVED:  # the signal surfaced inside an FMU call as that call's error
            return _interrupted(_RECEIVED[0])
        print(f"vesselfmu: error: {error}", file=sys.stderr)
        return USAGE_ERROR
    except UnfitModelError as error:
        print(f"vesselfmu: {error}", file=sys.stderr)
        return 1
    except SimulationError as error:
        if _RECEIVED:
            return _interrupted(_RECEIVED[0])
        print(f"vesselfmu: simulation failed: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # the machine's, not the input's: a full disk, a vanished folder
        print(f"vesselfmu: error: {error}", file=sys.stderr)
        return 1
    finally:
        for name, handler in previous.items():
            signal.signal(name, handler)


def _interrupted(signum: int) -> int:
    print(f"vesselfmu: interrupted by {signal.Signals(signum).name}; nothing half-written was "
          "left", file=sys.stderr)
    return 128 + signum


def entry_point() -> None:
    """The `vesselfmu` command: :func:`main`, then leave without running library destructors.

    pythonfmu 0.7.0's library destructor (finalizePythonInterpreter) reads memory that the exit
    handlers have already freed (valgrind, in fmpy as in C hosts); now and then that aborts the
    process after its work is done. Everything is written and closed by then (atomically).
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry_point()
