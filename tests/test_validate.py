"""`vesselfmu validate`: plant FMU against surrogate FMU in fmpy, with CI gates."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fmu_build.builder import build_surrogate_fmu
from surrogates.datasets import make_dataset
from surrogates.training import save, train_surrogate


def validate(*arguments, cwd):
    return subprocess.run([sys.executable, "-m", "validation.cli", "validate",
                           *map(str, arguments)], cwd=cwd, capture_output=True, text=True,
                          timeout=900)


def test_a_plant_compared_with_itself_has_no_error(tanker_fmu, tmp_path):
    done = validate(tanker_fmu, tanker_fmu, "--manoeuvre", "zigzag10_10", "--manoeuvre",
                    "turn35", "--depth-ratio", "deep", "--max-error", "psi=1e-9",
                    "--max-error", "y=1e-9", "-o", tmp_path / "self", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    document = json.loads((tmp_path / "self" / "report.json").read_text())
    assert len(document["comparisons"]) == 4
    for comparison in document["comparisons"]:
        assert all(e["max_abs_error"] == 0.0 for e in comparison["series_errors"].values())
        assert all(e["error"] == 0.0 for e in comparison["index_errors"].values())
    assert {g["channel"]: g["passed"] for g in document["gates"]} == {"psi": True, "y": True}


@pytest.fixture(scope="module")
def weak_surrogate(tmp_path_factory):
    folder = tmp_path_factory.mktemp("weak")
    trained = train_surrogate("linear", make_dataset("prbs", samples=800))
    save(trained, folder / "linear.onnx")
    return build_surrogate_fmu(folder / "linear.onnx", folder / "linear.fmu")


def test_a_failed_gate_exits_1_and_the_report_says_why(tanker_fmu, weak_surrogate, tmp_path):
    (tmp_path / "gates.toml").write_text("[max_error]\npsi = 0.5\nu = 1000\n")
    done = validate(tanker_fmu, weak_surrogate, "--manoeuvre", "zigzag20_20", "--depth-ratio",
                    "deep", "--thresholds", tmp_path / "gates.toml", "-o", tmp_path / "out",
                    cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    assert "psi" in done.stdout and "FAIL" in done.stdout
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Gates" in report and "FAIL" in report
    assert (tmp_path / "out" / "linear_error_boxplot.png").stat().st_size > 1000


@pytest.mark.parametrize("arguments, message", [
    (("--max-error", "heading=2"), "unknown channel 'heading'; allowed: u, v, r"),
    (("--max-error", "psi=-1"), "must be a number > 0"),
    (("--max-error", "psi"), "CHANNEL=PERCENT"),
    (("--thresholds", "missing.toml"), "cannot read thresholds"),
])
def test_bad_thresholds_exit_2(tanker_fmu, tmp_path, arguments, message):
    done = validate(tanker_fmu, tanker_fmu, *arguments, "-o", tmp_path / "out", cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr
    assert not (tmp_path / "out").exists()
