"""The FMUs in a non-Python host: our own C master (tests/c_master/master.c), compiled with gcc.

The same step sequence (variable steps, changing inputs) is run through fmpy and through the C
master, which loads the FMU binary with dlopen and calls the FMI 2.0 C API; the outputs must
agree to 1e-9 relative. The native surrogate FMU needs nothing; the pythonfmu plant FMU needs
the host's libpython preloaded and the Python packages on PYTHONPATH (what fmu.md measured).
"""

from __future__ import annotations

import math
import os
import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from fmu_build.builder import build_surrogate_fmu
from surrogates.datasets import make_dataset
from surrogates.training import save, train_surrogate

from .fmu_driver import open_fmu, read

MASTER = Path(__file__).with_name("c_master") / "master.c"
OUTPUTS = ("u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed", "speed")
pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.fixture(scope="module")
def master(tmp_path_factory):
    binary = tmp_path_factory.mktemp("master") / "master"
    subprocess.run(["gcc", "-O2", "-o", str(binary), str(MASTER), "-ldl"], check=True)
    return binary


@pytest.fixture(scope="module")
def native_fmu(tmp_path_factory):
    folder = tmp_path_factory.mktemp("native")
    trained = train_surrogate("mlp-lm", make_dataset("random", samples=2500, seed=4),
                              hyper_parameters={"max_epochs": 10})
    save(trained, folder / "model.onnx")
    return build_surrogate_fmu(folder / "model.onnx", folder / "native.fmu", native=True)


def _sequence(seed=3, steps=150):
    rng = np.random.default_rng(seed)
    return [(float(h), {"rudder_command": float(rudder), "shaft_speed_command": 70.0,
                        "water_depth": 200.0})
            for h, rudder in zip(rng.choice([0.05, 0.1, 0.5, 2.0], steps),
                                 np.repeat(rng.uniform(-0.4, 0.4, steps // 10 + 1), 10))]


def _with_fmpy(fmu, start, sequence):
    rows = []
    with open_fmu(fmu, start) as (instance, refs):
        rows.append(list(read(instance, refs, OUTPUTS).values()))
        t = 0.0
        for h, inputs in sequence:
            instance.setReal([refs[n] for n in inputs], list(inputs.values()))
            instance.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
            rows.append(list(read(instance, refs, OUTPUTS).values()))
    return np.array(rows)


def _with_c_master(master, fmu, start, sequence, folder, environment=None):
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = Path(extract(str(fmu), str(folder / "unzipped")))
    library = unzipped / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
    lines = ["START " + " ".join([str(len(start))] + [f"{refs[n]} {v!r}" for n, v in
                                                        start.items()])]
    for h, inputs in sequence:
        lines.append(f"STEP {h!r} {len(inputs)} " + " ".join(f"{refs[n]} {v!r}"
                                                             for n, v in inputs.items()))
    done = subprocess.run([str(master), str(library), description.guid,
                           (unzipped / "resources").as_uri(), ",".join(str(refs[n])
                                                                        for n in OUTPUTS)],
                          input="\n".join(lines) + "\n", capture_output=True, text=True,
                          timeout=300, env=environment)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "STATUS" not in done.stdout, done.stdout[:500]
    return np.array([[float(v) for v in line.split(",")] for line in done.stdout.split()])


def _agree(reference, candidate):
    assert reference.shape == candidate.shape
    scale = np.max(np.abs(reference), axis=0) + 1e-12
    return float(np.max(np.abs(reference - candidate) / scale))


def test_native_surrogate_fmu_in_the_c_master_equals_fmpy(master, native_fmu, tmp_path):
    start = {"water_depth": 200.0, "shaft_speed_command": 70.0}
    sequence = _sequence()
    assert _agree(_with_fmpy(native_fmu, start, sequence),
                  _with_c_master(master, native_fmu, start, sequence, tmp_path,
                                 environment={"PATH": os.environ.get("PATH", "")})) == 0.0


def test_python_plant_fmu_in_the_c_master_equals_fmpy(master, tanker_fmu, tmp_path):
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    if not libpython.exists():
        pytest.skip(f"this Python has no shared libpython ({libpython})")
    environment = {"PATH": os.environ.get("PATH", ""), "LD_PRELOAD": str(libpython),
                   "PYTHONHOME": sys.base_prefix,
                   "PYTHONPATH": os.pathsep.join(site.getsitepackages())}
    start = {"water_depth": 200.0, "shaft_speed_command": 70.0}
    sequence = _sequence(steps=60)
    fmpy_rows = _with_fmpy(tanker_fmu, start, sequence)
    c_rows = _with_c_master(master, tanker_fmu, start, sequence, tmp_path, environment)
    assert _agree(fmpy_rows, c_rows) < 1e-12
    assert math.isclose(c_rows[0, 0], fmpy_rows[0, 0], rel_tol=0.0)


def test_host_env_names_what_a_c_host_needs(tanker_fmu, native_fmu, tmp_path):
    def host_env(path):
        return subprocess.run([sys.executable, "-m", "validation.cli", "host-env", str(path)],
                              capture_output=True, text=True)

    plant = host_env(tanker_fmu)
    assert plant.returncode == 0, plant.stdout + plant.stderr
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    assert f"export LD_PRELOAD={libpython}" in plant.stdout
    assert f"export PYTHONHOME={sys.base_prefix}" in plant.stdout and "numpy" in plant.stdout
    native = host_env(native_fmu)
    assert native.returncode == 0 and "libc and libm only" in native.stdout
    (tmp_path / "bad.fmu").write_bytes(b"nope")
    bad = host_env(tmp_path / "bad.fmu")
    assert bad.returncode == 2 and "is not an FMU" in bad.stderr


def test_rebuilding_a_surrogate_from_the_same_data_and_seed_is_identical(tmp_path):
    """Determinism: same data and random_state -> the same ONNX bytes, FMU bytes and results."""
    data = make_dataset("random", samples=2000, seed=9)
    paths = []
    for name in ("a", "b"):
        trained = train_surrogate("mlp-lm", data, hyper_parameters={"max_epochs": 5})
        save(trained, tmp_path / f"{name}.onnx")
        paths.append(build_surrogate_fmu(tmp_path / f"{name}.onnx", tmp_path / f"{name}.fmu"))
    assert (tmp_path / "a.onnx").read_bytes() == (tmp_path / "b.onnx").read_bytes()
    assert paths[0].read_bytes() == paths[1].read_bytes()
    start = {"water_depth": 300.0}
    sequence = _sequence(steps=40)
    np.testing.assert_array_equal(_with_fmpy(paths[0], start, sequence),
                                  _with_fmpy(paths[1], start, sequence))
