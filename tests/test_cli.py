"""The vesselfmu command line: exit codes, messages naming the problem and what is allowed, no
traceback, checks made before any work starts, nothing half-written on bad input."""

from __future__ import annotations

import json
import os
import signal
import socket
import stat
import subprocess
import sys
import time

import onnx
import pytest

from vesselfmu.fmu_build.archive import FMU_OUTPUT
from vesselfmu.fmu_build.builder import build_plant_fmu
from vesselfmu.plants import ConfigurationError
from vesselfmu.plants.atomic import check_output
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.trials import write_trial_csv

from .command import VESSELFMU, cli, vesselfmu


def _refused(done, message):
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr  # one line, the reason


def test_build_plant_writes_a_valid_fmu(tmp_path):
    done = vesselfmu("build-plant", "tanker", "-o", tmp_path / "t.fmu", "--set",
                     "rudder_limit=0.5", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "t.fmu").stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.fmu"]


@pytest.mark.parametrize("arguments, message", [
    (("build-plant", "supertanker", "-o", "x.fmu"),
     "unknown plant 'supertanker'; allowed: auv, kvlcc2, tanker, usv"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "rudder_limit=0"), "rudder_limit must be"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "minimum_water_depth=10"),
     "must exceed the draft"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "rudder_lim=1"), "allowed:"),
    (("build-plant", "tanker", "-o", "x.fmu", "--set", "rudder_limit"), "NAME=NUMBER"),
    (("build-plant", "tanker", "-o", "no/such/folder/x.fmu"), "no/such/folder does not exist"),
    (("build-plant", "tanker", "-o", "/proc/t.fmu"), "folder /proc does not take new files"),
    (("build-plant", "tanker", "-o", "x.zip"), "FMU file names must end in .fmu"),
    (("build-surrogate", "missing.onnx", "-o", "x.fmu"), "cannot read ONNX model missing.onnx"),
    (("run", "--plant", "supertanker", "-o", "out"), "allowed: auv, kvlcc2, tanker, usv"),
    (("run", "--plant", "usv", "--manoeuvre", "turn35", "-o", "out"),
     "plant 'usv' is steered by thrust and flies its own campaign (thrust_turn50_starboard"),
    (("run", "--step", "0", "-o", "out"), "communication step"),
    (("run", "--step", "-0.1", "-o", "out"), "communication step"),
    (("run", "--manoeuvre", "zigzag", "-o", "out"), "unknown manoeuvre 'zigzag'; allowed:"),
    (("run", "--manoeuvre", "turn90", "-o", "out"),
     "'turn90' needs 90 deg of rudder, beyond the plant's rudder_limit of 35 deg"),
    (("run", "--manoeuvre", "zigzag40_10", "-o", "out"), "beyond the plant's rudder_limit"),
    (("run", "--plant", "kvlcc2", "--manoeuvre", "turn36", "-o", "out"),
     "beyond the plant's rudder_limit of 35 deg"),
    (("run", "--depth-ratio", "1.001", "-o", "out"), "at or below the shallowest water"),
    (("run", "--depth-ratio", "0.8", "-o", "out"), "h/T > 1"),
    (("train", "--identifier", "mlp-lm", "--samples", "-5", "-o", "m.onnx"),
     "--samples must be between 440"),
    (("train", "--identifier", "mlp-lm", "--samples", "0", "-o", "m.onnx"),
     "--samples must be between 440"),
    (("train", "--identifier", "mlp-lm", "--samples", "50", "-o", "m.onnx"),
     "--samples must be between 440 (the fewest the training, validation and test split takes)"),
    (("train", "--identifier", "mlp-lm", "--samples", "ten", "-o", "m.onnx"),
     "invalid int value"),
    (("train", "--identifier", "mlp-lm", "--seed", "-1", "-o", "m.onnx"), "--seed must be"),
    (("train", "--identifier", "mlp-lm", "--plant", "ferry", "-o", "m.onnx"),
     "unknown plant 'ferry'; allowed: auv, kvlcc2, tanker, usv"),
    (("train", "--identifier", "mlp-lm", "--plant", "kvlcc2", "--recipe", "seed000", "-o",
      "m.onnx"), "recipe 'seed000' is for tanker, not 'kvlcc2'; allowed for kvlcc2: random"),
    (("train", "--identifier", "mlp-lm", "-o", "m.txt"), "ONNX model file names must end in .onnx"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "--plant", "tanker",
      "--water-depth", "-5", "-o", "m.onnx"),
     "--water-depth must be a finite depth in m greater than 18.5 m"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "--plant", "tanker",
      "--water-depth", "nan", "-o", "m.onnx"), "--water-depth must be a finite depth"),
    (("train", "--identifier", "mlp-lm", "--water-depth", "50", "-o", "m.onnx"),
     "--water-depth applies to --trial"),
    (("train", "--identifier", "mlp-lm", "--sample-time", "0.5", "-o", "m.onnx"),
     "--sample-time applies to --trial"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "--fmu", "k.fmu", "-o", "m.onnx"),
     "--trial identifies from recorded trials: it cannot be combined with --fmu"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "--samples", "900", "-o",
      "m.onnx"), "cannot be combined with --samples"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "-o", "m.onnx"),
     "recorded trials need the vessel they come from: give --plant NAME"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "--plant", "tanker", "--vessel",
      "v.toml", "-o", "m.onnx"), "not both"),
    (("train", "--identifier", "mlp-lm", "--trial", "t.csv", "--vessel", "v.toml", "-o",
      "m.onnx"), "cannot read vessel file v.toml"),
    (("train", "--identifier", "mlp-lm", "--trial", "missing.csv", "--plant", "tanker", "-o",
      "m.onnx"), "trial missing.csv does not exist"),
    (("validate", "missing.fmu", "other.fmu"), "plant FMU missing.fmu does not exist"),
    (("validate", "a.fmu"), "validate needs a plant FMU and a surrogate FMU"),
    (("validate", "--trial", "t.csv", "a.fmu", "b.fmu"),
     "--trial replays recorded trials on one surrogate FMU; got 2 FMUs"),
    (("validate", "--trial", "t.csv", "missing.fmu"), "surrogate FMU missing.fmu does not exist"),
    (("host-env", "missing.fmu"), "missing.fmu"),
    (("frobnicate",), "invalid choice"),
])
def test_bad_input_exits_2_with_a_clear_message_and_leaves_nothing(tmp_path, arguments, message):
    done = cli(*arguments, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []


def _folder(path):
    path.mkdir()
    return path


def _file(path, text="not ours\n"):
    path.write_text(text)
    return path


@pytest.mark.parametrize("arguments, prepare, message", [
    (("build-plant", "tanker", "-o", "existing"), lambda d: _folder(d / "existing"),
     "a folder of that name exists; give a file name ending in .fmu"),
    (("build-plant", "tanker", "-o", "existing.fmu"), lambda d: _folder(d / "existing.fmu"),
     "a folder of that name exists"),
    (("build-plant", "tanker", "-o", "afile/t.fmu"), lambda d: _file(d / "afile"),
     "afile is a file, not a folder"),
    (("build-plant", "tanker", "-o", "mine.fmu"), lambda d: _file(d / "mine.fmu"),
     "mine.fmu: it exists and is not a vesselfmu FMU; choose another name or give --force"),
    (("train", "--identifier", "linear", "-o", "mine.onnx"), lambda d: _file(d / "mine.onnx"),
     "it exists and is not a vesselfmu ONNX model"),
    (("run", "-o", "out"), lambda d: _file(d / "out"), "a file of that name exists"),
    (("run", "-o", "mine"), lambda d: (_folder(d / "mine"), _file(d / "mine" / "precious.txt")),
     "it exists and is not a vesselfmu main-job output folder (it holds precious.txt)"),
    (("train", "--identifier", "mlp-lm", "--fmu", "kvlcc2.fmu", "-o", "m.onnx"),
     lambda d: build_plant_fmu("kvlcc2", d / "kvlcc2.fmu"),
     "--fmu kvlcc2.fmu is a plant FMU of 'kvlcc2', not a plant FMU of 'tanker' (--plant)"),
])
def test_existing_outputs_and_mismatches_are_refused_and_left_as_they_were(tmp_path, arguments,
                                                                           prepare, message):
    prepare(tmp_path)
    before = {p: p.read_bytes() if p.is_file() else None for p in tmp_path.rglob("*")}
    done = cli(*arguments, cwd=tmp_path)
    _refused(done, message)
    assert {p: p.read_bytes() if p.is_file() else None for p in tmp_path.rglob("*")} == before


def test_outputs_are_checked_before_any_work_starts(tmp_path):
    """A bad -o fails in the time it takes to start, before the dataset is simulated."""
    started = time.perf_counter()
    done = vesselfmu("train", "--identifier", "mlp-lbfgs", "--recipe", "random", "--samples",
                     "60000", "-o", "no/such/dir/m.onnx", cwd=tmp_path)
    _refused(done, "no/such/dir does not exist")
    assert "simulating" not in done.stderr and "training" not in done.stderr
    assert time.perf_counter() - started < 60  # the training itself takes minutes


def _special(kind, folder):
    """A device, FIFO or socket named .fmu in ``folder``: never the machine's own /dev/full,
    which a regression would replace by an FMU."""
    path = folder / f"{kind}.fmu"
    if kind == "device":
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 7))  # what /dev/full is
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        server = socket.socket(socket.AF_UNIX)
        server.bind(str(path))
        server.close()
    return path


@pytest.mark.parametrize("kind", ["device", "fifo", "socket"])
def test_a_non_regular_target_is_never_written_even_with_force(tmp_path, kind):
    """-o /dev/full (or any device, FIFO, socket) is refused with exit 2, --force or not."""
    try:
        target = _special(kind, tmp_path)
    except PermissionError:  # no CAP_MKNOD here: check the real /dev/full, which never writes
        with pytest.raises(ConfigurationError, match="it is a character device"):
            check_output("/dev/full", FMU_OUTPUT, force=True)
        return
    mode = os.stat(target).st_mode
    for force in ((), ("--force",)):
        done = cli("build-plant", "tanker", "-o", target, *force, cwd=tmp_path)
        _refused(done, "vesselfmu writes only regular files and folders")
    assert os.stat(target).st_mode == mode and sorted(tmp_path.iterdir()) == [target]


def test_force_replaces_a_foreign_file_and_a_previous_fmu_is_replaced_without_it(tmp_path):
    (tmp_path / "t.fmu").write_text("somebody's file")
    assert vesselfmu("build-plant", "tanker", "-o", "t.fmu", cwd=tmp_path).returncode == 2
    assert (tmp_path / "t.fmu").read_text() == "somebody's file"
    assert vesselfmu("build-plant", "tanker", "-o", "t.fmu", "--force",
                     cwd=tmp_path).returncode == 0
    first = (tmp_path / "t.fmu").read_bytes()
    done = vesselfmu("build-plant", "tanker", "-o", "t.fmu", "--set", "rudder_limit=0.5",
                     cwd=tmp_path)
    assert done.returncode == 0, done.stderr  # our own FMU: replaced
    assert (tmp_path / "t.fmu").read_bytes() != first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.fmu"]


def test_plants_lists_the_tanker(tmp_path):
    done = vesselfmu("plants", cwd=tmp_path)
    assert done.returncode == 0 and "tanker" in done.stdout


# The heavy dependencies (seconds to import, together): only the commands that use them load them.
HEAVY = ("torch", "onnx", "onnxruntime", "matplotlib", "scipy.signal", "dask")


@pytest.mark.parametrize("arguments, code", [
    (("plants",), 0),
    (("--help",), 0),
    (("plants", "--bogus"), 2),
    (("check", "x.fmu", "--tolerance", "abc"), 2),
    (("build-plant", "tanker", "-o", "t.fmu"), 0),  # with its reference experiments
])
def test_a_command_imports_none_of_the_heavy_dependencies_it_does_not_use(tmp_path, arguments,
                                                                          code):
    """Listing the plants, the help, a refused command line and building a plant FMU import
    none of torch, onnx, onnxruntime, matplotlib, scipy.signal and Dask (python -X importtime
    on the installed executable)."""
    done = subprocess.run([sys.executable, "-X", "importtime", str(VESSELFMU), *arguments],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == code, done.stderr[-2000:]
    imported = {line.rpartition("|")[2].strip() for line in done.stderr.splitlines()
                if line.startswith("import time:")}
    assert "vesselfmu.cli" in imported
    heavy = sorted(m for m in imported if any(m == h or m.startswith(f"{h}.") for h in HEAVY))
    assert heavy == []


@pytest.mark.parametrize("arguments, message", [
    (("train", "--identifier", "mlp-lm", "--samples", "-5", "-o", "m.onnx"), "--samples must be"),
    (("build-plant", "tanker", "-o", "/proc/t.fmu"), "does not take new files"),
    (("run", "--manoeuvre", "turn90", "-o", "out"), "beyond the plant's rudder_limit"),
    (("train", "--identifier", "mlp-lm", "--samples"), "expected one argument"),
])
def test_the_executable_exits_2_without_a_traceback(tmp_path, arguments, message):
    """The same refusals as above from the installed executable, as a process."""
    done = vesselfmu(*arguments, cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_train_writes_an_onnx_model_with_metadata(tmp_path):
    done = vesselfmu("train", "--identifier", "mdrbfn", "--recipe", "prbs", "--samples", "600",
                     "-o", tmp_path / "m.onnx", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "units" in done.stdout and "free-run NRMSE" in done.stdout
    assert "simulating recipe prbs on the Python tanker plant" in done.stderr
    assert "training mdrbfn [100.0%]" in done.stderr
    model = onnx.load(tmp_path / "m.onnx")
    keys = {p.key for p in model.metadata_props}
    assert {"vesselfmu.identifier", "vesselfmu.recipe", "vesselfmu.envelope"} <= keys
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.onnx"]


def test_train_on_a_trial_says_it_reads_the_trial(tmp_path):
    write_trial_csv(make_dataset("prbs", samples=600), tmp_path / "trial.csv")
    refused = cli("train", "--identifier", "linear", "--trial", "trial.csv", "--plant", "tanker",
                  "--water-depth", "50", "-o", "m.onnx", cwd=tmp_path)
    assert refused.returncode == 2 and "trial.csv has one" in refused.stderr  # a depth column
    done = vesselfmu("train", "--identifier", "linear", "--trial", "trial.csv", "--plant",
                     "tanker", "-o", "m.onnx", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "reading 1 trial of tanker" in done.stderr
    assert "recipe" not in done.stderr and "seed000" not in done.stderr


@pytest.mark.parametrize("arguments, message", [
    (("--identifier", "svm", "--recipe", "seed000"), "unknown identifier 'svm'"),
    (("--identifier", "mdrbfn", "--recipe", "sine"), "unknown recipe 'sine'"),
    (("--identifier", "mlp-lm", "--set", "hiden=[3]"), "unknown hyper-parameter"),
    (("--identifier", "mlp-lm", "--set", "hidden"), "NAME=JSON"),
    (("--identifier", "abkowitz", "--set", "test_function=-1"), "test_function must be"),
    (("--identifier", "abkowitz", "--set", "test_function=null", "--set", "folds=1"),
     "folds must be at least 2"),  # null is a value, not a parse error
])
def test_train_refuses_unknown_names_with_exit_2_and_no_file(tmp_path, arguments, message):
    done = cli("train", *arguments, "-o", tmp_path / "m.onnx", cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("signum, code, command, phase", [
    (signal.SIGINT, 130, ("run", "--quick", "-o", "out"), "[3/8]"),  # flying the plant FMU
    (signal.SIGTERM, 143, ("run", "--quick", "-o", "out"),            # in the pythonfmu surrogate
     "co-simulating tanker_mdrbfn.fmu"),
    (signal.SIGINT, 130, ("train", "--identifier", "mlp-lbfgs", "--recipe", "random",
                          "--samples", "20000", "-o", "m.onnx"), "training mlp-lbfgs"),
    (signal.SIGTERM, 143, ("train", "--identifier", "mlp-lbfgs", "--recipe", "random",
                           "--samples", "20000", "-o", "m.onnx"), "simulating recipe"),
])
def test_an_interrupted_command_leaves_nothing_and_says_so_in_one_line(tmp_path, signum, code,
                                                                       command, phase):
    """Ctrl-C (SIGINT) or SIGTERM in any phase of `run` and `train` (plant FMU, pythonfmu
    surrogate, torch training, recipe simulation): exit 128 + signal, one line saying so, no
    traceback, no output and no temporary left behind."""
    process = subprocess.Popen([str(VESSELFMU), *command], cwd=tmp_path,
                               stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    seen = []
    for line in process.stderr:
        seen.append(line)
        if phase in line:
            break
    time.sleep(1.0)  # well inside that phase
    process.send_signal(signum)
    rest = process.communicate(timeout=300)[1]
    assert process.returncode == code, "".join(seen) + rest
    assert "Traceback" not in rest
    name = signal.Signals(signum).name
    assert rest.strip().splitlines()[-1] == (f"vesselfmu: interrupted by {name}"
                                             "; nothing half-written was left")
    assert list(tmp_path.iterdir()) == []


def test_a_model_with_infinity_in_its_metadata_is_refused(model_file, tmp_path):
    """A model written by an older version with a diverged validation (Infinity in its metrics,
    which is not JSON) is unfit: build-surrogate refuses it instead of building an FMU."""
    model = onnx.load(model_file)
    for prop in model.metadata_props:
        if prop.key == "vesselfmu.metrics":
            metrics = json.loads(prop.value)
            metrics["validation"]["free_run_nrmse"] = "INFINITY"
            prop.value = json.dumps(metrics).replace('"INFINITY"', "Infinity")
    onnx.save(model, tmp_path / "diverged.onnx")
    done = cli("build-surrogate", "diverged.onnx", "-o", "diverged.fmu", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "holds Infinity in its metadata" in done.stderr and "retrain it" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["diverged.onnx"]
