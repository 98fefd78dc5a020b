"""From recorded trials to a validated surrogate FMU, through the installed command as a user
runs it: make-trials (a KVLCC2 model in wind, with sensor noise, frozen fixes and astern
segments), train from several trials with the vessel's own description, build the FMU (Python
and native), validate it against the held-out zig-zags and turning circles. The bounds are
issue 20's goals, here on one draw (over draws: benchmarks/results/trials.json)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy import read_model_description

from tests.command import vesselfmu

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def trial_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("trials")
    done = vesselfmu("make-trials", "-o", "trials", "--seed", "3", cwd=folder)
    assert done.returncode == 0, done.stderr
    return folder


@pytest.fixture(scope="module")
def trained(trial_folder):
    done = vesselfmu("train", "--identifier", "abkowitz", "--vessel", "trials/vessel.toml",
                     "--trial", "trials/random_*.csv", "-o", "model.onnx", cwd=trial_folder)
    assert done.returncode == 0, done.stderr
    return trial_folder, done


def test_training_reads_every_run_and_reports_the_conditioning(trained):
    folder, done = trained
    manifest = json.loads((folder / "trials" / "trials.json").read_text())
    training = [r for r in manifest["runs"] if r["role"] == "training"]
    assert f"reading {len(training)} trials of kvlcc2-model" in done.stderr
    assert f"{len(training)} files: 6 to train on, 1 for validation, 1 for test" in done.stdout
    frozen = sum(s["samples"] for r in training for s in r["frozen_stretches"])
    line = next(t for t in done.stdout.splitlines() if t.startswith("conditioning"))
    # every frozen fix is found: the repeats the generator wrote (a noisy fix never repeats)
    assert f"{frozen} frozen position fixes interpolated" in line


def test_abkowitz_fits_the_weak_form_of_the_trials_alone_and_in_an_ensemble(trained):
    """The default model says it fitted the weak form (a test function of 2 L/U: the model's
    7 m at its median speed, 0.6-1.2 m/s, gives 12-25 s); an ensemble of two from the same
    trials, with the width set, trains (its bootstrap blocks hold whole test functions)."""
    import onnx
    folder, _ = trained
    meta = {p.key: p.value for p in onnx.load(folder / "model.onnx").metadata_props}
    summary = json.loads(meta["vesselfmu.identifier"])["summary"]
    weak = summary["weak_form"]
    assert 12.0 <= weak["test_function_width_s"] <= 25.0 and weak["rows"] > 10_000
    # measured data with a validation run: the ridge is the candidate whose validation free run
    # erred least, the same for every equation
    scores = summary["ridge_free_run_nrmse"]
    finite = {float(ridge): error for ridge, error in scores.items() if error is not None}
    assert len(scores) == 4 and finite
    assert set(summary["ridges"].values()) == {min(finite, key=finite.get)}
    done = vesselfmu("train", "--identifier", "abkowitz", "--vessel", "trials/vessel.toml",
                     "--trial", "trials/random_*.csv", "--ensemble", "2", "--set",
                     "test_function=15", "-o", "ensemble.onnx", cwd=folder)
    assert done.returncode == 0, done.stderr
    meta = {p.key: p.value for p in onnx.load(folder / "ensemble.onnx").metadata_props}
    members = json.loads(meta["vesselfmu.identifier"])["summary"]["member_summaries"]
    assert [m["weak_form"]["test_function_width_s"] for m in members] == [15.0, 15.0]


@pytest.fixture(scope="module")
def fmus(trained):
    folder, _ = trained
    for name, extra in (("model.fmu", ()), ("native.fmu", ("--native",))):
        done = vesselfmu("build-surrogate", "model.onnx", "-o", name, *extra, cwd=folder)
        assert done.returncode == 0, done.stderr
    return folder


def test_the_fmu_takes_the_vessels_interface_and_limits(fmus):
    description = read_model_description(str(fmus / "model.fmu"))
    variables = {v.name: v for v in description.modelVariables}
    assert variables["wind_speed"].causality == "input"
    assert variables["wind_direction"].causality == "input"
    units = {v.name: v.unit or (v.declaredType.unit if v.declaredType else None)
             for v in description.modelVariables}
    assert units["wind_speed"] == "m/s" and units["wind_direction"] == "rad"
    # nothing of the tanker: the model's astern shaft range, no 80 rpm limit, its own draft
    assert float(variables["shaft_speed_minimum"].start) == pytest.approx(-1500.0)
    assert float(variables["shaft_speed_limit"].start) == pytest.approx(1500.0)
    assert variables["start_on_equilibrium"].type == "Boolean"
    assert variables["start_on_equilibrium"].start in ("false", False)
    assert "initial_sway_speed" in variables and "initial_yaw_rate" in variables


@pytest.mark.parametrize("fmu", ["model.fmu", "native.fmu"])
def test_held_out_runs_replay_within_the_goals(fmus, fmu):
    done = vesselfmu("validate", "--trial", "trials/zigzag*.csv", "--trial",
                     "trials/turn*.csv", fmu, "-o", f"report-{fmu}", cwd=fmus)
    assert done.returncode == 0, done.stderr
    report = json.loads((fmus / f"report-{fmu}" / "report.json").read_text())
    summary = report["summary"]
    assert summary["runs"] == 6 and summary["diverged"] == 0
    assert {r["manoeuvre"]["kind"] for r in report["runs"]} == {"zigzag", "turning_circle"}
    # issue 20's goal on this draw (over draws: benchmarks/bench_trials.py)
    assert summary["zigzag"]["median_final_position_error_L"] <= 0.5
    for run in report["runs"]:
        if run["manoeuvre"]["kind"] == "turning_circle":
            for index in ("advance_per_length", "tactical_diameter_per_length"):
                assert abs(run["imo"][index]["relative_error_percent"]) <= 5.0, run["run"]
                # measured on the trial: the generator's noise-free reference within 5 %
    assert (fmus / f"report-{fmu}" / "trial_turn35_port.png").stat().st_size > 10_000


def test_the_trials_own_indices_match_the_generators_noise_free_reference(fmus):
    """The IMO indices validate measures on the recorded (noisy) trial agree with those of the
    noise-free trajectory the generator wrote into its manifest."""
    report = json.loads((fmus / "report-model.fmu" / "report.json").read_text())
    manifest = json.loads((fmus / "trials" / "trials.json").read_text())
    reference = {r["file"]: r["reference"] for r in manifest["runs"] if r["role"] == "test"}
    for run in report["runs"]:
        if run["manoeuvre"]["kind"] != "turning_circle":
            continue
        true = reference[run["run"]]["tactical_diameter_per_length"]
        assert run["imo"]["tactical_diameter_per_length"]["trial"] == pytest.approx(true,
                                                                                     rel=0.03)


def test_a_gate_fails_with_exit_1_and_bad_trial_input_with_exit_2(fmus):
    gate = vesselfmu("validate", "--trial", "trials/zigzag10_10_port.csv", "model.fmu",
                     "--max-error", "y=0.001", "-o", "gated", cwd=fmus)
    assert gate.returncode == 1 and "FAIL" in gate.stdout
    lines = (fmus / "trials" / "zigzag10_10_port.csv").read_text().splitlines()
    header = lines[0].split(",")
    rudder = header.index("rudder_angle")
    flipped = [lines[0]] + [",".join(str(-float(v)) if i == rudder else v
                                     for i, v in enumerate(line.split(",")))
                            for line in lines[1:]]
    (fmus / "flipped.csv").write_text("\n".join(flipped) + "\n")
    done = vesselfmu("validate", "--trial", "flipped.csv", "model.fmu", "-o", "flipped",
                     cwd=fmus)
    assert done.returncode == 2 and "flip the sign of rudder_angle" in done.stderr
    assert "Traceback" not in done.stderr and not (fmus / "flipped").exists()
    no_wind = [",".join(line.split(",")[:-2]) for line in lines]
    (fmus / "calm.csv").write_text("\n".join(no_wind) + "\n")
    done = vesselfmu("validate", "--trial", "calm.csv", "model.fmu", "-o", "calm", cwd=fmus)
    assert done.returncode == 2 and "has wind inputs but trial calm.csv has no wind" in \
        done.stderr


def test_a_vessel_without_astern_refuses_nothing_and_clips_astern_commands(trial_folder):
    """The same trials with a vessel file that allows no astern: the FMU saturates the shaft
    command at shaft_speed_min = 0 (as the file says), it does not impose another plant's
    limits."""
    vessel = (trial_folder / "trials" / "vessel.toml").read_text().replace(
        "shaft_speed_min = -1500.0", "shaft_speed_min = 0.0")
    assert "shaft_speed_min = 0.0" in vessel
    (trial_folder / "ahead.toml").write_text(vessel)
    done = vesselfmu("train", "--identifier", "linear", "--vessel", "ahead.toml", "--trial",
                     "trials/random_01.csv", "--trial", "trials/random_02.csv", "-o",
                     "ahead.onnx", cwd=trial_folder)
    assert done.returncode == 0, done.stderr
    built = vesselfmu("build-surrogate", "ahead.onnx", "-o", "ahead.fmu", cwd=trial_folder)
    assert built.returncode == 0, built.stderr
    variables = {v.name: v for v in read_model_description(
        str(trial_folder / "ahead.fmu")).modelVariables}
    assert float(variables["shaft_speed_minimum"].start) == 0.0
    assert np.isclose(float(variables["water_depth"].start), 1000.0)
