"""Fly scenarios on FMUs through fmpy's FMI 2.0 co-simulation binding.

:class:`FmuRunner` extracts and parses an FMU once and runs each scenario on a fresh instance:
set the approach (``scenario.approach.start_values()``: parameters and inputs) during
initialisation, then step with a fixed communication step, the scenario's controller choosing the
inputs between steps from the FMU's outputs (``controller.inputs(time, outputs)``). A scenario
names the variables it needs in ``scenario.interface`` (inputs, outputs). Results are numpy
structured arrays indexed by variable name, like fmpy's own (``run.series["psi"]``): every output
and every input of the FMU; row k holds the outputs at t_k and the inputs held over [t_k, t_k+1).
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       free)

from plants import ConfigurationError

SURFACE_VESSEL_OUTPUTS = ("u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed", "speed")
SURFACE_VESSEL_INPUTS = ("rudder_command", "shaft_speed_command", "water_depth")
ERROR_STATUS = 3  # fmi2Error: the log messages that say why a call was refused


class SimulationError(RuntimeError):
    """An FMU refused a call (an error status) during a scenario."""


@dataclass
class Run:
    """One scenario flown on one FMU."""

    scenario: object
    series: np.ndarray
    executes: list[tuple[float, float]]
    step: float
    failure: str | None = None  # why the run stopped early (a refused step), if it did

    @property
    def approach_speed(self) -> float:
        """Speed at time zero (the rudder order) [m/s]."""
        return float(self.series["speed"][0])


class _Log:
    """An FMU instance's log callbacks, keeping its error messages (the reasons of refusals)."""

    def __init__(self):
        self.errors: list[str] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def _log(self, _environment, _name, status, _category, message):
        if status >= ERROR_STATUS:
            self.errors.append(message.decode(errors="replace"))

    def why(self, error: Exception) -> str:
        """The refusal ``error`` with the FMU's last logged reason."""
        return f"{error} ({self.errors[-1]})" if self.errors else str(error)


class FmuRunner:
    """An FMU loaded once, flying scenarios on new instances."""

    def __init__(self, fmu_path, step: float = 0.1, parameters: dict | None = None):
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise ConfigurationError(f"communication step must be a finite number > 0 s, got {step!r}")
        self.fmu_path = str(fmu_path)
        self.step = float(step)
        self.parameters = dict(parameters or {})
        try:
            self.model_description = read_model_description(self.fmu_path)
        except Exception as error:  # fmpy raises bare exceptions for unreadable archives
            raise ConfigurationError(f"cannot read FMU {self.fmu_path}: {error}") from error
        variables = self.model_description.modelVariables
        self.references = {v.name: v.valueReference for v in variables}
        self.starts = {v.name: float(v.start) for v in variables if v.start is not None}
        self.inputs = tuple(v.name for v in variables if v.causality == "input")
        self.outputs = tuple(v.name for v in variables if v.causality == "output")
        unknown = sorted(set(self.parameters) - set(self.references))
        if unknown:
            raise ConfigurationError(f"FMU {self.fmu_path} has no variable(s) {', '.join(unknown)}")
        self._unzipdir = extract(self.fmu_path, tempfile.mkdtemp(prefix="vesselfmu-fmu-"))
        self._instances = 0

    def close(self) -> None:
        shutil.rmtree(self._unzipdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def check(self, scenario) -> None:
        """Raise ConfigurationError unless the FMU has the variables ``scenario`` needs."""
        inputs, outputs = scenario.interface
        missing = [n for n in inputs if n not in self.inputs]
        missing += [n for n in outputs if n not in self.outputs]
        if missing:
            raise ConfigurationError(f"FMU {self.fmu_path} lacks the variables "
                                     f"{', '.join(missing)} that {scenario.name} needs")

    def run(self, scenario, tolerate_failure: bool = False) -> Run:
        """Fly ``scenario`` from its approach until its controller is finished or time runs out.

        A refused initialisation or step raises :class:`SimulationError`, or with
        ``tolerate_failure`` ends the run there (``Run.failure`` says why): a diverging surrogate
        is a result, not a crash.
        """
        self.check(scenario)
        controller = scenario.controller()
        self._instances += 1
        fmu = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self._unzipdir,
                        modelIdentifier=self.model_description.coSimulation.modelIdentifier,
                        instanceName=f"{scenario.name}_{self._instances}")
        outputs = [self.references[n] for n in self.outputs]
        settings = {**self.parameters, **scenario.approach.start_values()}
        held = {n: settings.get(n, self.starts.get(n, 0.0)) for n in self.inputs}
        steps = int(math.ceil(scenario.max_duration / self.step - 1e-9))
        rows = np.zeros((steps + 1, 1 + len(self.outputs) + len(self.inputs)))
        failure = None
        log = _Log()
        try:
            fmu.instantiate(callbacks=log.callbacks, loggingOn=True)
            try:
                fmu.setupExperiment(startTime=0.0)
                fmu.enterInitializationMode()
                fmu.setReal([self.references[n] for n in settings], list(settings.values()))
                try:
                    fmu.exitInitializationMode()
                except FMICallException as error:
                    if not tolerate_failure:
                        raise
                    failure = f"initialisation refused: {log.why(error)}"
                values = fmu.getReal(outputs)
                rows[0] = (0.0, *values, *held.values())
                k = 0
                while failure is None:
                    time = k * self.step
                    changes = controller.inputs(time, dict(zip(self.outputs, values)))
                    held.update(changes)
                    rows[k] = (time, *values, *held.values())
                    if controller.finished or k == steps:
                        break
                    fmu.setReal([self.references[n] for n in changes], list(changes.values()))
                    try:
                        fmu.doStep(currentCommunicationPoint=time, communicationStepSize=self.step)
                    except FMICallException as error:
                        if not tolerate_failure:
                            raise
                        failure = f"step at t = {time:g} s refused: {log.why(error)}"
                        break
                    values = fmu.getReal(outputs)
                    k += 1
                fmu.terminate()
            finally:
                fmu.freeInstance()
        except Exception as error:  # fmpy raises FMICallException (an Exception) on bad status
            raise SimulationError(f"{scenario.name} on {self.fmu_path} failed: "
                                  f"{log.why(error)}") from error
        names = ("time",) + self.outputs + self.inputs
        series = np.rec.fromarrays(rows[:k + 1].T, names=",".join(names))
        return Run(scenario=scenario, series=np.asarray(series), executes=controller.executes,
                   step=self.step, failure=failure)
