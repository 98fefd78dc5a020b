"""Fly scenarios on FMUs through fmpy's FMI 2.0 co-simulation binding (the one runner,
:mod:`vesselfmu.surrogates.fmu_runner`).

:class:`ScenarioRunner` reads and extracts an FMU once and flies each scenario on a fresh
instance, or with ``reuse_instance`` on one instance reset (fmi2Reset) between runs, which spares
a long campaign an instantiation per run (a pythonfmu FMU loads its Python slave each time, a
surrogate on onnxruntime its inference session too); after a refused call that instance is freed
and the next run gets a new one. The FMU is extracted and its library loaded once either way
(fmpy's simulate_fmu does both anew on every call). Each run: set the approach
(``scenario.approach.start_values()``: parameters and inputs) during initialisation, then step
with a fixed communication step, the scenario's controller choosing the inputs between steps
from the FMU's outputs (``controller.inputs(time, outputs)``). A scenario names the variables it
needs in ``scenario.interface`` (inputs, outputs). Results are numpy structured arrays indexed
by variable name, like fmpy's own (``run.series["psi"]``): every output and every input of the
FMU; row k holds the outputs at t_k and the inputs held over [t_k, t_k+1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vesselfmu.plants import ConfigurationError
from vesselfmu.surrogates.fmu_runner import FMICallException, FmuFile

SURFACE_VESSEL_OUTPUTS = ("u", "v", "r", "x", "y", "psi", "rudder_angle", "shaft_speed", "speed")
SURFACE_VESSEL_INPUTS = ("rudder_command", "shaft_speed_command", "water_depth")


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


class ScenarioRunner:
    """An FMU read and extracted once, flying scenarios on new instances (``reuse_instance``:
    on one instance, reset between runs; see the module docstring)."""

    def __init__(self, fmu_path, step: float = 0.1, parameters: dict | None = None,
                 reuse_instance: bool = False):
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise ConfigurationError(
                f"communication step must be a finite number > 0 s, got {step!r}")
        self.fmu_path = str(fmu_path)
        self.step = float(step)
        self.parameters = dict(parameters or {})
        self.file = FmuFile(fmu_path)
        unknown = sorted(set(self.parameters) - set(self.file.references))
        if unknown:
            self.file.close()
            raise ConfigurationError(f"FMU {self.fmu_path} has no variable(s) {', '.join(unknown)}")
        self.inputs, self.outputs = self.file.inputs, self.file.outputs
        self.reuse_instance = bool(reuse_instance)
        self._kept = None  # the instance of the last clean run, when reusing

    def close(self) -> None:
        if self._kept is not None:
            self._kept.fmu.freeInstance()
            self._kept = None
        self.file.close()

    def _instance(self, name: str):
        """The kept instance, reset, or a new one (also when the reset is refused)."""
        kept, self._kept = self._kept, None
        if kept is not None:
            try:
                kept.reset()
                return kept
            except FMICallException:
                kept.fmu.freeInstance()
        return self.file.instance(name)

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
        references = self.file.references
        outputs = self.file.refs(self.outputs)
        settings = {**self.parameters, **scenario.approach.start_values()}
        held = {n: settings.get(n, self.file.starts.get(n, 0.0)) for n in self.inputs}
        steps = int(math.ceil(scenario.max_duration / self.step - 1e-9))
        rows = np.zeros((steps + 1, 1 + len(self.outputs) + len(self.inputs)))
        failure = None
        instance = self._instance(scenario.name)
        fmu = instance.fmu
        clean = False
        try:
            try:
                try:
                    instance.initialise(settings)
                except FMICallException as error:
                    if not tolerate_failure:
                        raise
                    failure = f"initialisation refused: {instance.why(error)}"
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
                    fmu.setReal([references[n] for n in changes], list(changes.values()))
                    try:
                        fmu.doStep(currentCommunicationPoint=time, communicationStepSize=self.step)
                    except FMICallException as error:
                        if not tolerate_failure:
                            raise
                        failure = f"step at t = {time:g} s refused: {instance.why(error)}"
                        break
                    values = fmu.getReal(outputs)
                    k += 1
                fmu.terminate()
                clean = failure is None
            finally:
                if clean and self.reuse_instance:
                    self._kept = instance
                else:
                    fmu.freeInstance()
        except Exception as error:  # fmpy raises FMICallException (an Exception) on bad status
            raise SimulationError(f"{scenario.name} on {self.fmu_path} failed: "
                                  f"{instance.why(error)}") from error
        names = ("time",) + self.outputs + self.inputs
        series = np.rec.fromarrays(rows[:k + 1].T, names=",".join(names))
        return Run(scenario=scenario, series=np.asarray(series), executes=controller.executes,
                   step=self.step, failure=failure)
