"""From a plant (or a plant FMU, or a recorded trial) to a trained surrogate and its ONNX file.

plant -> dataset (recipe) -> contiguous 80/10/10 split -> identifier fitted on the training
segments (early stopping and model selection on the validation segments) -> metrics on the
validation and test segments -> ONNX bytes with metadata.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vesselfmu.plants import Plant, as_plant
from vesselfmu.plants.atomic import OutputKind, write_bytes

from . import datasets
from .dynamics import DynamicSurrogate, free_run_error, training_arrays
from .ensemble import EnsembleSurrogate, fit_ensemble
from .errors import UnfitModelError
from .identifiers import hyper_parameter_names, make_identifier
from .model_metadata import SurrogateMetadata
from .onnx_export import export_model
from .vehicles import vehicle_of
from .vessel import VesselDescription, vessel_interface, with_wind_inputs


def is_surrogate_model(path) -> bool:
    """True for an ONNX file written by vesselfmu (a surrogate with vesselfmu metadata)."""
    try:
        SurrogateMetadata.read(Path(path).read_bytes())
    except (OSError, ValueError):  # ConfigurationError is a ValueError
        return False
    return True


ONNX_OUTPUT = OutputKind("ONNX model", ".onnx", is_surrogate_model)


def check_fit(identifier: str, metrics: dict) -> None:
    """Refuse (:class:`UnfitModelError`) a model whose validation or test free run diverged or
    whose metrics are not finite: it would be written with Infinity in its metadata and an FMU
    built from it would leave the track."""
    for split, values in metrics.items():
        if not math.isfinite(values["free_run_nrmse"]):
            raise UnfitModelError(
                f"the trained {identifier} model is refused: its free run on the {split} "
                "segments diverged (the state became non-finite); nothing was written. Train "
                "with more samples, another recipe or another identifier")
        if not all(math.isfinite(v) for v in values["one_step_nmse"]):
            raise UnfitModelError(f"the trained {identifier} model is refused: its one-step "
                                  f"error on the {split} segments is not finite; nothing was "
                                  "written")


@dataclass
class TrainingResult:
    """A fitted surrogate with its data, metrics and serialized ONNX model."""

    name: str
    surrogate: DynamicSurrogate | EnsembleSurrogate
    dataset: datasets.Dataset
    parts: dict
    metrics: dict
    seconds: float
    onnx: bytes


def split_metrics(surrogate: DynamicSurrogate, segments) -> dict:
    """Free-run error (mean NRMSE of the non-actuator states) and one-step NMSE of the learned
    accelerations."""
    x, y = training_arrays(segments, surrogate.vehicle)
    residual = surrogate.predict(x) - y
    return {"free_run_nrmse": free_run_error([m.predict for m in surrogate.members], segments,
                                             surrogate.vehicle),
            "one_step_nmse": [float(v) for v in np.mean(residual ** 2, axis=0) / np.var(y, axis=0)],
            "samples": int(len(x))}


def load_data(recipe: str, plant: Plant | str = "tanker", fmu=None, **settings
              ) -> datasets.Dataset:
    """The identification dataset of a recipe run on the Python plant or on a plant FMU
    (recorded trials: :func:`surrogates.trials.load_trials`)."""
    return datasets.make_dataset(recipe, plant=plant, fmu=fmu, **settings)


def train_surrogate(identifier: str, dataset: datasets.Dataset, plant: Plant | str = "tanker",
                    hyper_parameters: dict | None = None, draft: float | None = None,
                    length: float | None = None, actuators: dict | None = None,
                    progress=None, ensemble: int = 1, parts: dict | None = None,
                    vessel: VesselDescription | None = None) -> TrainingResult:
    """Fit identifier ``identifier`` on ``dataset`` as a surrogate of ``plant`` (or of the trial
    vessel ``vessel``, whose interface and actuator settings it then takes); actuator settings,
    draft and length default to the plant's. A dataset with wind gives the surrogate wind
    inputs. ``parts`` (train, validation, test lists of datasets) default to the segment split
    of ``dataset`` (:func:`datasets.split`; recorded trials are split by whole runs,
    :func:`surrogates.trials.split_by_runs`). ``ensemble`` > 1 fits that many members
    (:mod:`surrogates.ensemble`), member i with ``random_state`` = the given one (default 0) +
    i where the identifier has one."""
    plant = vessel_interface(vessel) if vessel is not None else as_plant(plant)
    if dataset.wind is not None:
        plant = with_wind_inputs(plant)
    vehicle = vehicle_of(plant, length=length, draft=draft)
    hyper_parameters = dict(hyper_parameters or {})
    settings = actuators or vehicle.actuator_settings(plant.default_parameters)

    def make_member(index: int) -> DynamicSurrogate:
        values = dict(hyper_parameters)
        if "random_state" in hyper_parameter_names(identifier):
            values["random_state"] = int(values.get("random_state", 0)) + index
        return DynamicSurrogate(make_identifier(identifier, **values), vehicle, settings)

    surrogate = make_member(0)  # checks the hyper-parameters before any work
    parts = datasets.split(dataset) if parts is None else parts
    started = time.perf_counter()
    if ensemble == 1:
        surrogate.fit(parts["train"], parts["validation"], progress=progress)
    else:
        surrogate = fit_ensemble(make_member, ensemble, parts["train"], parts["validation"],
                                 progress=progress)
    seconds = time.perf_counter() - started
    metrics = {role: split_metrics(surrogate, parts[role]) for role in ("validation", "test")
               if parts[role]}
    check_fit(identifier, metrics)
    model = export_model(surrogate, identifier_name=identifier, recipe=dataset.recipe,
                         dataset_sha256=dataset.sha256(), sample_time=dataset.sample_time,
                         metrics=metrics, plant=plant.name,
                         vessel=None if vessel is None else vessel.as_dict())
    return TrainingResult(name=identifier, surrogate=surrogate, dataset=dataset, parts=parts,
                          metrics=metrics, seconds=seconds, onnx=model)


def save(result: TrainingResult, path, force: bool = False) -> None:
    """Write the ONNX model atomically (an existing file that is not a vesselfmu ONNX model is
    replaced only with ``force``)."""
    write_bytes(path, result.onnx, ONNX_OUTPUT, force)

