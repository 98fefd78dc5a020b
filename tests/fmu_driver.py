"""A minimal fmpy-level master used by the tests: instantiate, initialise, step, read."""

from __future__ import annotations

import contextlib

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


@contextlib.contextmanager
def open_fmu(path, start_values=None, instance_name="test", tmp_dir=None):
    """Yield (fmu, references) after initialisation with ``start_values`` set in init mode."""
    description = read_model_description(str(path))
    unzipdir = extract(str(path), tmp_dir)
    references = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzipdir,
                    modelIdentifier=description.coSimulation.modelIdentifier,
                    instanceName=instance_name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if start_values:
        fmu.setReal([references[n] for n in start_values], list(start_values.values()))
    fmu.exitInitializationMode()
    try:
        yield fmu, references
    finally:
        fmu.terminate()
        fmu.freeInstance()


def read(fmu, references, names):
    return dict(zip(names, fmu.getReal([references[n] for n in names])))
