"""Ensembles: ``--ensemble N`` trains N members, the surrogate FMU integrates each on its own
state and outputs their mean with the spread of u, v and r beside ``in_envelope``."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import onnx
import pytest
from fmpy.validation import validate_fmu

from vesselfmu.fmu_build.builder import build_surrogate_fmu
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.dynamics import free_run
from vesselfmu.surrogates.fmu_runner import FmuFile
from vesselfmu.surrogates.training import save, train_surrogate

from tests.command import cli, vesselfmu

MEMBERS = 3
STEP = 1.0  # s, communication step (10 sub-steps of the FMU's 0.1 s)
APPROACH = 7.0  # m/s, the initial surge speed every member starts from
STATES = ("u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed")


@pytest.fixture(scope="module")
def ensemble(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ensemble")
    # abkowitz on the main job's dataset: a model that flies the campaign (fits in seconds).
    trained = train_surrogate("abkowitz", make_dataset("random", samples=30000),
                              ensemble=MEMBERS)
    model = folder / "ensemble.onnx"
    save(trained, model)
    return {"trained": trained, "model": model,
            "python": build_surrogate_fmu(model, folder / "python.fmu"),
            "native": build_surrogate_fmu(model, folder / "native.fmu", native=True,
                                          platforms=("linux64",))}


@pytest.fixture(scope="module")
def small_ensemble(tmp_path_factory):
    """abkowitz members on the quick main job's 6,000 samples, whose depths stop at the
    recipe's h/T = 1.15 and speeds at 66 rpm: beyond, the members extrapolate, each its own
    way."""
    folder = tmp_path_factory.mktemp("small_ensemble")
    trained = train_surrogate("abkowitz", make_dataset("random", samples=6000),
                              ensemble=MEMBERS)
    model = folder / "small.onnx"
    save(trained, model)
    return {"python": build_surrogate_fmu(model, folder / "python.fmu"),
            "native": build_surrogate_fmu(model, folder / "native.fmu", native=True,
                                          platforms=("linux64",))}


def _commands(steps: int, turn_at: int, rudder: float) -> np.ndarray:
    rudder_column = np.where(np.arange(steps) >= turn_at, rudder, 0.0)
    return np.column_stack([rudder_column, np.full(steps, 80.0), np.full(steps, 1000.0)])


def _fly(path, commands) -> np.ndarray:
    """Outputs (steps + 1, states + spreads) of the FMU under held commands, from u = APPROACH."""
    names = STATES + ("u_spread", "v_spread", "r_spread")
    with FmuFile(path) as file, file.instance("ensemble") as fmu:
        fmu.set(dict(zip(("rudder_command", "shaft_speed_command", "water_depth"),
                         commands[0])))
        fmu.initialise({"start_on_equilibrium": False, "initial_surge_speed": APPROACH})
        rows = [list(fmu.read(names).values())]
        for k, row in enumerate(commands):
            fmu.set(dict(zip(("rudder_command", "shaft_speed_command", "water_depth"), row)))
            fmu.fmu.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
            rows.append(list(fmu.read(names).values()))
    return np.array(rows)


def test_the_ensemble_fmus_declare_the_spread_outputs_and_validate(ensemble):
    for kind in ("python", "native"):
        assert validate_fmu(str(ensemble[kind])) == []
        with FmuFile(ensemble[kind]) as file:
            units = {v.name: v.unit for v in file.description.modelVariables}
            causality = {v.name: v.causality for v in file.description.modelVariables}
        assert {n: units[n] for n in ("u_spread", "v_spread", "r_spread")} == {
            "u_spread": "m/s", "v_spread": "m/s", "r_spread": "rad/s"}
        assert all(causality[n] == "output" for n in ("u_spread", "v_spread", "r_spread",
                                                      "in_envelope"))
    meta = {p.key: p.value for p in onnx.load(ensemble["model"]).metadata_props}
    assert json.loads(meta["vesselfmu.members"]) == MEMBERS


def test_the_fmu_outputs_the_mean_of_the_members_each_flown_on_its_own(ensemble):
    """The members flown one by one in numpy (surrogates.dynamics.free_run, not the step graph)
    from the same start: the FMU's states are their mean and its spreads their sample standard
    deviation (zero at the start, where every member is in the same state)."""
    steps, turn_at = 400, 100
    commands = _commands(steps, turn_at, np.radians(20.0))
    members = ensemble["trained"].surrogate.members
    start = np.array([APPROACH, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 80.0])
    runs = np.array([free_run(m, start, commands, STEP) for m in members])
    mean, spread = runs.mean(axis=0), runs.std(axis=0, ddof=1)
    assert np.all(np.isfinite(runs))
    for kind in ("python", "native"):
        flown = _fly(ensemble[kind], commands)
        scale = np.maximum(np.abs(mean).max(axis=0), 1e-9)
        assert np.max(np.abs(flown[:, :8] - mean) / scale) < 1e-8, kind
        spread_scale = np.maximum(spread[:, :3].max(axis=0), 1e-12)
        assert np.max(np.abs(flown[:, 8:] - spread[:, :3]) / spread_scale) < 1e-6, kind
        assert np.all(flown[0, 8:] == 0.0) and np.all(flown[-50:, 8:] > 0.0), kind


def test_native_and_python_ensembles_agree_and_the_native_state_restores(ensemble):
    commands = _commands(300, 50, np.radians(-15.0))
    python, native = _fly(ensemble["python"], commands), _fly(ensemble["native"], commands)
    assert np.max(np.abs(python - native)) < 1e-9 * max(1.0, np.abs(python).max())
    with FmuFile(ensemble["native"]) as file, file.instance("restore") as fmu:
        fmu.initialise({"start_on_equilibrium": False, "initial_surge_speed": APPROACH,
                        "rudder_command": -0.26})
        for k in range(50):
            fmu.fmu.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
        saved = fmu.fmu.getFMUstate()
        names = ("y", "v_spread", "r_spread")
        for k in range(50, 100):
            fmu.fmu.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
        first = fmu.read(names)
        fmu.fmu.setFMUstate(saved)
        for k in range(50, 100):
            fmu.fmu.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
        assert fmu.read(names) == first and first["r_spread"] > 0


@pytest.mark.parametrize("value", ["0", "51", "two", "-3"])
def test_a_bad_ensemble_size_is_refused_before_any_work(tmp_path, value):
    done = cli("train", "--identifier", "linear", "--recipe", "random", "--samples", "4000",
               "--ensemble", value, "-o", tmp_path / "m.onnx", cwd=tmp_path)
    assert done.returncode == 2
    assert "ensemble size must be an integer from 1" in done.stderr and "50" in done.stderr
    assert "Traceback" not in done.stderr and list(tmp_path.iterdir()) == []


def test_the_cli_trains_an_ensemble_and_a_single_model_has_no_spread(tmp_path):
    done = vesselfmu("train", "--identifier", "linear", "--recipe", "random", "--samples",
                     "4000", "--ensemble", "2", "-o", tmp_path / "two.onnx", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "ensemble of 2 members" in done.stdout
    single = vesselfmu("train", "--identifier", "linear", "--recipe", "random", "--samples",
                       "4000", "-o", tmp_path / "one.onnx", cwd=tmp_path)
    assert single.returncode == 0, single.stderr
    meta = {p.key for p in onnx.load(tmp_path / "one.onnx").metadata_props}
    assert "vesselfmu.members" not in meta
    fmu = build_surrogate_fmu(tmp_path / "one.onnx", tmp_path / "one.fmu", native=True)
    with FmuFile(fmu) as file:
        assert not [v.name for v in file.description.modelVariables
                    if v.name.endswith("_spread")]


def test_validate_reports_the_spread_beside_the_error_and_their_rank_correlation(
        ensemble, tanker_fmu, tmp_path):
    """Through the installed CLI: the report of an ensemble FMU against the plant FMU gives per
    run the spread and the replay error of u, v and r, and Spearman's rank correlation of the
    two over the runs, recomputed here from the per-run figures with scipy."""
    from scipy.stats import spearmanr
    done = vesselfmu("validate", tanker_fmu, ensemble["native"], "--manoeuvre", "turn35",
                     "--manoeuvre", "zigzag10_10", "--depth-ratio", "deep", "--depth-ratio",
                     "2.0", "-o", tmp_path / "report", cwd=tmp_path)
    assert done.returncode in (0, 1), done.stderr
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    runs = [c for c in report["comparisons"] if not c["failures"]["replay"]]
    assert len(runs) == 8
    correlation = report["spread_error_correlation"]
    assert correlation["runs"] == len(runs)
    for channel in ("u", "v", "r"):
        spread = [c["spread"][channel] for c in runs]
        error = [c["series_errors"][channel]["max_relative_error"] for c in runs]
        assert all(s > 0 for s in spread)
        expected = spearmanr(spread, error).statistic
        assert correlation["per_channel"][channel] == pytest.approx(expected, abs=1e-12)
    assert "Spearman rank correlation of spread and error over 8 runs" in (
        tmp_path / "report" / "report.md").read_text()


def test_a_member_that_diverges_is_left_out_and_the_fmu_says_so(small_ensemble):
    """The 35 deg turn to port at h/T = 1.08 from 7 m/s, shallower than the small ensemble's
    data: members leave the others (their sway speed runs away). The FMU
    (pythonfmu and native alike) flies on with the remaining members: every step succeeds, a
    warning names each member that leaves, in_envelope is 0 from then on (outside the data's
    depths it is 0 from the start), the state stays finite and within the range a ship can
    have, and the spreads are finite while two members are left and +inf once fewer are (one
    member cannot say how unsure it is)."""
    depth = 1.08 * 18.46
    names = STATES + ("u_spread", "v_spread", "r_spread", "in_envelope")
    flown = {}
    for kind in ("python", "native"):
        with FmuFile(small_ensemble[kind]) as file, file.instance("turn") as fmu:
            fmu.set({"rudder_command": -np.radians(35.0), "water_depth": depth})
            fmu.initialise({"start_on_equilibrium": False, "initial_surge_speed": APPROACH})
            rows = []
            for k in range(1300):
                fmu.fmu.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
                rows.append(list(fmu.read(names).values()))
            warnings = [text for _, text in fmu.log if "ensemble member" in text]
        rows = np.array(rows)
        assert len(warnings) >= 1, kind  # a member left the others
        assert len(warnings) <= MEMBERS - 1, kind  # and at least one flew on
        assert all("diverged" in w for w in warnings), warnings
        states, spreads = rows[:, :len(STATES)], rows[:, len(STATES):-1]
        assert np.all(np.isfinite(states)), kind
        assert np.max(np.abs(states[:, 1])) < 5.0 and np.max(states[:, 0]) < 10.0, kind
        # rows[k] ends the step from t = k STEP: a member that diverges in it (warned at a t
        # in [k STEP, (k + 1) STEP)) is left out of that row on
        left = [math.floor(float(re.search(r"at t = ([0-9.]+) s", w).group(1)) / STEP + 1e-9)
                for w in warnings]
        assert 0 <= left[0] < 1300 and left == sorted(left), kind
        assert np.all(rows[left[0]:, -1] == 0.0), kind  # in_envelope 0 from the first on
        alone = left[MEMBERS - 2] if len(left) >= MEMBERS - 1 else len(rows)
        assert np.all(np.isfinite(spreads[:alone])) and np.all(spreads[:alone] >= 0), kind
        assert np.all(np.isposinf(spreads[alone:])), kind
        flown[kind] = rows
    np.testing.assert_allclose(flown["python"], flown["native"], rtol=0, atol=1e-9)
