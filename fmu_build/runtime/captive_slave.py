"""The generic slaves of captive (PMM) models: prescribed kinematics in, hull forces out.

There is no state: X, Y, N are computed from the inputs whenever they are read (the plant's
``hydrodynamic_forces``, or a force surrogate's ONNX graph), so they are valid right after the
inputs are set, with or without doStep. Inputs outside the model's validity (u <= 0, depth below
the limit, NaN) give NaN forces and a logged error, and the next doStep answers fmi2Discard.
"""

from __future__ import annotations

import math
from abc import abstractmethod

import numpy as np

from .onnx_session import session_or_reason
from .slave_base import VesselSlave

KINEMATICS = ("u", "v", "r", "u_dot", "v_dot", "r_dot")
INPUTS = KINEMATICS + ("rudder_angle", "shaft_speed", "water_depth")


class CaptiveSlave(VesselSlave):
    """Stateless slave whose outputs X, Y, N are ``_forces()`` of the current inputs."""

    error = None

    @abstractmethod
    def _forces(self) -> tuple[float, float, float]:
        """X, Y, N for the current inputs (NaN, with ``error`` set, where undefined)."""

    def get_real(self, vrs):
        self.outputs.update(zip(("X", "Y", "N"), self._forces()))
        return super().get_real(vrs)

    def _start(self):
        return np.zeros(0)

    def _advance(self, state, step):
        self._forces()
        if self.error:
            raise ValueError(self.error)
        return state

    def _publish(self):
        self.outputs.update(zip(("X", "Y", "N"), self._forces()))


class CaptivePlantSlave(CaptiveSlave):
    """Captive-model slave; ``plant_package`` (the vendored :mod:`plants`) is set by a subclass."""

    plant_package = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        plants = self.plant_package
        self.plant = plants.get_plant(self.config["plant"])
        self.params = plants.base.replace_parameters(self.plant.default_parameters,
                                                     self.config["parameters"])
        self._initialise(log_failure=False)

    def _forces(self):
        kinematics = [self.values[n] for n in KINEMATICS]
        try:
            forces = self.plant.hydrodynamic_forces(kinematics, self.values["rudder_angle"],
                                                    self.values["shaft_speed"],
                                                    self.values["water_depth"], self.params)
            if not all(math.isfinite(f) for f in forces):
                raise ValueError(f"non-finite forces for inputs {kinematics}")
        except ValueError as error:
            if str(error) != self.error:
                self.report(f"forces undefined: {error}")
            self.error = str(error)
            return (math.nan,) * 3
        self.error = None
        return forces


class CaptiveSurrogateSlave(CaptiveSlave):
    """Captive-model slave of a force surrogate: the ONNX graph ``kinematics`` -> ``forces``."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.session, self.unavailable = session_or_reason(self.resources, self.config["model"])
        self.draft = float(self.config["draft"])
        self._initialise(log_failure=False)

    def _forces(self):
        if self.session is None:
            self.error = self.unavailable
            return (math.nan,) * 3
        row = np.array([[self.values[n] for n in INPUTS]])
        if not np.all(np.isfinite(row)) or not row[0, -1] > self.draft:
            error = (f"inputs must be finite with water_depth above the draft ({self.draft} m), "
                     f"got {row[0].tolist()}")
            if error != self.error:
                self.report(f"forces undefined: {error}")
            self.error = error
            return (math.nan,) * 3
        self.error = None
        return tuple(float(f) for f in self.session.run(None, {"kinematics": row})[0][0])
