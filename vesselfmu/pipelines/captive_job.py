"""The captive (PMM) job of seed 001: captive plant FMU -> seed 001's matrix flown on it ->
force surrogate (set 1) trained on whole runs -> its captive FMU -> the same matrix -> the
comparison (correlation and NRMSE per split and per test run, linear derivatives of both)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.plants import Plant
from vesselfmu.plants.atomic import write_bytes
from vesselfmu.surrogates.captive import (INPUT_NAMES, INPUT_UNITS, OUTPUT_NAMES, OUTPUT_UNITS,
                                          ForceSurrogate)
from vesselfmu.surrogates.identifiers import make_identifier
from vesselfmu.surrogates.model_metadata import CAPTIVE, SurrogateMetadata
from vesselfmu.surrogates.training import ONNX_OUTPUT
from vesselfmu.validation.pmm import (compare_forces, fly_captive, linear_derivatives,
                                      seed001_matrix, split_runs, stack)

DEFAULT_FORCE_IDENTIFIER = ("mlp-lm", {"hidden": (10, 8, 5), "max_epochs": 60})


def run_captive_job(folder: Path, plant: Plant, identifier=DEFAULT_FORCE_IDENTIFIER, runs=None,
                    progress=print) -> dict:
    """The job (module docstring) on ``plant``, its files in ``folder``.

    Writes ``{plant}_captive.fmu``, ``{plant}_captive_{identifier}.onnx`` and ``.fmu``; returns
    the comparison (pooled r and NRMSE per split, per test run, linear derivatives of plant and
    surrogate, the flown and predicted runs). ``runs`` default to :func:`seed001_matrix`.
    """
    params = plant.default_parameters
    name, hyper = identifier
    captive = build_plant_fmu(plant, folder / f"{plant.name}_captive.fmu", captive=True)
    runs = seed001_matrix() if runs is None else runs
    progress(f"PMM: flying {len(runs)} captive runs on {captive.name}")
    flown = fly_captive(captive, runs, plant)
    roles = split_runs(flown)
    x, y = stack(roles["train"])
    surrogate = ForceSurrogate(make_identifier(name, **hyper), params.length, params.draft)
    progress(f"PMM: training {name} force surrogate on {len(x)} samples")
    surrogate.fit(x, y, validation=stack(roles["validation"]))
    stem = f"{plant.name}_captive_{name.replace('-', '_')}"
    digest = hashlib.sha256(np.ascontiguousarray(np.column_stack([x, y])).tobytes()).hexdigest()
    model = surrogate.to_onnx(SurrogateMetadata(
        kind=CAPTIVE, plant=plant.name,
        identifier={"name": name, "hyper_parameters": surrogate.identifier.get_params(),
                    "summary": surrogate.identifier.summary_},
        inputs={"kinematics": INPUT_NAMES}, outputs={"forces": OUTPUT_NAMES},
        units=dict(zip(INPUT_NAMES + OUTPUT_NAMES, INPUT_UNITS + OUTPUT_UNITS)),
        sample_time=None, envelope=surrogate.envelope_,
        recipe={"name": "seed001 PMM matrix", "runs": len(runs)}, dataset_sha256=digest,
        draft=params.draft, metrics={}))
    write_bytes(folder / f"{stem}.onnx", model, ONNX_OUTPUT)
    surrogate_fmu = build_surrogate_fmu(model, folder / f"{stem}.fmu")
    progress(f"PMM: flying the matrix on {surrogate_fmu.name}")
    predicted = fly_captive(surrogate_fmu, runs, plant)
    comparison = compare_forces(flown, predicted, roles)
    comparison["derivatives"] = {"plant": linear_derivatives(flown, params.length),
                                 "surrogate": linear_derivatives(predicted, params.length)}
    comparison["identifier"] = {"name": name, "summary": surrogate.identifier.summary_}
    comparison["flown"], comparison["predicted"] = flown, predicted
    return comparison
