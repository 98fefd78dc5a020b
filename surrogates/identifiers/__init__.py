"""The identifiers, by name, with hyper-parameter validation.

``make_identifier("mlp-lm", hidden=(10, 8, 5))`` returns an unfitted estimator; unknown names and
unknown hyper-parameters raise :class:`plants.ConfigurationError` listing what is allowed, and
impossible values one naming the value and what is allowed.
"""

from __future__ import annotations

import inspect

from vesselfmu.plants import ConfigurationError

from .abkowitz import Abkowitz
from .base import Identifier
from .hybrid import Hybrid
from .lbfgs import MLPLBFGS
from .linear import LinearStateSpace
from .lm import MLPLevenbergMarquardt
from .mdrbfn import MDRBFN
from .momentum import MLPBackprop, MLPMomentum
from .relu import ReluMLP
from .rprop import MLPRprop

IDENTIFIERS: dict[str, type[Identifier]] = {
    "mdrbfn": MDRBFN,
    "mlp-lm": MLPLevenbergMarquardt,
    "mlp-rprop": MLPRprop,
    "mlp-lbfgs": MLPLBFGS,
    "mlp-momentum": MLPMomentum,
    "mlp-bp": MLPBackprop,
    "mlp-relu": ReluMLP,
    "linear": LinearStateSpace,
    "abkowitz": Abkowitz,
    "hybrid": Hybrid,
}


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
