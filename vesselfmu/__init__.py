"""vesselfmu: FMI co-simulation FMUs of vessel manoeuvring models and of surrogates trained on
them, and the harness that proves they behave.

One namespace, five floors, data flowing one way (each imports only those below it):

* :mod:`vesselfmu.plants`: reference plants as pure functions (numpy only; copied into plant
  FMUs), and safe output files;
* :mod:`vesselfmu.surrogates`: datasets (recipes on plants or plant FMUs, recorded trials),
  identifiers, ONNX export and its metadata schema, the one fmpy runner;
* :mod:`vesselfmu.fmu_build`: FMU building; its ``runtime`` package is what every FMU carries;
* :mod:`vesselfmu.validation`: scenarios, campaigns, metrics, IMO criteria, comparison, reports;
* :mod:`vesselfmu.pipelines` and :mod:`vesselfmu.cli`: the jobs users run (main job, validate,
  captive job) and the ``vesselfmu`` command.
"""

from importlib import metadata as _metadata
from pathlib import Path as _Path

# In a checkout the floors are folders beside this one (the wheel maps them into vesselfmu/,
# pyproject.toml's package-dir): let vesselfmu.plants and the others resolve there too, so that
# code run from a checkout (python -m ... at its root) finds them.
_CHECKOUT = _Path(__file__).resolve().parent.parent
if (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / "plants" / "__init__.py").is_file():
    __path__.append(str(_CHECKOUT))


def version() -> str:
    """The installed vesselfmu version, or a marker when running from a source tree."""
    try:
        return _metadata.version("vesselfmu")
    except _metadata.PackageNotFoundError:
        return "0+source"
