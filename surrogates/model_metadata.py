"""The ONNX metadata of a vesselfmu surrogate: one dataclass, written and read here only.

An exported model carries ``metadata_props`` with keys ``vesselfmu.<field>`` and JSON values:
what the surrogate imitates (``plant``, ``draft``, ``length``), how it was made (``identifier``:
name, hyper-parameters, summary, scaling; ``recipe``; ``dataset_sha256``; ``metrics``), what it
takes and gives (``inputs``, ``outputs``, ``units``, ``sample_time``), where it was trained
(``envelope``: feature -> [min, max]) and, for a dynamic surrogate, what an FMU slave needs
(``vehicle``: the layout of :meth:`surrogates.vehicles.Vehicle.as_dict`; ``actuators``: the
actuator settings; ``members``: the number of ensemble members side by side in the step graph,
absent for a single model; ``vessel``: the description of a trial vessel that has no plant in
vesselfmu, :class:`surrogates.vessel.VesselDescription`). ``kind`` is "dynamic" (a step graph)
or "captive" (a force graph).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vesselfmu import plants
from vesselfmu.plants import ConfigurationError
from vesselfmu.plants.base import exposed_parameters, replace_parameters

from .vessel import VesselDescription, vessel_interface, with_wind_inputs

if TYPE_CHECKING:  # onnx (~1 s to import) only where a model is read or written
    import onnx

PREFIX = "vesselfmu."
DYNAMIC, CAPTIVE = "dynamic", "captive"
# The order of the keys in a model (as written since the first release).
ORDER = ("inputs", "outputs", "units", "sample_time", "envelope", "identifier", "recipe",
         "dataset_sha256", "metrics", "plant", "vehicle", "actuators", "draft", "length", "members",
         "vessel")
DYNAMIC_ONLY = ("vehicle", "actuators", "length", "members", "vessel")


def jsonable(value):
    """numpy scalars and arrays and tuples as JSON values."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


@dataclass(frozen=True)
class SurrogateMetadata:
    """The metadata fields (module docstring); ``vehicle`` and ``actuators`` only for dynamic
    surrogates."""

    plant: str
    identifier: dict
    recipe: dict
    dataset_sha256: str
    metrics: dict
    envelope: dict
    inputs: dict
    outputs: dict
    units: dict
    draft: float | None
    sample_time: float | None = None
    length: float | None = None
    vehicle: dict | None = None
    actuators: dict | None = None
    members: int | None = None
    vessel: dict | None = None
    kind: str = DYNAMIC

    def __post_init__(self):
        if self.kind not in (DYNAMIC, CAPTIVE):
            raise ConfigurationError(f"unknown surrogate kind '{self.kind}'; allowed: "
                                     f"{DYNAMIC}, {CAPTIVE}")
        if self.kind == DYNAMIC and (self.vehicle is None or self.actuators is None):
            raise ConfigurationError("the metadata of a dynamic surrogate lack "
                                     "vesselfmu.vehicle or vesselfmu.actuators: retrain it with "
                                     "this version")
        if self.members is not None and not (isinstance(self.members, int)
                                             and self.members >= 2):
            raise ConfigurationError(f"vesselfmu.members must be an integer >= 2, got "
                                     f"{self.members!r}")

    @property
    def member_count(self) -> int:
        """How many models integrate side by side (1 for a single model)."""
        return self.members or 1

    @property
    def spread_states(self) -> tuple[str, ...]:
        """The states an FMU reports the members' spread of: the learned velocities of an
        ensemble, none for a single model."""
        return tuple(self.vehicle.get("learned", ())) if self.member_count > 1 else ()

    def props(self) -> dict[str, str]:
        """``metadata_props`` (key -> JSON text) in :data:`ORDER`; ``kind`` is written for
        captive models only, the fields only dynamic surrogates have when they are set."""
        values = {name: getattr(self, name) for name in ORDER}
        if self.kind != DYNAMIC:
            values = {"kind": self.kind, **values}
        try:  # strict JSON: NaN and Infinity are not JSON, and a model holding them is unfit
            return {f"{PREFIX}{name}": json.dumps(value, default=jsonable, allow_nan=False)
                    for name, value in values.items()
                    if value is not None or name not in DYNAMIC_ONLY}
        except ValueError as error:
            raise ConfigurationError(f"the model's metadata hold a non-finite number ({error})"
                                     ) from None

    @classmethod
    def from_props(cls, props: dict[str, str], source: str = "the model") -> "SurrogateMetadata":
        """The metadata of ``props`` (key -> JSON text); :class:`ConfigurationError` when a
        required field is missing. Keys this version does not know are ignored."""
        def refuse(constant):
            raise ConfigurationError(f"{source} holds {constant} in its metadata: a model whose "
                                     "free run diverged or whose metrics are not finite is "
                                     "unfit; retrain it (this version refuses such models)")

        values = {key[len(PREFIX):]: json.loads(text, parse_constant=refuse)
                  for key, text in props.items() if key.startswith(PREFIX)}
        fields = dataclasses.fields(cls)
        required = [f.name for f in fields if f.default is dataclasses.MISSING]
        missing = [f"{PREFIX}{name}" for name in required if name not in values]
        if missing:
            raise ConfigurationError(f"{source} is not a vesselfmu surrogate: its metadata lack "
                                     f"{', '.join(missing)}")
        return cls(**{f.name: values[f.name] for f in fields if f.name in values})

    @classmethod
    def read(cls, model: bytes, source: str = "the model") -> "SurrogateMetadata":
        """The metadata of serialised ONNX ``model`` (ConfigurationError if it has none)."""
        import onnx
        from google.protobuf.message import DecodeError

        try:
            props = {p.key: p.value for p in onnx.load_from_string(model).metadata_props}
        except (DecodeError, ValueError) as error:
            raise ConfigurationError(f"cannot read ONNX model {source}: {error}") from None
        return cls.from_props(props, source)

    def attach(self, model: onnx.ModelProto) -> None:
        """Write these metadata into ``model``'s metadata_props."""
        import onnx

        onnx.helper.set_model_props(model, self.props())

    def imitated_plant(self) -> plants.Plant:
        """The plant (or trial vessel) this surrogate imitates, with the wind inputs it was
        trained with."""
        if self.vessel is not None:
            plant = vessel_interface(VesselDescription.from_dict(self.vessel,
                                                                 "vesselfmu.vessel"))
        else:
            plant = plants.get_plant(self.plant)
        return with_wind_inputs(plant) if (self.vehicle or {}).get("wind") else plant

    def plant_parameters(self, plant: plants.Plant):
        """The parameters of ``plant`` (the imitated one) with this surrogate's actuator
        settings (those an FMU exposes): what its FMU offers as parameters."""
        exposed = {f.name for f in exposed_parameters(plant.default_parameters)}
        return replace_parameters(plant.default_parameters,
                                  {k: v for k, v in self.actuators.items() if k in exposed})
