"""The ``vesselfmu`` command line.

  vesselfmu run [--plant tanker] [-o vesselfmu-out] [--manoeuvre zigzag20_20 ...]
                [--depth-ratio deep ...]                 build the FMU, fly the campaign, report
  vesselfmu build-plant tanker -o tanker.fmu          build a plant FMU
  vesselfmu train --identifier mdrbfn --recipe seed000 -o model.onnx
                                                      identify a surrogate, export ONNX
  vesselfmu build-surrogate model.onnx -o tanker_mdrbfn.fmu [--native]
                                                      build a surrogate FMU (--native: compiled C,
                                                      no Python or onnxruntime on the host)
  vesselfmu validate PLANT.fmu SURROGATE.fmu [--max-error psi=2 ...] [--thresholds t.toml]
                                                      compare them; exit 1 on a failed gate
  vesselfmu host-env FMU                              what a non-Python host needs for the FMU;
                                                      exit 1 when something is missing here
  vesselfmu plants                                    list the plants

Exit codes: 0 success, 1 a simulation failed or a validation threshold failed, 2 bad input (unknown name, impossible parameter,
unwritable path); the message names the problem and what is allowed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import plants
from fmu_build import host_env
from fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from surrogates.datasets import RECIPES, SHIPS
from surrogates.identifiers import IDENTIFIERS, make_identifier
from surrogates.training import load_data, save, train_surrogate

from .campaign import STANDARD_MANOEUVRES
from .cosim import SimulationError
from . import thresholds
from .main_job import DEFAULT_OUTPUT, DEFAULT_PLANT, run_main_job, run_validation

USAGE_ERROR = 2


def _parameter(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not name or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"expected NAME=NUMBER, got '{text}'")
    return name, number


def _hyper_parameter(text: str) -> tuple[str, object]:
    name, sep, value = text.partition("=")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = None
    if not sep or not name or parsed is None:
        raise argparse.ArgumentTypeError(f"expected NAME=JSON (e.g. hidden=[10,8,5]), got '{text}'")
    return name, tuple(parsed) if isinstance(parsed, list) else parsed


def _step(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"communication step must be a number > 0 s, got '{text}'")
    return value


def _depth_ratio(text: str) -> float | None:
    if text == "deep":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 1.0):
        raise argparse.ArgumentTypeError(f"depth ratio must be 'deep' or a number h/T > 1, got "
                                         f"'{text}'")
    return value


def parser() -> argparse.ArgumentParser:
    main = argparse.ArgumentParser(prog="vesselfmu", description=__doc__.split("\n\n")[0])
    commands = main.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="build the plant FMU, fly the standard campaign, report")
    run.add_argument("--plant", default=DEFAULT_PLANT, help=f"plant (default {DEFAULT_PLANT})")
    run.add_argument("-o", "--output", default=DEFAULT_OUTPUT,
                     help=f"output folder (default ./{DEFAULT_OUTPUT})")
    run.add_argument("--step", type=_step, default=0.1, help="communication step [s] (0.1)")
    run.add_argument("--manoeuvre", dest="manoeuvres", action="append", metavar="NAME",
                     help="turn<rudder deg> or zigzag<rudder>_<heading>, each flown to both "
                          f"sides; repeatable (default: {' '.join(STANDARD_MANOEUVRES)})")
    run.add_argument("--depth-ratio", dest="depth_ratios", action="append", type=_depth_ratio,
                     metavar="H/T", help="'deep' (1000 m) or water depth / draft; repeatable "
                                         "(default: deep 2.0 1.2)")
    build = commands.add_parser("build-plant", help="build a plant FMU")
    build.add_argument("plant", help="plant name (see 'vesselfmu plants')")
    build.add_argument("-o", "--output", required=True, help="FMU file to write")
    build.add_argument("--captive", action="store_true",
                       help="the captive (PMM) model: kinematics in, forces X, Y, N out")
    build.add_argument("--set", dest="parameters", type=_parameter, action="append", default=[],
                       metavar="NAME=VALUE", help="override a plant parameter (SI units)")
    surrogate = commands.add_parser("build-surrogate", help="build a surrogate FMU from ONNX")
    surrogate.add_argument("model", help="ONNX file written by 'vesselfmu train'")
    surrogate.add_argument("-o", "--output", required=True, help="FMU file to write")
    surrogate.add_argument("--native", action="store_true",
                           help="compile the step graph and the FMI 2.0 API to C (needs a C "
                                "compiler here; the FMU then needs no Python on the host)")
    validate = commands.add_parser(
        "validate", help="co-simulate a surrogate FMU against its plant FMU; exit 1 when a "
                         "threshold fails")
    validate.add_argument("plant_fmu")
    validate.add_argument("surrogate_fmu")
    validate.add_argument("--max-error", dest="max_errors", action="append", default=[],
                          metavar="CHANNEL=PERCENT",
                          help="worst replay max|e|/max|y| allowed for a channel (u, v, r, x, "
                               "y, psi, speed); repeatable")
    validate.add_argument("--thresholds", help="TOML file with a [max_error] table")
    validate.add_argument("-o", "--output", default="vesselfmu-validate",
                          help="report folder (default ./vesselfmu-validate)")
    validate.add_argument("--manoeuvre", dest="manoeuvres", action="append", metavar="NAME")
    validate.add_argument("--depth-ratio", dest="depth_ratios", action="append",
                          type=_depth_ratio, metavar="H/T")
    validate.add_argument("--step", type=_step, default=0.1, help="communication step [s]")
    train = commands.add_parser("train", help="identify a surrogate and export it to ONNX")
    train.add_argument("--plant", default=DEFAULT_PLANT,
                       help="plant simulated by the recipe (and whose actuators and draft the "
                            "surrogate takes)")
    train.add_argument("--identifier", required=True, help="one of: " + ", ".join(IDENTIFIERS))
    train.add_argument("--recipe", help="one of: " + ", ".join(RECIPES) + "; 'random' is the "
                       "plant's own random excitation (default: seed000 for ships, random for "
                       "the usv and auv)")
    train.add_argument("-o", "--output", required=True, help="ONNX file to write")
    train.add_argument("--samples", type=int, help="samples in the dataset (recipe default)")
    train.add_argument("--seed", type=int, help="random seed of the recipe (random, prbs)")
    train.add_argument("--fmu", help="run the recipe on this plant FMU instead of the Python plant")
    train.add_argument("--trial", help="identify from this recorded trial CSV instead of a recipe")
    train.add_argument("--water-depth", type=float, help="depth [m] for a trial without one")
    train.add_argument("--set", dest="hyper_parameters", type=_hyper_parameter, action="append",
                       default=[], metavar="NAME=JSON", help="identifier hyper-parameter")
    host = commands.add_parser("host-env", help="print and check what a non-Python host needs "
                                                "to run an FMU")
    host.add_argument("fmu")
    commands.add_parser("plants", help="list the plants")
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


def _train(arguments) -> None:
    make_identifier(arguments.identifier, **dict(arguments.hyper_parameters))  # fail fast
    if arguments.recipe is None:
        arguments.recipe = "seed000" if arguments.plant in SHIPS else "random"
    settings = {k: v for k, v in (("samples", arguments.samples), ("seed", arguments.seed))
                if v is not None}
    print(f"simulating recipe {arguments.recipe} on "
          f"{arguments.fmu or arguments.trial or arguments.plant}", file=sys.stderr)
    dataset = load_data(arguments.recipe, plant=arguments.plant, fmu=arguments.fmu,
                        trial=arguments.trial, water_depth=arguments.water_depth, **settings)
    bar = ProgressBar(f"training {arguments.identifier}")
    try:
        result = train_surrogate(arguments.identifier, dataset, plant=arguments.plant,
                                 hyper_parameters=dict(arguments.hyper_parameters), progress=bar)
    finally:
        bar.close()
    save(result, arguments.output)
    summary = result.surrogate.identifier.summary_
    print(f"identifier      {arguments.identifier} {result.surrogate.identifier.get_params()}")
    print(f"dataset         {dataset.recipe.get('name')}: {len(dataset)} samples at "
          f"{dataset.sample_time:g} s, sha256 {dataset.sha256()[:16]}")
    print(f"training        {result.seconds:.1f} s; " + ", ".join(
        f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in summary.items()))
    for part in ("validation", "test"):
        m = result.metrics[part]
        print(f"{part:<15} free-run NRMSE {m['free_run_nrmse']:.4g}; one-step NMSE "
              f"{', '.join(result.surrogate.vehicle.learned)} "
              + ", ".join(f"{v:.3g}" for v in m["one_step_nmse"]))
    print(f"written         {arguments.output}")


def main(argv=None) -> int:
    arguments = parser().parse_args(argv)
    try:
        if arguments.command == "run":
            run_main_job(arguments.plant, arguments.output, step=arguments.step,
                         manoeuvres=arguments.manoeuvres, depth_ratios=arguments.depth_ratios)
        elif arguments.command == "train":
            _train(arguments)
        elif arguments.command == "validate":
            return 0 if run_validation(
                arguments.plant_fmu, arguments.surrogate_fmu, arguments.output,
                thresholds.parse(arguments.max_errors, arguments.thresholds),
                manoeuvres=arguments.manoeuvres or STANDARD_MANOEUVRES,
                depth_ratios=arguments.depth_ratios,
                step=arguments.step) else 1
        elif arguments.command == "build-surrogate":
            print(build_surrogate_fmu(arguments.model, arguments.output, native=arguments.native))
        elif arguments.command == "host-env":
            environment = host_env.inspect(arguments.fmu)
            print("\n".join(environment.lines()))
            return 1 if environment.missing else 0
        elif arguments.command == "build-plant":
            path = build_plant_fmu(arguments.plant, arguments.output, dict(arguments.parameters),
                                   captive=arguments.captive)
            print(path)
        else:
            for name, plant in sorted(plants.PLANTS.items()):
                print(f"{name:10s} {plant.title}")
    except (plants.ConfigurationError, plants.PlantDomainError) as error:
        print(f"vesselfmu: error: {error}", file=sys.stderr)
        return USAGE_ERROR
    except SimulationError as error:
        print(f"vesselfmu: simulation failed: {error}", file=sys.stderr)
        return 1
    return 0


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
