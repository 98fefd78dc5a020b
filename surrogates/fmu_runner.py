"""The one fmpy runner: an FMU read and extracted once, instances made from it, FMI 2.0
co-simulation calls by variable name, and the FMU's log kept so that a refusal says why.

Used wherever vesselfmu runs an FMU: recipes on plant FMUs (:mod:`surrogates.datasets`),
scenarios and replays (:mod:`vesselfmu.validation.cosim`), captive runs
(:mod:`vesselfmu.validation.pmm`), the tests and the benchmarks. fmpy raises
:class:`fmpy.fmi1.FMICallException` on a status worse than fmi2Warning; :meth:`FmuInstance.why`
adds the FMU's last logged error to it. Values are set and read by name whatever their type: a
Boolean (``start_on_equilibrium``) goes through fmi2SetBoolean/fmi2GetBoolean, the rest are Reals.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       free)

from vesselfmu.plants import ConfigurationError

ERROR = 3  # fmi2Error: the level of the messages that say why a call was refused

__all__ = ["ERROR", "FMICallException", "FmuFile", "FmuInstance", "read_description"]


def read_description(path):
    """fmpy's modelDescription of the FMU at ``path`` (ConfigurationError when unreadable)."""
    try:
        return read_model_description(str(path))
    except Exception as error:  # noqa: BLE001 - fmpy raises bare exceptions for bad archives
        raise ConfigurationError(f"cannot read FMU {path}: {error}") from None


class FmuFile:
    """An FMU file: its modelDescription (variables by name) and one extraction, removed by
    :meth:`close` (or on leaving a ``with`` block)."""

    def __init__(self, path, folder=None):
        self.path = Path(path)
        self.description = read_description(self.path)
        variables = self.description.modelVariables
        self.references = {v.name: v.valueReference for v in variables}
        self.starts = {v.name: float(v.start) for v in variables
                       if v.start is not None and v.type == "Real"}
        self.inputs = tuple(v.name for v in variables if v.causality == "input")
        self.outputs = tuple(v.name for v in variables if v.causality == "output")
        self.parameters = tuple(v.name for v in variables if v.causality == "parameter")
        self.booleans = frozenset(v.name for v in variables if v.type == "Boolean")
        self._owned = folder is None
        self.folder = Path(extract(str(self.path), str(folder) if folder else
                                   tempfile.mkdtemp(prefix="vesselfmu-fmu-")))
        self._instances = 0

    def refs(self, names) -> list[int]:
        """Value references of ``names`` (ConfigurationError naming any the FMU lacks)."""
        missing = [n for n in names if n not in self.references]
        if missing:
            raise ConfigurationError(f"FMU {self.path} has no variable(s) {', '.join(missing)}")
        return [self.references[n] for n in names]

    def instance(self, name: str | None = None, logging: bool = True,
                 log: list | None = None) -> "FmuInstance":
        """A new, instantiated instance named ``name`` and a serial number (unique in this
        process); when ``logging``, its messages go to ``log`` (a new list by default)."""
        self._instances += 1
        return FmuInstance(self, f"{name or self.path.stem}_{self._instances}", logging, log)

    def close(self) -> None:
        if self._owned:
            shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class FmuInstance:
    """One instance of an :class:`FmuFile`; ``fmu`` is fmpy's FMU2Slave for anything else
    (FMU states, reset), ``log`` the (status, text) messages it logged."""

    def __init__(self, file: FmuFile, name: str, logging: bool = True, log: list | None = None):
        self.file = file
        self.log: list[tuple[int, str]] = [] if log is None else log
        description = file.description
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=str(file.folder),
                             modelIdentifier=description.coSimulation.modelIdentifier,
                             instanceName=name)
        if logging:
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logged)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        else:
            self.fmu.instantiate()

    def _logged(self, _environment, _name, status, _category, message):
        self.log.append((status, message.decode(errors="replace")))

    @property
    def errors(self) -> list[str]:
        """The messages logged at fmi2Error or worse."""
        return [text for status, text in self.log if status >= ERROR]

    def why(self, error: Exception) -> str:
        """``error`` (a refused call) with the FMU's last logged reason."""
        errors = self.errors
        return f"{error} ({errors[-1]})" if errors else str(error)

    def initialise(self, start: dict | None = None, start_time: float = 0.0) -> None:
        """setupExperiment, then initialisation with ``start`` (name -> value) set in it."""
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(start or {})
        self.fmu.exitInitializationMode()

    def set(self, values: dict) -> None:
        """Set variables by name (Booleans as bool, the rest as Reals)."""
        booleans = {n: bool(v) for n, v in values.items() if n in self.file.booleans}
        reals = {n: v for n, v in values.items() if n not in booleans}
        if reals:
            self.fmu.setReal(self.file.refs(reals), list(reals.values()))
        if booleans:
            self.fmu.setBoolean(self.file.refs(booleans), list(booleans.values()))

    def read(self, names) -> dict:
        """Variables by name (Booleans as bool, the rest as Reals)."""
        names = list(names)
        booleans = [n for n in names if n in self.file.booleans]
        reals = [n for n in names if n not in self.file.booleans]
        values = dict(zip(reals, self.fmu.getReal(self.file.refs(reals)) if reals else ()))
        if booleans:
            flags = self.fmu.getBoolean(self.file.refs(booleans))
            values.update(zip(booleans, map(bool, flags)))
        return {n: values[n] for n in names}

    def reset(self) -> None:
        """fmi2Reset: back to the state just after instantiation (start values), with the log of
        earlier runs cleared, so that :meth:`why` names this run's reasons only."""
        self.fmu.reset()
        self.log.clear()

    def close(self) -> None:
        """terminate (whatever it answers) and free the instance."""
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
