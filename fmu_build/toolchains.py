"""Compiling native libraries: the C compiler of this machine and the cross compilers of the
other FMI platforms a native FMU carries (Debian's packages), the flags, the precisions a
translated step graph computes in, one library per platform, and the sources' build
description.

The flags are ISO C99 at -O3 with no fused multiply-add contraction, so that every platform
computes the same numbers as the Python reference to rounding; a platform whose cross compiler
is missing is named and left out.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, tostring

from vesselfmu.plants import ConfigurationError

# -O3 vectorises the step's loops (matrix rows, tanh); no trap handling is assumed so that the
# clamps of tanh vectorise too (values are unchanged); ISO C: no fused multiply-add contraction.
COMPILER_FLAGS = ("-O3", "-std=c99", "-fno-trapping-math", "-shared", "-fPIC",
                  "-fvisibility=hidden")


@dataclass(frozen=True)
class Toolchain:
    """How to build a native library for one FMI platform (the binaries/ folder name):
    ``compiler`` (a command, ``$CC`` overriding the host's), the Debian package that has it, the
    library ``suffix`` and the flags beyond :data:`COMPILER_FLAGS`."""

    platform: str
    compiler: str
    package: str
    suffix: str
    flags: tuple[str, ...]

    def command(self) -> str | None:
        """The compiler's path, or None when it is not installed."""
        name = os.environ.get("CC", self.compiler) if self.platform == HOST_PLATFORM \
            else self.compiler
        return shutil.which(name)


HOST_PLATFORM = "linux64"
# Windows: no libgcc DLL to ship beside ours; symbols are exported by EXPORT (dllexport).
TOOLCHAINS = {
    "linux64": Toolchain("linux64", "cc", "gcc", ".so", ("-fPIC", "-fvisibility=hidden")),
    "win64": Toolchain("win64", "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64", ".dll",
                       ("-static-libgcc", "-s", "-Wl,--no-insert-timestamp")),
    "aarch64-linux": Toolchain("aarch64-linux", "aarch64-linux-gnu-gcc",
                               "gcc-aarch64-linux-gnu", ".so", ("-fPIC", "-fvisibility=hidden")),
}
DEFAULT_PLATFORMS = ("linux64", "win64")
# An FMI 3.0 FMU's binaries/ folder for each toolchain: the FMI 3.0 platform tuples
# (<architecture>-<operating system>, FMI 3.0 standard, section 2.5.1.1).
FMI3_FOLDERS = {"linux64": "x86_64-linux", "win64": "x86_64-windows",
                "aarch64-linux": "aarch64-linux"}


def binaries_folder(platform_name: str, fmi_version: str = "2.0") -> str:
    """The binaries/ folder of toolchain ``platform_name`` in an FMU of ``fmi_version``."""
    return FMI3_FOLDERS[platform_name] if fmi_version == "3.0" else platform_name


def parse_platforms(text: str) -> tuple[str, ...]:
    """The platforms of a ``--platforms`` list (comma separated); ConfigurationError naming the
    allowed ones."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in TOOLCHAINS]
    if unknown or not names:
        raise ConfigurationError(f"unknown platform(s) {', '.join(unknown) or '(none given)'}; "
                                 f"allowed: {', '.join(TOOLCHAINS)}")
    return names


# The arithmetic of a translated step graph (:mod:`.onnx_to_c`): everything in double, or the
# products by constant matrices and the tanh layers in single precision (the rest double).
PRECISIONS = ("float64", "float32")


def parse_precision(text) -> str:
    """The precision of a native step graph: "float64" (every operation in double, the ONNX
    graph's numbers to rounding) or "float32" (the products by weight matrices and tanh in
    single precision: half the weights' memory and twice the SIMD width, at a relative error
    of about 1e-7 in the learned accelerations); ConfigurationError naming the allowed ones."""
    if text not in PRECISIONS:
        raise ConfigurationError(f"precision must be one of {', '.join(PRECISIONS)}, "
                                 f"got '{text}'")
    return text


def compiler() -> str:
    """The C compiler for this machine: ``$CC`` or ``cc`` (ConfigurationError when there is
    none)."""
    path = TOOLCHAINS[HOST_PLATFORM].command()
    if path is None:
        raise ConfigurationError(f"a native FMU needs a C compiler: "
                                 f"'{os.environ.get('CC', 'cc')}' was not found (install gcc "
                                 "or set CC)")
    return path


def platform_folder() -> str:
    """The FMI 2.0 binaries/ folder of this machine (libraries for ctypes are built for it)."""
    if not sys.platform.startswith("linux") or platform.machine() != "x86_64":
        raise ConfigurationError(f"native FMUs are built on 64-bit x86 Linux only, this is "
                                 f"{sys.platform} {platform.machine()}")
    return HOST_PLATFORM


def compile_library(sources: dict[str, bytes], library_name: str, main: str,
                    what: str = "the native FMU",
                    toolchain: Toolchain = TOOLCHAINS[HOST_PLATFORM]) -> bytes:
    """Compile ``sources[main]`` (with the other sources beside it, e.g. the model header) into a
    shared library for ``toolchain``'s platform; its bytes."""
    command = compiler() if toolchain.platform == HOST_PLATFORM else toolchain.command()
    if command is None:
        raise ConfigurationError(f"no compiler for {toolchain.platform}: {toolchain.compiler} "
                                 f"was not found (Debian package {toolchain.package})")
    with tempfile.TemporaryDirectory(prefix="vesselfmu-native-") as folder:
        folder = Path(folder)
        for name, data in sources.items():
            (folder / name).write_bytes(data)
        target = folder / library_name
        # Relative names in the build folder: the same sources give the same bytes wherever
        # the (temporary) folder is (the PE linker would record its absolute path).
        result = subprocess.run([command, *COMPILER_FLAGS, *toolchain.flags, "-o", target.name,
                                 main, "-lm"], capture_output=True, text=True, cwd=folder)
        if result.returncode != 0:
            raise ConfigurationError(f"compiling {what} for {toolchain.platform} failed:\n"
                                     f"{result.stderr[-2000:]}")
        return target.read_bytes()


def platform_binaries(sources: dict[str, bytes], model_identifier: str, main: str, what: str,
                      platforms=DEFAULT_PLATFORMS, progress=None,
                      fmi_version: str = "2.0") -> dict[str, bytes]:
    """``binaries/<folder>/<model_identifier>.<suffix>`` for each of ``platforms`` (toolchain
    names, :data:`TOOLCHAINS`) whose compiler is installed, in the folder of ``fmi_version``
    (:func:`binaries_folder`); a missing cross compiler is reported through ``progress``
    (default: stderr) and its platform left out; ConfigurationError when none can be built."""
    platform_folder()
    say = progress or (lambda text: print(text, file=sys.stderr))
    members, missing = {}, []
    for name in platforms:
        toolchain = TOOLCHAINS[name]
        if name != HOST_PLATFORM and toolchain.command() is None:
            missing.append(f"{name} ({toolchain.compiler}, Debian package {toolchain.package})")
            continue
        folder = binaries_folder(name, fmi_version)
        members[f"binaries/{folder}/{model_identifier}{toolchain.suffix}"] = compile_library(
            sources, model_identifier + toolchain.suffix, main, what, toolchain)
    if missing:
        say(f"note: no cross compiler for {'; '.join(missing)}: the FMU carries "
            f"{', '.join(sorted({m.split('/')[1] for m in members})) or 'no binaries'}")
    if not members:
        raise ConfigurationError(f"{what}: none of the platforms {', '.join(platforms)} can be "
                                 "built here")
    return members


BUILD_DESCRIPTION = "buildDescription.xml"


def build_description(model_identifier: str, main: str) -> bytes:
    """sources/buildDescription.xml (FMI 3.0 source-code FMUs, read by 2.0 importers that
    rebuild too): one C99 compilation unit (the other sources are headers it includes, found
    beside it) and libm."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    configuration = SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = SubElement(configuration, "SourceFileSet", {"language": "C99"})
    SubElement(files, "SourceFile", {"name": main})
    SubElement(configuration, "Library", {"name": "m"})
    return tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
