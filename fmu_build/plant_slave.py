"""The one generic co-simulation slave for every physics plant (FMI 2.0, pythonfmu runtime).

A generated entry script in the FMU's resources subclasses :class:`PlantSlave` and sets
``plant_package`` to the copy of :mod:`plants` shipped beside it; ``resources/config.json`` names
the plant and its parameter defaults. Variables come from :func:`interface.plant_variables`, in
the order the modelDescription.xml was written from.

Behaviour: inputs are held over each communication step; the step is split into equal RK4
sub-steps of at most ``max_integration_step`` seconds, via :func:`plants.integrators.advance`,
so results match the Python plant exactly. Parameters take effect when initialisation ends (the
initial state, e.g. the straight-line equilibrium, is computed then). Invalid settings or inputs
are logged and answered with an error status, never a crash of the host.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .interface import MAX_STEP_NAME, plant_variables

CONFIG_FILE = "config.json"


def _printf_safe(text: str) -> str:
    """Log text reaches C hosts through printf-style formatting: no raw '%' may pass."""
    return text.replace("%", " percent")


class PlantSlave(Fmi2Slave):
    """Generic plant slave; ``plant_package`` (the vendored :mod:`plants`) is set by a subclass."""

    plant_package = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        with open(os.path.join(self.resources, CONFIG_FILE), encoding="utf-8") as handle:
            config = json.load(handle)
        plants = self.plant_package
        self.plant = plants.get_plant(config["plant"])
        self.base_parameters = plants.base.replace_parameters(self.plant.default_parameters,
                                                              config.get("parameters", {}))
        self.variables = plant_variables(self.plant, self.base_parameters)
        self.values = {v.name: v.start for v in self.variables if v.start is not None}
        self.params = self.base_parameters
        self.time = 0.0
        self.failed = False
        self.state = np.zeros(len(self.plant.states))
        self.outputs = {v.name: 0.0 for v in self.variables if v.causality == "output"}
        for index, variable in enumerate(self.variables):
            self.register_variable(self._scalar(variable, index))
        self._recompute_initial_state(log_failure=False)

    def _scalar(self, variable, index: int) -> Real:
        name = variable.name
        if variable.causality == "output":
            getter, setter = (lambda: self.outputs[name]), None
        else:
            def getter():
                return self.values[name]

            def setter(value):
                self.values[name] = float(value)
        return Real(name, causality=Fmi2Causality[variable.causality],
                    variability=Fmi2Variability[variable.variability],
                    initial=Fmi2Initial[variable.initial] if variable.initial else None,
                    description=variable.description, start=variable.start,
                    getter=getter, setter=setter)

    # ---------------------------------------------------------------- helpers
    def _report(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        self.log(_printf_safe(message), status)

    def _input_vector(self) -> np.ndarray:
        return np.array([self.values[s.name] for s in self.plant.inputs])

    def _publish(self) -> None:
        for name, value in zip(self.plant.state_names, self.state):
            self.outputs[name] = float(value)
        self.outputs.update(self.plant.derived_outputs(self.state, self.params))

    def _recompute_initial_state(self, log_failure: bool = True) -> bool:
        plants = self.plant_package
        try:
            changes = {v.name: self.values[v.name] for v in self.variables if v.role == "parameter"}
            self.params = plants.base.replace_parameters(self.base_parameters, changes)
            conditions = {s.name: self.values[s.name] for s in self.plant.initial_conditions}
            self.state = self.plant.initial_state(self._input_vector(), self.params, conditions)
            plants.integrators.check_step(MAX_STEP_NAME, self.values[MAX_STEP_NAME])
        except ValueError as error:
            if log_failure:
                self._report(f"initialisation failed: {error}")
            return False
        self._publish()
        return True

    # ---------------------------------------------------------------- FMI hooks
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        self.time = float(start_time)

    def enter_initialization_mode(self):
        self._recompute_initial_state(log_failure=False)

    def exit_initialization_mode(self):
        self.failed = not self._recompute_initial_state()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failed:
            self._report("do_step refused: the FMU is in an error state (see earlier messages)")
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self._report(f"do_step refused: communication step {step_size} s must be finite and > 0")
            return False
        try:
            state = self.plant_package.integrators.advance(
                self.plant, self.params, self.state, self._input_vector(), step_size,
                self.values[MAX_STEP_NAME])
            if not np.all(np.isfinite(state)):
                raise self.plant_package.PlantDomainError("state became non-finite")
        except ValueError as error:
            self._report(f"do_step at t = {current_time} s (step {step_size} s) failed: {error}")
            return False
        self.state = state
        self.time = current_time + step_size
        self._publish()
        return True

    # ---------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        return {"values": dict(self.values), "state": [float(s) for s in self.state],
                "time": self.time, "failed": self.failed}

    def _set_fmu_state(self, saved):
        self.values = dict(saved["values"])
        self.time = float(saved["time"])
        self.failed = bool(saved["failed"])
        changes = {v.name: self.values[v.name] for v in self.variables if v.role == "parameter"}
        self.params = self.plant_package.base.replace_parameters(self.base_parameters, changes)
        self.state = np.array(saved["state"], dtype=float)
        self._publish()
