"""The installed package does what the checkout does: every file the packages read at run time
is installed, and the installed ``vesselfmu`` executable builds, trains and exports end to end."""

from __future__ import annotations

import shutil
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

import vesselfmu as package
from vesselfmu import fmu_build

from .command import VESSELFMU, vesselfmu

CHECKOUT = Path(__file__).resolve().parents[1]
INSTALLED = Path(package.__file__).resolve().parent
# The checkout's folders and where the wheel puts them (pyproject.toml, package-dir).
PACKAGES = {"vesselfmu": INSTALLED, "plants": INSTALLED / "plants",
            "surrogates": INSTALLED / "surrogates", "fmu_build": INSTALLED / "fmu_build",
            "validation": INSTALLED / "validation"}


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts}


def test_the_suite_imports_the_installed_package():
    installed = Path(sysconfig.get_paths()["purelib"]).resolve()
    assert installed in Path(fmu_build.__file__).resolve().parents
    assert CHECKOUT not in [Path(p or ".").resolve() for p in sys.path]


@pytest.mark.parametrize("folder", PACKAGES)
def test_every_file_of_the_package_is_installed(folder):
    """Package data included: e.g. fmu_build/runtime/native_surrogate.c, which --native
    compiles; and ``vesselfmu`` is the only top-level name the wheel installs."""
    source, copy = _files(CHECKOUT / folder), _files(PACKAGES[folder])
    assert sorted(set(source) - set(copy)) == []
    assert [name for name in source if source[name] != copy[name]] == []
    assert INSTALLED.parent == Path(sysconfig.get_paths()["purelib"]).resolve()
    for name in ("plants", "surrogates", "fmu_build", "validation"):
        assert not (INSTALLED.parent / name).exists()


def _vesselfmu(*arguments, cwd):
    done = vesselfmu(*arguments, cwd=cwd)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    return done


def test_the_installed_command_builds_trains_and_exports(tmp_path):
    """build-plant, train, build-surrogate and build-surrogate --native through the installed
    executable, in a folder outside the checkout; the native FMU equals the pythonfmu FMU."""
    assert VESSELFMU.is_file() and shutil.which("vesselfmu", path=str(VESSELFMU.parent))
    _vesselfmu("build-plant", "tanker", "-o", "tanker.fmu", cwd=tmp_path)
    _vesselfmu("train", "--identifier", "mlp-lm", "--recipe", "prbs", "--samples", "800",
               "--set", "max_epochs=10", "-o", "model.onnx", cwd=tmp_path)
    _vesselfmu("build-surrogate", "model.onnx", "-o", "python.fmu", cwd=tmp_path)
    _vesselfmu("build-surrogate", "model.onnx", "-o", "native.fmu", "--native", cwd=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.onnx", "native.fmu",
                                                          "python.fmu", "tanker.fmu"]
    signal = np.array([(0.0, 0.2, 80.0, 1000.0), (60.0, -0.2, 80.0, 1000.0)],  # prbs: deep
                      dtype=[("time", float), ("rudder_command", float),
                             ("shaft_speed_command", float), ("water_depth", float)])
    results = {}
    for name in ("tanker", "python", "native"):
        path = str(tmp_path / f"{name}.fmu")
        assert validate_fmu(path) == []
        results[name] = simulate_fmu(path, stop_time=120.0, output_interval=1.0, input=signal,
                                     output=["u", "r", "psi"])
    assert results["tanker"]["psi"][60] > 0.02  # the plant turned to starboard first
    for channel in ("u", "r", "psi"):
        np.testing.assert_allclose(results["native"][channel], results["python"][channel],
                                   rtol=1e-12, atol=1e-15)
