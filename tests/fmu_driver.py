"""A minimal fmpy-level master used by the tests (instantiate, initialise, step, read), and
damaged copies of FMUs for the fault tests."""

from __future__ import annotations

import contextlib
import zipfile

from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       free)


def instantiate(path, instance_name="test", tmp_dir=None, messages=None):
    """An instantiated FMU2Slave and its value references; log messages are appended to
    ``messages`` as (status, text) when a list is given."""
    description = read_model_description(str(path))
    unzipdir = extract(str(path), tmp_dir)
    references = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzipdir,
                    modelIdentifier=description.coSimulation.modelIdentifier,
                    instanceName=instance_name)
    if messages is None:
        fmu.instantiate()
        return fmu, references

    def logger(_environment, _name, status, _category, message):
        messages.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    fmu.callbacks_kept_alive = callbacks
    return fmu, references


def initialise(fmu, references, start_values=None):
    """setupExperiment at t = 0 and initialisation with ``start_values`` set in init mode."""
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if start_values:
        fmu.setReal([references[n] for n in start_values], list(start_values.values()))
    fmu.exitInitializationMode()


@contextlib.contextmanager
def open_fmu(path, start_values=None, instance_name="test", tmp_dir=None, messages=None):
    """Yield (fmu, references) after initialisation with ``start_values`` set in init mode."""
    fmu, references = instantiate(path, instance_name, tmp_dir, messages)
    initialise(fmu, references, start_values)
    try:
        yield fmu, references
    finally:
        fmu.terminate()
        fmu.freeInstance()


def read(fmu, references, names):
    return dict(zip(names, fmu.getReal([references[n] for n in names])))


def rebuilt(fmu_path, target, edit):
    """A copy of ``fmu_path`` whose members are passed through ``edit(name, bytes)`` (None
    leaves the member out)."""
    with zipfile.ZipFile(fmu_path) as source, zipfile.ZipFile(target, "w") as copy:
        for info in source.infolist():
            data = edit(info.filename, source.read(info))
            if data is not None:
                copy.writestr(info, data)
    return target


def damaged_onnx(fmu_path, target, damage):
    """A copy of a surrogate FMU whose ONNX resource is "missing" or "corrupted"."""
    def edit(name, data):
        if name.endswith(".onnx"):
            return None if damage == "missing" else b"not a model: 100% garbage"
        return data
    return rebuilt(fmu_path, target, edit)
