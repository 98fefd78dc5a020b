"""The identifiers, by name, with hyper-parameter validation.

``make_identifier("mlp-lm", hidden=(10, 8, 5))`` returns an unfitted estimator; unknown names and
unknown hyper-parameters raise :class:`plants.ConfigurationError` listing what is allowed, and
impossible values one naming the value and what is allowed.

:data:`IDENTIFIERS` names every identifier without importing any: its class (and the module's
dependencies, torch for the networks) is imported on the first look-up of its name, so that
listing or checking names costs nothing.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Iterator, Mapping

from vesselfmu.plants import ConfigurationError

from .base import Identifier


class _LazyClasses(Mapping):
    """A read-only mapping of name -> class from name -> "module:ClassName" (modules of this
    package), importing each module when its name is first looked up."""

    def __init__(self, locations: dict[str, str]):
        self._locations = locations

    def __getitem__(self, name: str) -> type[Identifier]:
        module, _, cls = self._locations[name].partition(":")
        return getattr(importlib.import_module(f".{module}", __name__), cls)

    def __iter__(self) -> Iterator[str]:
        return iter(self._locations)

    def __len__(self) -> int:
        return len(self._locations)

    def __contains__(self, name: object) -> bool:
        return name in self._locations

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._locations!r})"


IDENTIFIERS: Mapping[str, type[Identifier]] = _LazyClasses({
    "mdrbfn": "mdrbfn:MDRBFN",
    "mlp-lm": "lm:MLPLevenbergMarquardt",
    "mlp-rprop": "rprop:MLPRprop",
    "mlp-lbfgs": "lbfgs:MLPLBFGS",
    "mlp-momentum": "momentum:MLPMomentum",
    "mlp-bp": "momentum:MLPBackprop",
    "mlp-relu": "relu:ReluMLP",
    "linear": "linear:LinearStateSpace",
    "abkowitz": "abkowitz:Abkowitz",
    "hybrid": "hybrid:Hybrid",
})


def hyper_parameter_names(name: str) -> list[str]:
    return [p for p in inspect.signature(IDENTIFIERS[name].__init__).parameters if p != "self"]


def make_identifier(name: str, **hyper_parameters) -> Identifier:
    """An unfitted identifier called ``name`` with the given hyper-parameters."""
    if name not in IDENTIFIERS:
        raise ConfigurationError(f"unknown identifier '{name}'; allowed: {', '.join(IDENTIFIERS)}")
    allowed = hyper_parameter_names(name)
    unknown = sorted(set(hyper_parameters) - set(allowed))
    if unknown:
        raise ConfigurationError(f"unknown hyper-parameter(s) {', '.join(unknown)} for '{name}'; "
                                 f"allowed: {', '.join(allowed) or 'none'}")
    identifier = IDENTIFIERS[name](**hyper_parameters)
    identifier.check_hyper_parameters()
    return identifier
