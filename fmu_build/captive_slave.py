"""The generic slave of captive (PMM) plants: prescribed kinematics in, hull forces out.

There is no state: X, Y, N are computed from the inputs whenever they are read
(``hydrodynamic_forces`` of the plant), so they are valid right after the inputs are set, with
or without doStep. Inputs outside the plant's validity (u <= 0, depth below the limit, NaN) give
NaN forces and a logged error, and the next doStep answers fmi2Discard.
"""

from __future__ import annotations

import math

import numpy as np

from .slave_base import VesselSlave

KINEMATICS = ("u", "v", "r", "u_dot", "v_dot", "r_dot")


class CaptivePlantSlave(VesselSlave):
    """Captive-model slave; ``plant_package`` (the vendored :mod:`plants`) is set by a subclass."""

    plant_package = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        plants = self.plant_package
        self.plant = plants.get_plant(self.config["plant"])
        self.params = plants.base.replace_parameters(self.plant.default_parameters,
                                                     self.config["parameters"])
        self.error = None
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
