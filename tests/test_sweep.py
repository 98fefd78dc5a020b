"""`vesselfmu sweep`: every point of a spec trained on a tiny dataset, built as a native FMU and
validated against the plant FMU through fmpy; one row per point, the figures `vesselfmu
validate` reports, the Pareto sets of the table, resumption, and bad specs refused."""

from __future__ import annotations

import json
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vesselfmu.pipelines import main_job
from vesselfmu.surrogates.model_metadata import SurrogateMetadata
from vesselfmu.validation import sweep

from .command import VESSELFMU, cli, vesselfmu

CAMPAIGN = '[campaign]\nmanoeuvres = ["turn35"]\ndepth_ratios = ["deep"]\n'
# Seed 000's growing RBF network (its default unit budget given, to be recorded) trains on 1000
# samples of the recipe's draw 1; on 3000 its test free run diverges and the model is refused
# (as `vesselfmu train` refuses it, tests/test_structured.py).
SEED = 1
SPEC = (f'identifiers = ["linear", "mdrbfn"]\nnative = true\nstep_cost_steps = 500\n'
        f'seeds = [{SEED}]\n[hyper_parameters.mdrbfn]\nmax_units = [100]\n' + CAMPAIGN)
GROWN = "mdrbfn_max_units-100_random"
CHANNELS = ("u", "v", "r", "x", "y", "psi", "speed")


@dataclass
class Swept:
    """A sweep run twice into one folder: first on 1000 samples in the command's own process,
    then resumed on 1000 and 3000 on two local Dask worker processes (2 points, then 4)."""

    folder: Path
    first: list[dict]
    onnx_modified: dict
    resumed: subprocess.CompletedProcess
    rows: list[dict]


def _table(folder: Path) -> list[dict]:
    return pq.read_table(folder / "out" / "sweep.parquet").to_pylist()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    runs = []
    for samples, workers in (("[1000]", "1"), ("[1000, 3000]", "2")):
        (folder / "sweep.toml").write_text(f"samples = {samples}\n" + SPEC)
        done = vesselfmu("sweep", "sweep.toml", "-o", "out", "--workers", workers, cwd=folder)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "Traceback" not in done.stderr
        runs.append((done, _table(folder)))
        if len(runs) == 1:
            modified = {r["name"]: (folder / "out" / r["onnx"]).stat().st_mtime_ns
                        for r in runs[0][1]}
    return Swept(folder, runs[0][1], modified, runs[1][0], runs[1][1])


def test_the_table_has_one_row_per_point_with_its_parameters(swept):
    out = swept.folder / "out"
    rows = {r["name"]: r for r in swept.rows}
    assert sorted(rows) == sorted([f"{GROWN}_n1000_s{SEED}", f"{GROWN}_n3000_s{SEED}",
                                   f"linear_random_n1000_s{SEED}",
                                   f"linear_random_n3000_s{SEED}"])
    assert len({r["key"] for r in swept.rows}) == 4
    for row in swept.rows:
        hyper = {"max_units": 100} if row["identifier"] == "mdrbfn" else {}
        assert json.loads(row["hyper_parameters"]) == hyper
        assert (row["recipe"], row["seed"], row["ensemble"], row["native"]) == \
            ("random", SEED, 1, True)
        assert row["name"].endswith(f"_random_n{row['samples']}_s{SEED}")
        assert row["step_cost_steps"] == 500 and row["training_seconds"] > 0
        if row["status"] == "refused":
            continue
        assert row["status"] == "ok" and row["failure"] == "", row["failure"]
        assert row["runs"] == 2 and 0 < row["step_cost_us"] < 1e4
        # The kept ONNX file is the point's model, trained on the point's dataset.
        meta = SurrogateMetadata.read((out / row["onnx"]).read_bytes())
        assert meta.identifier["name"] == row["identifier"]
        assert meta.recipe["name"] == "random" and meta.recipe["samples"] == row["samples"]
        assert (out / row["fmu"]).is_file() and row["fmu"] == f"{row['name']}.fmu"
        # A diverged replay is counted and makes its channels' worst error infinite.
        worst = [row[f"worst_{c}_percent"] for c in CHANNELS]
        assert (row["diverged_replays"] > 0) == (not all(map(math.isfinite, worst)))
    report = (out / "report.md").read_text()
    assert all(name in report for name in rows)
    # Errors beyond 1000 % are printed as such, never as their absurd figure.
    absurd = [r[f"worst_{c}_percent"] for r in swept.rows for c in CHANNELS
              if 1000 < r[f"worst_{c}_percent"] < math.inf]
    assert all(f"{value:.2f}" not in report for value in absurd)
    assert not absurd or "| > 1000 |" in report


def test_a_refused_training_is_a_row_with_its_reason(swept):
    refused = next(r for r in swept.rows if r["samples"] == 3000 and
                   r["identifier"] == "mdrbfn")
    assert refused["status"] == "refused"
    assert "refused" in refused["failure"] and "diverged" in refused["failure"]
    assert refused["onnx"] == refused["fmu"] == "" and refused["runs"] == 0
    assert math.isnan(refused["score_percent"]) and math.isnan(refused["step_cost_us"])
    out = swept.folder / "out"
    assert not list(out.glob(f"{GROWN}_n3000*"))
    report = (out / "report.md").read_text()
    assert f"`{refused['name']}` (refused): the trained mdrbfn model is refused" in report
    assert "1 refused" in swept.resumed.stdout


def test_a_resumed_sweep_skips_finished_points(swept):
    assert "4 points, 2 already in sweep.parquet; running 2" in swept.resumed.stderr
    by_key = {r["key"]: r for r in swept.rows}
    for row in swept.first:
        assert by_key[row["key"]] == row  # the same row, not measured again
        onnx = swept.folder / "out" / row["onnx"]
        assert onnx.stat().st_mtime_ns == swept.onnx_modified[row["name"]]
    manifest = json.loads((swept.folder / "out" / ".vesselfmu-output.json").read_text())
    assert manifest["kind"] == "sweep"
    assert {r["fmu"] for r in swept.rows if r["fmu"]} <= set(manifest["entries"])


VALIDATED = (f"{GROWN}_n1000_s{SEED}", f"linear_random_n3000_s{SEED}")


@pytest.fixture(scope="module")
def validated(swept):
    """`vesselfmu validate` of two points' FMUs on the sweep's campaign (run side by side):
    {name: (exit code, report.json)}."""
    gates = [a for c in CHANNELS for a in ("--max-error", f"{c}=1e9")]
    processes = {name: subprocess.Popen(
        [str(VESSELFMU), "validate", "out/tanker.fmu", f"out/{name}.fmu", "--manoeuvre",
         "turn35", "--depth-ratio", "deep", *gates, "-o", f"validate-{name}"],
        cwd=swept.folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for name in VALIDATED}
    results = {}
    for name, process in processes.items():
        stdout, stderr = process.communicate(timeout=300)
        assert "Traceback" not in stderr, stderr
        report = swept.folder / f"validate-{name}" / "report.json"
        results[name] = (process.returncode, json.loads(report.read_text()))
    return results


@pytest.mark.parametrize("name", VALIDATED)
def test_a_points_figures_are_those_vesselfmu_validate_reports(swept, validated, name):
    row = next(r for r in swept.rows if r["name"] == name)
    code, document = validated[name]
    diverged = not math.isfinite(row["score_percent"])  # validate's gates fail on infinity
    assert code == (1 if diverged else 0)
    reported = {g["channel"]: g["worst_percent"] for g in document["gates"]}
    comparisons = document["comparisons"]

    def percent(value):  # strict JSON writes a diverged run's error as null
        return math.inf if value is None else value

    for channel in CHANNELS:
        assert row[f"worst_{channel}_percent"] == percent(reported[channel]), channel
        errors = sorted(percent(c["series_errors"][channel]["max_relative_error"])
                        for c in comparisons)
        assert row[f"median_{channel}_percent"] == (errors[0] + errors[1]) / 2, channel
    diverged_runs = sum(1 for c in comparisons if c["failures"]["replay"] or any(
        e["max_relative_error"] is None for e in c["series_errors"].values()))
    assert row["diverged_replays"] == diverged_runs
    assert row["refused_closed_loop"] == sum(1 for c in comparisons
                                             if c["failures"]["closed_loop"])


def _brute_force_pareto(rows, cost: str, accuracy: str) -> set[str]:
    """Names of the validated rows that no other such row dominates in (cost, accuracy)."""
    eligible = [r for r in rows if r["status"] == "ok" and math.isfinite(r[cost])
                and math.isfinite(r[accuracy])]
    return {p["name"] for p in eligible if not any(
        q[cost] <= p[cost] and q[accuracy] <= p[accuracy]
        and (q[cost] < p[cost] or q[accuracy] < p[accuracy]) for q in eligible)}


def test_the_pareto_sets_are_those_of_the_table(swept):
    out = swept.folder / "out"
    document = json.loads((out / "report.json").read_text())
    assert document["accuracy"]["column"] == "score_percent"
    for name, cost in (("step_cost", "step_cost_us"), ("training_time", "training_seconds")):
        expected = _brute_force_pareto(swept.rows, cost, "score_percent")
        assert expected and set(document["pareto"][name]) == expected, name
    png = (out / "pareto.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert "![accuracy against step cost and training time](pareto.png)" in \
        (out / "report.md").read_text()


finite_or_not = st.one_of(st.integers(0, 4).map(float), st.just(math.inf), st.just(math.nan))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(finite_or_not, finite_or_not), max_size=12))
def test_pareto_optimal_agrees_with_a_brute_force_dominance_check(points):
    costs, errors = [p[0] for p in points], [p[1] for p in points]
    rows = [{"name": str(i), "status": "ok", "c": c, "e": e} for i, (c, e) in enumerate(points)]
    expected = _brute_force_pareto(rows, "c", "e")
    assert {str(i) for i, keep in enumerate(sweep.pareto_optimal(costs, errors)) if keep} == \
        expected


BASE = 'identifiers = ["linear"]\nsamples = [1000]\n'


@pytest.mark.parametrize("text, message", [
    (BASE + 'colour = "red"', "colour: unknown key; allowed: plant, identifiers"),
    ('identifiers = ["lineal"]\nsamples = [1000]', "'lineal' is not allowed; allowed: mdrbfn"),
    ('samples = [1000]', "identifiers: missing"),
    ('identifiers = ["linear"]\nsamples = [100]', "allowed: integers from 440"),
    ('identifiers = ["linear"]\nsamples = [1000, 1000]', "1000 is listed twice"),
    (BASE + "seeds = [-1]", "seeds: -1 is not allowed; allowed: integers >= 0"),
    (BASE + "ensemble = 0", "allowed: integers from 1 (a single model) to 50"),
    (BASE + 'native = "yes"', "native: must be true"),
    (BASE + 'plant = "titanic"', "unknown plant 'titanic'"),
    (BASE + 'recipes = ["seed000"]', "a fixed experiment without a seed"),
    (BASE + 'recipes = ["usv-random"]', "recipe 'usv-random' is for"),
    (BASE + '[hyper_parameters.linear]\nfoo = [1]', "unknown hyper-parameter(s) foo for 'linear'"),
    ('identifiers = ["mlp-lm"]\nsamples = [1000]\n[hyper_parameters.mlp-lm]\nhidden = [[0]]',
     "hidden = [0]: hidden must be a non-empty list of layer sizes > 0"),
    (BASE + '[hyper_parameters.abkowitz]\nthresholds = [[0.0]]', "is not among the identifiers"),
    (BASE + '[campaign]\nmanoeuvres = ["turn"]', "unknown manoeuvre 'turn'"),
    (BASE + '[campaign]\nmanoeuvres = ["turn40"]', "beyond the plant's rudder_limit of 35 deg"),
    (BASE + '[campaign]\ndepth_ratios = [0.5]', "'deep' (1000 m) or a number h/T > 1"),
    (BASE + '[campaign]\nspeed = 3', "campaign.speed: unknown key"),
    (BASE + '[campaign]\nstep = 0', "campaign.step: must be a number > 0 s"),
    (BASE + 'accuracy = "heading"', "'heading' is not a measure; allowed: score"),
    (BASE + 'step_cost_steps = 5', "step_cost_steps: must be an integer from 10"),
    (BASE + 'fmu = "missing.fmu"', "specs/missing.fmu does not exist"),
    (BASE + "samples = [", "is not valid TOML"),
])
def test_a_bad_spec_exits_2_with_a_message_and_writes_nothing(tmp_path, text, message):
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "sweep.toml").write_text(text)
    done = cli("sweep", "specs/sweep.toml", "-o", "out", cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("arguments, message", [
    (("missing.toml",), "cannot read sweep spec missing.toml"),
    (("sweep.toml", "--workers", "0"), "workers must be an integer >= 1"),
    (("sweep.toml", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"), "not both"),
])
def test_bad_arguments_exit_2_and_write_nothing(tmp_path, arguments, message):
    (tmp_path / "sweep.toml").write_text(BASE)
    done = cli("sweep", *arguments, "-o", "out", cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_a_folder_vesselfmu_did_not_write_is_refused_and_left_alone(tmp_path):
    (tmp_path / "sweep.toml").write_text(BASE)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    done = cli("sweep", "sweep.toml", "-o", "out", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "is not a vesselfmu sweep output folder" in done.stderr
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["notes.txt"]


def test_keys_are_stable_and_say_what_a_point_is_measured_on(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text('identifiers = ["linear"]\nsamples = [1000, 2000]\n')
    keys = [p.key for p in sweep.read_spec(spec).points]
    assert keys == [p.key for p in sweep.read_spec(spec).points] and len(set(keys)) == 2
    spec.write_text('identifiers = ["linear"]\nsamples = [2000, 3000]\n')
    assert sweep.read_spec(spec).points[0].key == keys[1]  # the same point, the same key
    spec.write_text('identifiers = ["linear"]\nsamples = [1000]\n[campaign]\nstep = 0.2\n')
    assert sweep.read_spec(spec).points[0].key != keys[0]  # measured otherwise


def test_the_defaults_are_the_commands_own(tmp_path):
    """A spec that names no campaign flies the quick job's, on the tanker, pythonfmu FMUs."""
    (tmp_path / "sweep.toml").write_text(BASE)
    settings_ = sweep.read_spec(tmp_path / "sweep.toml").settings
    assert settings_.manoeuvres == main_job.QUICK_MANOEUVRES
    assert settings_.depth_ratios == main_job.QUICK_DEPTH_RATIOS
    assert (settings_.plant, settings_.native, settings_.accuracy) == ("tanker", False, "score")


def test_files_of_the_sweeps_names_that_vesselfmu_did_not_write_need_force(tmp_path):
    """In a sweep folder of ours, an entry of a name the sweep writes that its manifest does not
    list (a user's report.md) is refused before any work; --force writes over it."""
    from vesselfmu.pipelines import sweep_job
    from vesselfmu.plants import ConfigurationError

    (tmp_path / "sweep.toml").write_text(BASE)
    spec = sweep.read_spec(tmp_path / "sweep.toml")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".vesselfmu-output.json").write_text('{"kind": "sweep", "entries": ["tanker.fmu"]}')
    (out / "report.md").write_text("mine")
    (out / "notes.txt").write_text("mine too")
    with pytest.raises(ConfigurationError, match="it holds report.md, which vesselfmu did not"):
        sweep_job.check_folder(spec, out)
    assert sweep_job.check_folder(spec, out, force=True) == out
    (out / "report.md").unlink()
    assert sweep_job.check_folder(spec, out) == out  # notes.txt is no name of the sweep's
    assert set(sweep_job.planned_entries(spec)) >= {
        "tanker.fmu", "sweep.parquet", ".sweep.parquet.parts", "report.md", "report.json",
        "pareto.png", "linear_random_n1000_s0.onnx", "linear_random_n1000_s0.fmu"}
