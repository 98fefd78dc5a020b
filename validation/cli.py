"""The ``vesselfmu`` command line.

  vesselfmu run [--plant tanker] [-o vesselfmu-out] [--manoeuvre zigzag20_20 ...]
                [--depth-ratio deep ...]                 build the FMU, fly the campaign, report
  vesselfmu build-plant tanker -o tanker.fmu          build a plant FMU
  vesselfmu plants                                    list the plants

Exit codes: 0 success, 1 a simulation failed, 2 bad input (unknown name, impossible parameter,
unwritable path); the message names the problem and what is allowed.
"""

from __future__ import annotations

import argparse
import math
import sys

import plants
from fmu_build.builder import build_plant_fmu

from .campaign import STANDARD_DEPTH_RATIOS, STANDARD_MANOEUVRES
from .cosim import SimulationError
from .main_job import DEFAULT_OUTPUT, DEFAULT_PLANT, run_main_job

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
    build.add_argument("--set", dest="parameters", type=_parameter, action="append", default=[],
                       metavar="NAME=VALUE", help="override a plant parameter (SI units)")
    commands.add_parser("plants", help="list the plants")
    return main


def main(argv=None) -> int:
    arguments = parser().parse_args(argv)
    try:
        if arguments.command == "run":
            run_main_job(arguments.plant, arguments.output, step=arguments.step,
                         manoeuvres=arguments.manoeuvres or STANDARD_MANOEUVRES,
                         depth_ratios=arguments.depth_ratios or STANDARD_DEPTH_RATIOS)
        elif arguments.command == "build-plant":
            path = build_plant_fmu(arguments.plant, arguments.output, dict(arguments.parameters))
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


if __name__ == "__main__":
    sys.exit(main())
