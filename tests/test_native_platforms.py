"""Native FMUs for several platforms in one archive: the win64 DLL (mingw-w64) checked as a PE
library that exports the FMI 2.0 API and run under wine in the C master cross-compiled for
Windows, the aarch64 library run under qemu-user, both with the outputs of the linux64 library;
the sources and buildDescription.xml rebuild the FMU; a missing cross compiler is named and
its platform left out. The tools are Debian's packages, which .ci/run installs."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from fmpy.validation import validate_fmu

from vesselfmu.fmu_build import toolchains
from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu

from .command import cli, vesselfmu
from .host_drivers import compile_master, relative_difference, run_c_master, run_fmpy

ALL_PLATFORMS = ("linux64", "win64", "aarch64-linux")
TOOLS = {"x86_64-w64-mingw32-gcc": "gcc-mingw-w64-x86-64", "/usr/lib/wine/wine64": "wine64",
         "aarch64-linux-gnu-gcc": "gcc-aarch64-linux-gnu", "qemu-aarch64": "qemu-user",
         "x86_64-w64-mingw32-objdump": "binutils-mingw-w64-x86-64"}
MISSING = [f"{tool} ({package})" for tool, package in TOOLS.items() if not shutil.which(tool)]
pytestmark = pytest.mark.skipif(bool(MISSING), reason="cross toolchain unavailable: "
                                + ", ".join(MISSING))
# Every function of the FMI 2.0 co-simulation API (fmi2Functions.h).
FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus"}
START = {"shaft_speed_command": 70.0, "water_depth": 40.0}
SEQUENCE = [(0.5, {"rudder_command": 20 * math.pi / 180 * (1 if (k // 100) % 2 == 0 else -1)})
            for k in range(600)]
OUTPUTS = ["u", "v", "r", "x", "y", "psi", "speed"]


@pytest.fixture(scope="module")
def tanker(tmp_path_factory):
    return build_plant_fmu("tanker", tmp_path_factory.mktemp("platforms") / "tanker.fmu",
                           native=True, platforms=ALL_PLATFORMS)


@pytest.fixture(scope="module")
def linux_rows(tanker, tmp_path_factory):
    folder = tmp_path_factory.mktemp("linux-master")
    rows, _ = run_c_master(compile_master(folder), tanker, START, SEQUENCE, OUTPUTS, folder)
    return rows


def test_one_fmu_carries_every_platforms_library_its_sources_and_build_description(tanker):
    assert validate_fmu(str(tanker)) == []
    with zipfile.ZipFile(tanker) as archive:
        names = set(archive.namelist())
        description = ElementTree.fromstring(archive.read("modelDescription.xml"))
        build = ElementTree.fromstring(archive.read("sources/buildDescription.xml"))
    identifier = description.find("CoSimulation").get("modelIdentifier")
    assert {f"binaries/linux64/{identifier}.so", f"binaries/win64/{identifier}.dll",
            f"binaries/aarch64-linux/{identifier}.so"} <= names
    configuration = build.find("BuildConfiguration")
    assert build.get("fmiVersion") == "3.0" and configuration.get("modelIdentifier") == identifier
    assert [f.get("name") for f in configuration.iter("SourceFile")] == ["native_plant.c"]
    assert f"sources/{configuration.find('SourceFileSet/SourceFile').get('name')}" in names


def test_win64_dll_is_a_pe_library_exporting_the_fmi_api_and_needing_only_system_dlls(tanker,
                                                                                      tmp_path):
    with zipfile.ZipFile(tanker) as archive:
        member = next(n for n in archive.namelist() if n.endswith(".dll"))
        archive.extract(member, tmp_path)
    dll = tmp_path / member
    assert dll.read_bytes()[:2] == b"MZ"
    headers = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True,
                             text=True, check=True).stdout
    assert "file format pei-x86-64" in subprocess.run(
        ["x86_64-w64-mingw32-objdump", "-f", str(dll)], capture_output=True, text=True,
        check=True).stdout
    names = headers.split("[Ordinal/Name Pointer] Table")[1].split("\n\n")[0]
    exported = set(re.findall(r"\[\s*\d+\]\s+(\w+)", names))
    assert FMI2_FUNCTIONS <= exported, FMI2_FUNCTIONS - exported
    assert {name for name in exported if not name.startswith("fmi2")} == set()
    imported = {name.lower() for name in re.findall(r"DLL Name: (\S+)", headers)}
    assert imported <= {"kernel32.dll", "msvcrt.dll"}, imported


@pytest.mark.parametrize("platform", ["win64", "aarch64-linux"])
def test_the_other_platforms_library_runs_in_their_c_master_with_the_linux_outputs(
        platform, tanker, linux_rows, tmp_path):
    rows, _ = run_c_master(compile_master(tmp_path, platform), tanker, START, SEQUENCE, OUTPUTS,
                           tmp_path, platform=platform)
    assert relative_difference(linux_rows, rows) <= 1e-12
    assert abs(rows[-1, OUTPUTS.index("y")]) > 100.0  # it zig-zagged off its track


@pytest.mark.parametrize("platform", ["win64", "aarch64-linux"])
def test_a_native_surrogates_other_platform_libraries_give_its_linux_outputs(platform,
                                                                             model_file,
                                                                             tmp_path):
    """The translated step graph built without the Linux-only AVX-512 and AVX2 clones."""
    surrogate = build_surrogate_fmu(model_file, tmp_path / "surrogate.fmu", native=True,
                                    platforms=("linux64", platform))
    start = {"shaft_speed_command": 70.0, "water_depth": 1000.0}
    sequence = SEQUENCE[:300]
    linux, _ = run_c_master(compile_master(tmp_path), surrogate, start, sequence, OUTPUTS,
                            tmp_path / "linux")
    other, _ = run_c_master(compile_master(tmp_path, platform), surrogate, start, sequence,
                            OUTPUTS, tmp_path / platform, platform=platform)
    assert relative_difference(linux, other) <= 1e-12
    assert abs(linux[-1, OUTPUTS.index("y")]) > 10.0


def test_the_fmus_sources_rebuild_its_linux_library_as_the_build_description_says(tanker,
                                                                                  tmp_path):
    """What a host without our binaries does: compile the listed C99 source with the headers
    beside it and libm, put the library where FMI puts it, run."""
    with zipfile.ZipFile(tanker) as archive:
        members = {n: archive.read(n) for n in archive.namelist()}
    sources = tmp_path / "sources"
    sources.mkdir()
    for name, data in members.items():
        if name.startswith("sources/"):
            (sources / Path(name).name).write_bytes(data)
    build = ElementTree.fromstring(members["sources/buildDescription.xml"])
    configuration = build.find("BuildConfiguration")
    identifier = configuration.get("modelIdentifier")
    files = [str(sources / f.get("name")) for f in configuration.iter("SourceFile")]
    libraries = [f"-l{library.get('name')}" for library in configuration.iter("Library")]
    library = tmp_path / f"{identifier}.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(library), *files,
                    *libraries], check=True)
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as archive:
        for name, data in members.items():
            if not name.startswith("binaries/"):
                archive.writestr(name, data)
        archive.writestr(f"binaries/linux64/{identifier}.so", library.read_bytes())
    expected, _ = run_fmpy(tanker, START, SEQUENCE[:200], OUTPUTS)
    again, _ = run_fmpy(rebuilt, START, SEQUENCE[:200], OUTPUTS)
    assert relative_difference(expected, again) <= 1e-12


def test_a_missing_cross_compiler_is_named_and_the_rest_is_built(tmp_path, monkeypatch):
    monkeypatch.setitem(toolchains.TOOLCHAINS, "win64", toolchains.Toolchain(
        "win64", "no-such-mingw-gcc", "gcc-mingw-w64-x86-64", ".dll", ()))
    notes = []
    fmu = build_plant_fmu("usv", tmp_path / "usv.fmu", native=True, progress=notes.append)
    assert any("win64 (no-such-mingw-gcc, Debian package gcc-mingw-w64-x86-64)" in n
               for n in notes), notes
    with zipfile.ZipFile(fmu) as archive:
        platforms = {n.split("/")[1] for n in archive.namelist() if n.startswith("binaries/")}
    assert platforms == {"linux64"}


def test_cli_platforms_option_builds_those_and_refuses_unknown_ones(tmp_path):
    done = vesselfmu("build-plant", "kvlcc2", "--native", "--platforms", "win64", "-o",
                     "k.fmu", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(tmp_path / "k.fmu") as archive:
        assert {n.split("/")[1] for n in archive.namelist()
                if n.startswith("binaries/")} == {"win64"}
    refused = cli("build-plant", "kvlcc2", "--native", "--platforms", "linux64,sparc", "-o",
                  "x.fmu", cwd=tmp_path)
    assert refused.returncode == 2 and "unknown platform(s) sparc" in refused.stderr
    assert "allowed: linux64, win64, aarch64-linux" in refused.stderr
    assert not (tmp_path / "x.fmu").exists()
