"""The one generic co-simulation slave for every physics plant.

A generated entry script in the FMU's resources subclasses :class:`PlantSlave` and sets
``plant_package`` to the copy of :mod:`plants` shipped beside it; ``resources/config.json`` names
the plant, its parameter defaults and the variable table.

Inputs are held over each communication step; the step is split into equal RK4 sub-steps of at
most ``max_integration_step`` seconds by :func:`plants.integrators.advance`, so results match the
Python plant exactly. Parameters take effect when initialisation ends (the initial state, e.g.
the straight-line equilibrium, is computed then).
"""

from __future__ import annotations

from .interface import MAX_STEP_NAME
from .slave_base import VesselSlave


class PlantSlave(VesselSlave):
    """Generic plant slave; ``plant_package`` (the vendored :mod:`plants`) is set by a subclass."""

    plant_package = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        plants = self.plant_package
        self.plant = plants.get_plant(self.config["plant"])
        self.state_names = self.plant.state_names
        self.base_parameters = plants.base.replace_parameters(self.plant.default_parameters,
                                                              self.config["parameters"])
        self.params = self.base_parameters
        self._initialise(log_failure=False)

    def _parameters(self):
        return self.plant_package.base.replace_parameters(self.base_parameters,
                                                          self.values_of("parameter"))

    def _start(self):
        self.params = self._parameters()
        self.plant_package.integrators.check_step(MAX_STEP_NAME, self.values[MAX_STEP_NAME])
        return self.plant.initial_state(self.input_vector(), self.params,
                                        self.values_of("initial"))

    def _advance(self, state, step):
        return self.plant_package.integrators.advance(self.plant, self.params, state,
                                                      self.input_vector(), step,
                                                      self.values[MAX_STEP_NAME])

    def _publish(self):
        self.outputs.update(zip(self.state_names, self.state.tolist()))
        self.outputs.update(self.plant.derived_outputs(self.state, self.params))

    def _extra_state(self):
        # The parameters in effect (set when initialisation ended), not the values set since:
        # a restored state runs on as it ran when saved.
        return {"parameters": {name: getattr(self.params, name)
                               for name in self.values_of("parameter")}}

    def _restore_extra_state(self, saved):
        self.params = self.plant_package.base.replace_parameters(self.base_parameters,
                                                                 saved["parameters"])
