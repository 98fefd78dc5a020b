"""The vesselfmu command line: exit codes, messages, and nothing half-written on bad input."""

from __future__ import annotations

import subprocess
import sys

import pytest


def vesselfmu(*arguments, cwd):
    return subprocess.run([sys.executable, "-m", "validation.cli", *map(str, arguments)],
                          cwd=cwd, capture_output=True, text=True, timeout=600)


def test_build_plant_writes_a_valid_fmu(tmp_path):
    done = vesselfmu("build-plant", "tanker", "-o", tmp_path / "t.fmu", "--set",
                     "rudder_limit=0.5", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "t.fmu").stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.fmu"]


@pytest.mark.parametrize("arguments, message", [
    (("build-plant", "supertanker", "-o", "x.fmu"), "unknown plant 'supertanker'; allowed: auv, kvlcc2, tanker, usv"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "rudder_limit=0"), "rudder_limit must be"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "minimum_water_depth=10"),
     "must exceed the draft"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "rudder_lim=1"), "allowed:"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "rudder_limit"), "NAME=NUMBER"),
    (("build-plant", "tanker", "-o", "no/such/folder/x.fmu"), "does not exist"),
    (("run", "--plant", "supertanker", "-o", "out"), "allowed: auv, kvlcc2, tanker, usv"),
    (("run", "--plant", "usv", "--manoeuvre", "turn35", "-o", "out"),
     "plant 'usv' is steered by thrust and flies its own campaign (thrust_turn50_starboard"),
    (("run", "--step", "0", "-o", "out"), "communication step"),
    (("run", "--step", "-0.1", "-o", "out"), "communication step"),
    (("run", "--manoeuvre", "zigzag", "-o", "out"), "unknown manoeuvre 'zigzag'; allowed:"),
    (("run", "--depth-ratio", "1.001", "-o", "out"), "at or below the shallowest water"),
    (("run", "--depth-ratio", "0.8", "-o", "out"), "h/T > 1"),
    (("frobnicate",), "invalid choice"),
])
def test_bad_input_exits_2_with_a_clear_message_and_leaves_nothing(tmp_path, arguments, message):
    done = vesselfmu(*arguments, cwd=tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_output_folder_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "out").write_text("not a folder")
    done = vesselfmu("run", "-o", "out", cwd=tmp_path)
    assert done.returncode == 2 and "a file of that name exists" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_plants_lists_the_tanker(tmp_path):
    done = vesselfmu("plants", cwd=tmp_path)
    assert done.returncode == 0 and "tanker" in done.stdout


def test_train_writes_an_onnx_model_with_metadata(tmp_path):
    done = vesselfmu("train", "--identifier", "mdrbfn", "--recipe", "prbs", "--samples", "600",
                     "-o", tmp_path / "m.onnx", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "units" in done.stdout and "free-run NRMSE" in done.stdout
    assert "training mdrbfn [100.0%]" in done.stderr
    import onnx

    model = onnx.load(tmp_path / "m.onnx")
    keys = {p.key for p in model.metadata_props}
    assert {"vesselfmu.identifier", "vesselfmu.recipe", "vesselfmu.envelope"} <= keys
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.onnx"]


@pytest.mark.parametrize("arguments, message", [
    (("--identifier", "svm", "--recipe", "seed000"), "unknown identifier 'svm'"),
    (("--identifier", "mdrbfn", "--recipe", "sine"), "unknown recipe 'sine'"),
    (("--identifier", "mlp-lm", "--set", "hiden=[3]"), "unknown hyper-parameter"),
    (("--identifier", "mlp-lm", "--set", "hidden"), "NAME=JSON"),
])
def test_train_refuses_unknown_names_with_exit_2_and_no_file(tmp_path, arguments, message):
    done = vesselfmu("train", *arguments, "-o", tmp_path / "m.onnx", cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr
    assert list(tmp_path.iterdir()) == []
