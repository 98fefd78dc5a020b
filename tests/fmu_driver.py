"""Test shorthands over the one fmpy runner (:mod:`vesselfmu.surrogates.fmu_runner`): an
instantiated FMU2Slave with its value references, initialisation with start values, reading
outputs by name; damaged copies of FMUs for the fault tests."""

from __future__ import annotations

import contextlib
import zipfile

from vesselfmu.surrogates.fmu_runner import FmuFile


def instantiate(path, instance_name="test", tmp_dir=None, messages=None):
    """An instantiated FMU2Slave and its value references; log messages are appended to
    ``messages`` as (status, text) when a list is given."""
    fmu_file = FmuFile(path, tmp_dir)
    instance = fmu_file.instance(instance_name, logging=messages is not None, log=messages)
    instance.fmu.vesselfmu_instance = instance  # keeps the file (its extraction) referenced
    return instance.fmu, fmu_file.references


def initialise(fmu, references, start_values=None):
    """setupExperiment at t = 0 and initialisation with ``start_values`` set in init mode."""
    fmu.vesselfmu_instance.initialise(start_values)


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
