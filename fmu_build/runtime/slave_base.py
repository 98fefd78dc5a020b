"""What every vesselfmu co-simulation slave shares (FMI 2.0 on the pythonfmu runtime).

The variable table comes from ``resources/config.json`` (written by the builder from
:mod:`interface`, the same table the modelDescription.xml was written from), so value references
match by construction. A slave holds inputs and parameters in ``values`` (a Boolean such as
``start_on_equilibrium`` as a bool), its state vector in ``state`` and its outputs in
``outputs``. Subclasses implement ``_start`` (the initial state from the values; raises
ValueError on impossible settings), ``_advance`` (the state after one communication step with
held inputs) and ``_publish`` (outputs from the state).

Every error reaches the host as a status with a logged reason, never as a crash: impossible settings
are logged when initialisation ends, which then answers fmi2Fatal (pythonfmu knows no fmi2Error
there), and every later doStep answers fmi2Discard until fmi2Reset; a failing step (NaN input, depth
below the limit, a communication step that is not finite and > 0 or needs more than ``MAX_SUBSTEPS``
sub-steps) is logged and answered with fmi2Discard, leaving the state as it was. doStep outside the
stepping phase (before exitInitializationMode, after terminate) is refused the same way. An
unexpected exception inside the model is logged with its type and text, answered with fmi2Discard,
and leaves the instance in an error state until it is reset (pythonfmu would otherwise answer
fmi2Fatal, on which some hosts abort). A model that cannot be loaded (``unavailable``: a missing or
corrupted ONNX resource) still instantiates, logs why when initialisation ends and refuses every
step (libcosim and ecos crash when fmi2Instantiate returns NULL). Log text never contains a raw '%'
(C hosts pass it to printf). get/setFMUstate and serialisation cover the whole hidden state.
"""

from __future__ import annotations

import ctypes
import functools
import json
import math
import os
from abc import ABC, abstractmethod

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .interface import BOOLEAN, MAX_STEP_NAME

CONFIG_FILE = "config.json"
# Most sub-steps of max_integration_step one doStep may take (about a minute of a Python plant).
MAX_SUBSTEPS = 1_000_000


class InitialisationFailed(RuntimeError):
    """Raised out of exit_initialization_mode after a failed initialisation."""


# The calls pythonfmu makes into a slave: an exception leaving one becomes fmi2Fatal.
FMI_HOOKS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
             "do_step", "terminate", "get_real", "set_real", "get_boolean", "set_boolean",
             "_get_fmu_state", "_set_fmu_state")


def _survive_pythonfmu_exception_handling(slave) -> None:
    """pythonfmu 0.7.0's handler of a Python exception (PySlaveInstance::handle_py_exception)
    releases one reference each to the slave class, the slave and its log queue, which it goes
    on using (the next calls, fmi2Reset, fmi2FreeInstance): after a few failures in one process
    the host crashes. One reference each is added here, with no container holding them (a
    container would point to freed memory after the release), so the counts come out right."""
    for target in (type(slave), slave, slave.log_queue):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(target))


def _pythonfmu_safe(hook):
    """``hook`` with :func:`_survive_pythonfmu_exception_handling` done once for any exception
    that leaves it (a failed initialisation; a host's KeyboardInterrupt that lands here, which
    pythonfmu then answers with fmi2Fatal)."""
    @functools.wraps(hook)
    def guarded(self, *args, **kwargs):
        try:
            return hook(self, *args, **kwargs)
        except BaseException as error:
            if not getattr(error, "_vesselfmu_survived", False):
                _survive_pythonfmu_exception_handling(self)
                error._vesselfmu_survived = True
            raise
    return guarded


def printf_safe(text: str) -> str:
    """Log text reaches C hosts through printf-style formatting: no raw '%' may pass."""
    return text.replace("%", " percent")


class VesselSlave(Fmi2Slave, ABC):
    """Variable registration, FMI life cycle, error handling and FMU state for vessel slaves."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name in FMI_HOOKS:
            if name in cls.__dict__:
                setattr(cls, name, _pythonfmu_safe(cls.__dict__[name]))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        with open(os.path.join(self.resources, CONFIG_FILE), encoding="utf-8") as handle:
            self.config = json.load(handle)
        self.variables = self.config["variables"]
        self.values = {v["name"]: v["start"] for v in self.variables if v["start"] is not None}
        self.outputs = {v["name"]: 0.0 for v in self.variables if v["causality"] == "output"}
        self.input_names = [v["name"] for v in self.variables if v["role"] == "input"]
        self.time = 0.0
        self.state = np.zeros(0)  # until an initialisation succeeds
        self.failed = False
        self.phase = "instantiated"  # -> initialising -> stepping -> terminated
        self.unavailable = None  # why the model cannot run at all (its ONNX resource), or None
        for variable in self.variables:
            self.register_variable(self._scalar(variable))

    def _scalar(self, variable: dict) -> Real | Boolean:
        """The pythonfmu variable of a table entry: a Real, or a Boolean (held as a bool)."""
        name = variable["name"]
        boolean = variable.get("value_type") == BOOLEAN
        convert = bool if boolean else float
        if variable["causality"] == "output":
            getter, setter = (lambda: self.outputs[name]), None
        else:
            def getter():
                return self.values[name]

            def setter(value):
                self.values[name] = convert(value)
        initial = variable["initial"]
        return (Boolean if boolean else Real)(
            name, causality=Fmi2Causality[variable["causality"]],
            variability=Fmi2Variability[variable["variability"]],
            initial=Fmi2Initial[initial] if initial else None,
            description=variable["description"], start=variable["start"], getter=getter,
            setter=setter)

    def report(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        self.log(printf_safe(message), status)

    def values_of(self, role: str) -> dict:
        return {v["name"]: self.values[v["name"]] for v in self.variables if v["role"] == role}

    def input_vector(self) -> np.ndarray:
        return np.array([self.values[name] for name in self.input_names])

    @abstractmethod
    def _start(self) -> np.ndarray:
        """The initial state from the current values (ValueError for impossible settings)."""

    @abstractmethod
    def _advance(self, state: np.ndarray, step: float) -> np.ndarray:
        """The state after ``step`` seconds with the current inputs held (ValueError if not)."""

    @abstractmethod
    def _publish(self) -> None:
        """Set ``outputs`` from ``state``."""

    def _initialise(self, log_failure: bool) -> bool:
        try:
            if self.unavailable:
                raise ValueError(self.unavailable)
            self.state = self._start()
            self._publish()
        except ValueError as error:
            if log_failure:
                self.report(f"initialisation failed: {error}")
            return False
        except Exception as error:  # noqa: BLE001 - a model bug must not reach the host
            if log_failure:
                self.report(f"initialisation failed: internal error {type(error).__name__}: "
                            f"{error}")
            return False
        return True

    # ---------------------------------------------------------------- FMI hooks
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        self.time = float(start_time)

    def enter_initialization_mode(self):
        self.phase = "initialising"
        self._initialise(log_failure=False)

    def exit_initialization_mode(self):
        self.failed = not self._initialise(log_failure=True)
        self.phase = "stepping"
        if self.failed:
            # The loudest answer pythonfmu 0.7.0 can give: an exception here becomes fmi2Fatal
            # (it has no fmi2Error for this call); the reason was logged just before.
            raise InitialisationFailed("initialisation failed (see the error logged before)")

    def terminate(self):
        self.phase = "terminated"

    def _step_refusal(self, step_size: float) -> str | None:
        """Why a doStep of ``step_size`` seconds cannot be taken now, or None."""
        if self.phase != "stepping":
            return (f"do_step refused: the FMU is {self.phase}; doStep is allowed only after "
                    "exitInitializationMode and before terminate")
        if self.failed:
            return "do_step refused: the FMU is in an error state (see earlier messages)"
        if not (math.isfinite(step_size) and step_size > 0.0):
            return f"do_step refused: communication step {step_size} s must be finite and > 0"
        max_step = self.values.get(MAX_STEP_NAME)
        if max_step and step_size / max_step > MAX_SUBSTEPS:
            return (f"do_step refused: communication step {step_size} s needs more than "
                    f"{MAX_SUBSTEPS} sub-steps of {MAX_STEP_NAME} = {max_step} s")
        return None

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            refusal = self._step_refusal(step_size)
            if refusal:
                self.report(refusal)
                return False
            state = self._advance(self.state, step_size)
            if not math.isfinite(sum(state.tolist())):  # a NaN or an infinity anywhere
                raise ValueError("the state became non-finite")
        except ValueError as error:
            self.report(f"do_step at t = {current_time} s (step {step_size} s) failed: {error}")
            return False
        except Exception as error:  # noqa: BLE001 - a model bug must not reach the host
            self.failed = True
            self.report(f"do_step at t = {current_time} s: internal error "
                        f"{type(error).__name__}: {error}; the FMU stays in an error state "
                        "until it is reset")
            return False
        self.state = state
        self.time = current_time + step_size
        self._publish()
        return True

    # ---------------------------------------------------------------- FMU state
    def _extra_state(self) -> dict:
        """Further hidden state of a subclass (JSON-serialisable)."""
        return {}

    def _restore_extra_state(self, saved: dict) -> None:
        """Restore what ``_extra_state`` saved."""

    def _get_fmu_state(self):
        return {"values": dict(self.values), "state": [float(s) for s in self.state],
                "time": self.time, "failed": self.failed, "phase": self.phase,
                "extra": self._extra_state()}

    def _set_fmu_state(self, saved):
        self.values = dict(saved["values"])
        self.time = float(saved["time"])
        self.failed = bool(saved["failed"])
        self.phase = str(saved["phase"])
        self.state = np.array(saved["state"], dtype=float)
        self._restore_extra_state(saved["extra"])
        self._publish()


for _name in FMI_HOOKS:
    setattr(VesselSlave, _name, _pythonfmu_safe(getattr(VesselSlave, _name)))
