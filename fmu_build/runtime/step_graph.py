"""How a surrogate slave evaluates its ONNX step graph (state, command, dt, actuator ->
next_state, state_derivative, next_features; a batch of one).

Two evaluators, the same graph: :class:`CompiledStepGraph`, the graph translated to C and
compiled when the FMU was built (:func:`vesselfmu.fmu_build.onnx_to_c.library_source`), called
through ctypes on preallocated buffers: microseconds instead of an onnxruntime call, which costs
per node of the graph; and :class:`OnnxStepGraph`, onnxruntime on the ONNX file itself, used
where no compiled library fits the host (another platform or machine, no compiler at build time,
a library that does not match the model beside it). ``config["compiled_step"]`` (the builder's)
names the library per FMI platform folder with the machine it was compiled for, the argument
sizes and the SHA-256 of the ONNX file, which the library exports too.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform

import numpy as np

from .host import platform_folder
from .onnx_session import ModelResourceError, open_session

INPUTS = ("state", "command", "dt", "actuator")


class OnnxStepGraph:
    """The step graph run by onnxruntime (one single-threaded session)."""

    kind = "onnxruntime"

    def __init__(self, resources: str, file_name: str):
        self.session = open_session(resources, file_name)
        self.low = self.high = None

    def run(self, state: np.ndarray, command: np.ndarray, dt: float, actuator: np.ndarray):
        """(next_state, state_derivative, next_features), each a new 1-D array."""
        outputs = self.session.run(None, {"state": state[None, :],
                                          "command": np.array([command], dtype=float),
                                          "dt": np.array([[dt]]),
                                          "actuator": actuator[None, :]})
        return tuple(output[0] for output in outputs)

    def watch(self, low, high) -> None:
        """The bounds of each feature that :meth:`advance` tests."""
        self.low, self.high = np.array(low, dtype=float), np.array(high, dtype=float)

    def advance(self, state, command, dt: float, actuator, count: int):
        """(state, features, inside) after ``count`` steps of ``dt``, each from the state the
        last one reached; inside: every feature of the last step within the bounds given to
        :meth:`watch` (a NaN is outside)."""
        for _ in range(count):
            state, _, features = self.run(state, command, dt, actuator)
        inside = bool(np.all(self.low <= features) and np.all(features <= self.high))
        return state, features, inside


class CompiledStepGraph:
    """The step graph compiled to a shared library, called through ctypes on one buffer (the
    graph's inputs, then its outputs, flat, then the features' bounds) that the arrays below are
    views of (:func:`vesselfmu.fmu_build.onnx_to_c.library_source`)."""

    kind = "compiled C"

    def __init__(self, path: str, function: str, advance: str, digest_symbol: str, digest: str,
                 sizes):
        library = ctypes.CDLL(path)
        exported = (ctypes.c_char * (len(digest) + 1)).in_dll(library, digest_symbol).value
        if exported.decode() != digest:
            raise ModelResourceError("the compiled step library was not built from this FMU's "
                                     "model (digest mismatch)")
        self.library = library  # kept: the functions live as long as the library
        self.function = getattr(library, function)
        self.function.restype = None
        self.function.argtypes = [ctypes.c_void_p]
        self.advance_function = getattr(library, advance)
        self.advance_function.restype = ctypes.c_int
        self.advance_function.argtypes = [ctypes.c_void_p, ctypes.c_longlong]
        features = sizes[-1]  # next_features, the graph's last output
        self.buffer = np.zeros(sum(sizes) + 2 * features)
        self.address = self.buffer.ctypes.data
        bounds = np.cumsum([0, *sizes, features, features])
        views = [self.buffer[low:high] for low, high in zip(bounds[:-1], bounds[1:])]
        self.state, self.command, self.dt, self.actuator = views[:len(INPUTS)]
        self.outputs = tuple(views[len(INPUTS):-2])
        self.low, self.high = views[-2:]
        self.actuator_set = None  # the actuator settings last copied into the buffer

    def _load(self, state, command, dt: float, actuator) -> None:
        self.state[:] = state
        self.command[:] = command
        self.dt[0] = dt
        if actuator is not self.actuator_set:  # the settings change only between runs
            self.actuator[:] = actuator
            self.actuator_set = actuator

    def run(self, state, command, dt: float, actuator):
        """(next_state, state_derivative, next_features): views of the buffer, valid until the
        next call (copy what is kept)."""
        self._load(state, command, dt, actuator)
        self.function(self.address)
        return self.outputs

    def watch(self, low, high) -> None:
        """The bounds of each feature that :meth:`advance` tests."""
        self.low[:], self.high[:] = low, high

    def advance(self, state, command, dt: float, actuator, count: int):
        """As :meth:`OnnxStepGraph.advance`, in one call of the library; the state is a new
        array, the features a view valid until the next call."""
        self._load(state, command, dt, actuator)
        inside = self.advance_function(self.address, count)
        return self.state.copy(), self.outputs[2], inside == 1


def _compiled(resources: str, config: dict, model_path: str):
    """The compiled evaluator, or (None, why not)."""
    compiled = config.get("compiled_step")
    if not compiled:
        return None, "the FMU carries no compiled step (no C compiler when it was built)"
    folder = platform_folder()
    entry = compiled["libraries"].get(folder)
    if entry is None:
        return None, (f"no compiled step for this platform ({folder}; the FMU has "
                      f"{', '.join(sorted(compiled['libraries']))})")
    if entry["machine"] != platform.machine():
        return None, (f"the compiled step is for {entry['machine']}, this host is "
                      f"{platform.machine()}")
    with open(model_path, "rb") as handle:
        digest = hashlib.sha256(handle.read()).hexdigest()
    if digest != compiled["model_sha256"]:
        return None, "the compiled step was not built from this FMU's model (digest mismatch)"
    try:
        return CompiledStepGraph(os.path.join(resources, entry["path"]), compiled["function"],
                                 compiled["advance"], compiled["digest_symbol"], digest,
                                 compiled["sizes"]), None
    except (OSError, AttributeError, ValueError, ModelResourceError) as error:
        return None, f"the compiled step library cannot be loaded: {error}"


def open_step_graph(resources: str, config: dict):
    """(evaluator, note): the compiled step where it fits this host, else onnxruntime with a
    note saying why the compiled one is not used (None when it is). Raises ModelResourceError
    when neither can run (onnxruntime missing, the model missing or corrupted)."""
    model_path = os.path.join(resources, config["model"])
    if not os.path.isfile(model_path):
        raise ModelResourceError(f"the FMU's model resource resources/{config['model']} is "
                                 "missing")
    evaluator, why = _compiled(resources, config, model_path)
    if evaluator is not None:
        return evaluator, None
    try:
        return OnnxStepGraph(resources, config["model"]), why
    except ModelResourceError as error:  # say both: why not compiled, why not onnxruntime
        raise ModelResourceError(f"{error} ({why})") from None
