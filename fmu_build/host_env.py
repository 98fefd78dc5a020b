"""What a non-Python host needs to run one of our FMUs, checked on this machine.

A native surrogate FMU (``needsExecutionTool="false"``) needs libc and libm only. A pythonfmu FMU
embeds the host's Python: a C or C++ master must preload that Python's shared library
(LD_PRELOAD; without it the FMU binary fails to load or crashes), point PYTHONHOME at its
installation and PYTHONPATH at the site-packages holding numpy (and onnxruntime for a surrogate
without a compiled step for this platform). Python hosts (fmpy, libcosimpy, ecospy run inside
Python) need only the packages.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import site
import sys
import sysconfig
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree

from vesselfmu.plants import ConfigurationError


@dataclass
class HostEnvironment:
    """The settings and packages an FMU needs, and which of them are missing here."""

    fmu: str
    native: bool
    variables: dict = field(default_factory=dict)
    packages: dict = field(default_factory=dict)  # name -> installed version or None
    missing: list = field(default_factory=list)

    def lines(self) -> list[str]:
        if self.native:
            text = [f"{self.fmu}: native FMU (compiled C); a host needs libc and libm only."]
        else:
            text = [f"{self.fmu}: pythonfmu FMU; it runs on this Python ({sys.executable}).",
                    "A C/C++ host (libcosim, ecos, your own master) needs, before it starts:"]
            text += [f"  export {name}={value}" for name, value in self.variables.items()]
            text.append("Python packages (Python hosts such as fmpy need these only):")
            text += [f"  {name} {version or 'MISSING'}" for name, version in self.packages.items()]
        text += [f"missing: {item}" for item in self.missing]
        return text


def inspect(fmu_path) -> HostEnvironment:
    """The host requirements of the FMU at ``fmu_path``, checked against this interpreter."""
    path = Path(fmu_path)
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as error:
        raise ConfigurationError(f"{path} is not an FMU with a modelDescription.xml ({error})") \
            from None
    co_simulation = root.find("CoSimulation")
    if co_simulation is None:
        raise ConfigurationError(f"{path} has no co-simulation interface")
    identifier = co_simulation.get("modelIdentifier")
    binary = f"binaries/linux64/{identifier}.so"
    result = HostEnvironment(fmu=path.name,
                             native=co_simulation.get("needsExecutionTool") == "false")
    if sys.platform.startswith("linux") and binary not in names:
        result.missing.append(f"{binary} (no binary for this platform in the FMU)")
    if result.native:
        return result
    libpython = Path(sysconfig.get_config_var("LIBDIR") or "") / (
        sysconfig.get_config_var("LDLIBRARY") or "")
    if not libpython.is_file():
        result.missing.append(f"a shared libpython for {sys.executable} (looked for {libpython});"
                              " use a Python built with --enable-shared")
    result.variables = {"LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix,
                        "PYTHONPATH": ":".join(site.getsitepackages())}
    # A surrogate runs its compiled step where the FMU has one for this platform, else its ONNX
    # model on onnxruntime (fmu_build/runtime/step_graph.py).
    compiled = any(n.startswith("resources/compiled_step/linux64/") for n in names)
    required = ["numpy"] + (["onnxruntime"] if "resources/model.onnx" in names and not compiled
                            else [])
    for package in required:
        found = importlib.util.find_spec(package) is not None
        result.packages[package] = importlib.metadata.version(package) if found else None
        if not found:
            result.missing.append(f"Python package {package} (pip install {package})")
    return result
