"""ONNX export of a dynamic surrogate: one graph per integration step, float64, dynamic batch.

Graph inputs (N rows, any N):
  ``state``     (N, 8)  u, v, r, x, y, psi, rudder_angle, shaft_speed   [SI, rpm]
  ``command``   (N, 3)  rudder_command, shaft_speed_command, water_depth [rad, rpm, m]
  ``dt``        (N, 1)  step length [s]
  ``actuator``  (N, 5)  rudder_limit, rudder_rate_limit, rudder_time_constant,
                        shaft_speed_limit, shaft_time_constant
Graph outputs:
  ``next_state``        (N, 8)  the state after one classical RK4 step of dt with held commands
  ``state_derivative``  (N, 8)  the state rate at the input state (its first three columns are
                                the network's accelerations: what ``predict`` returns)

Inside: feature assembly, input scaling, the identifier's network, output scaling, kinematics and
actuator dynamics, exactly as :class:`surrogates.dynamics.DynamicSurrogate`. Metadata
(metadata_props, JSON values) describe names, units, envelope, recipe and metrics.
"""

from __future__ import annotations

import json
import math

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from .datasets import COMMAND_NAMES, COMMAND_UNITS, STATE_NAMES, STATE_UNITS
from .dynamics import (FEATURE_NAMES, FEATURE_UNITS, GRAVITY, MINIMUM_SPEED,
                       NETWORK_INPUT_NAMES, NETWORK_OUTPUT_NAMES, TARGET_NAMES, TARGET_UNITS)

OPSET = 20
ACTUATOR_NAMES = ("rudder_limit", "rudder_rate_limit", "rudder_time_constant",
                  "shaft_speed_limit", "shaft_time_constant")
ACTUATOR_UNITS = ("rad", "rad/s", "s", "rpm", "s")
# A rate bound no shaft reaches: the shaft lag has no rate limit.
UNBOUNDED = 1e300


class Graph:
    """A small builder for float64 ONNX graphs: constants, nodes, unique names."""

    def __init__(self):
        self.nodes, self.initializers, self._count = [], [], 0

    def _name(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def const(self, value, dtype=np.float64) -> str:
        name = self._name("c")
        self.initializers.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, op_type: str, *inputs, **attributes) -> str:
        output = self._name(op_type.lower())
        names = [self.const(i) if isinstance(i, np.ndarray) else i for i in inputs]
        self.nodes.append(helper.make_node(op_type, names, [output], **attributes))
        return output

    def matmul(self, x: str, matrix) -> str:
        return self.op("MatMul", x, np.asarray(matrix, dtype=np.float64))

    def add(self, x: str, y) -> str:
        return self.op("Add", x, np.asarray(y, dtype=np.float64) if not isinstance(y, str) else y)

    def columns(self, x: str, start: int, stop: int) -> str:
        return self.op("Slice", x, self.const([start], np.int64), self.const([stop], np.int64),
                       self.const([1], np.int64))


def _selection(picks: dict[int, int], sign: float = 1.0) -> np.ndarray:
    """(5, 2) matrix moving actuator column i to output column j for {i: j}."""
    matrix = np.zeros((len(ACTUATOR_NAMES), 2))
    for source, target in picks.items():
        matrix[source, target] = sign
    return matrix


def _state_rate(graph: Graph, surrogate, state: str, command: str, actuator: str) -> str:
    """Nodes computing the (N, 8) state rate; mirrors DynamicSurrogate.derivatives."""
    actuators = graph.columns(state, 6, 8)
    depth = graph.columns(command, 2, 3)
    draft = np.full((1, 1), surrogate.draft)
    z = graph.op("Div", draft, graph.op("Sub", depth, draft))
    u, v = graph.columns(state, 0, 1), graph.columns(state, 1, 2)
    yaw_rate = graph.columns(state, 2, 3)
    speed = graph.op("Max", graph.op("Sqrt", graph.add(graph.op("Mul", u, u), graph.op("Mul", v, v))),
                     np.full((1, 1), MINIMUM_SPEED))
    length = surrogate.length
    prime = graph.op(
        "Concat", graph.op("Div", v, speed),
        graph.op("Div", graph.op("Mul", yaw_rate, np.full((1, 1), length)), speed),
        graph.columns(state, 6, 7),
        graph.op("Div", graph.op("Mul", graph.columns(state, 7, 8),
                                 np.full((1, 1), length / 60.0)), speed),
        z, graph.op("Mul", speed, np.full((1, 1), 1.0 / math.sqrt(GRAVITY * length))), axis=1)
    scaled = graph.op("Div", graph.op("Sub", prime, surrogate.input_scaler_.offset_),
                      surrogate.input_scaler_.scale_)
    network = surrogate.identifier.onnx_forward(graph, scaled)
    dynamic = graph.op("Div", graph.op("Mul", speed, speed), np.full((1, 1), length))
    factor = graph.op("Mul", dynamic, np.array([[1.0, 1.0, 1.0 / length]]))
    acceleration = graph.op("Mul", graph.add(graph.op("Mul", network,
                                                      surrogate.output_scaler_.scale_),
                                             surrogate.output_scaler_.offset_), factor)
    psi = graph.columns(state, 5, 6)
    cos_psi, sin_psi = graph.op("Cos", psi), graph.op("Sin", psi)
    north = graph.op("Sub", graph.op("Mul", u, cos_psi), graph.op("Mul", v, sin_psi))
    east = graph.op("Add", graph.op("Mul", u, sin_psi), graph.op("Mul", v, cos_psi))
    # Actuators, both columns at once: [rudder, shaft]; bounds picked from the actuator input
    # by selection matrices (exact in float64).
    upper = graph.matmul(actuator, _selection({0: 0, 3: 1}))
    lower = graph.matmul(actuator, _selection({0: 0}, -1.0))
    target = graph.op("Min", graph.op("Max", graph.columns(command, 0, 2), lower), upper)
    time_constant = graph.matmul(actuator, _selection({2: 0, 4: 1}))
    rate = graph.op("Div", graph.op("Sub", target, actuators), time_constant)
    rate_limit = graph.add(graph.matmul(actuator, _selection({1: 0})), np.array([0.0, UNBOUNDED]))
    actuator_rate = graph.op("Min", graph.op("Max", rate, graph.op("Neg", rate_limit)), rate_limit)
    return graph.op("Concat", acceleration, north, east, yaw_rate, actuator_rate, axis=1)


def step_graph(surrogate) -> onnx.GraphProto:
    """The RK4 step graph of a fitted :class:`DynamicSurrogate`."""
    graph = Graph()
    k1 = _state_rate(graph, surrogate, "state", "command", "actuator")
    half = graph.op("Mul", "dt", np.full((1, 1), 0.5))
    k2 = _state_rate(graph, surrogate, graph.add("state", graph.op("Mul", half, k1)), "command",
                     "actuator")
    k3 = _state_rate(graph, surrogate, graph.add("state", graph.op("Mul", half, k2)), "command",
                     "actuator")
    k4 = _state_rate(graph, surrogate, graph.add("state", graph.op("Mul", "dt", k3)), "command",
                     "actuator")
    weighted = graph.add(graph.add(k1, graph.op("Mul", k2, np.full((1, 1), 2.0))),
                         graph.add(graph.op("Mul", k3, np.full((1, 1), 2.0)), k4))
    sixth = graph.op("Div", "dt", np.full((1, 1), 6.0))
    graph.nodes.append(helper.make_node("Add", ["state", graph.op("Mul", sixth, weighted)],
                                        ["next_state"]))
    graph.nodes.append(helper.make_node("Identity", [k1], ["state_derivative"]))

    def tensor(name, width):
        return helper.make_tensor_value_info(name, TensorProto.DOUBLE, ["batch", width])

    return helper.make_graph(
        graph.nodes, "vesselfmu_surrogate_step",
        [tensor("state", 8), tensor("command", 3), tensor("dt", 1), tensor("actuator", 5)],
        [tensor("next_state", 8), tensor("state_derivative", 8)], graph.initializers)


def export_model(surrogate, *, identifier_name: str, recipe: dict, dataset_sha256: str,
                 sample_time: float, metrics: dict, plant: str) -> bytes:
    """Serialized ONNX model (checked with full_check) with vesselfmu metadata."""
    model = helper.make_model(step_graph(surrogate), producer_name="vesselfmu",
                              opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 9
    metadata = {
        "vesselfmu.inputs": {"state": STATE_NAMES, "command": COMMAND_NAMES, "dt": ["dt"],
                             "actuator": ACTUATOR_NAMES},
        "vesselfmu.outputs": {"next_state": STATE_NAMES,
                              "state_derivative": [f"{n}_dot" for n in STATE_NAMES]},
        "vesselfmu.units": {**dict(zip(STATE_NAMES, STATE_UNITS)),
                            **dict(zip(COMMAND_NAMES, COMMAND_UNITS)), "dt": "s",
                            **dict(zip(ACTUATOR_NAMES, ACTUATOR_UNITS)),
                            **dict(zip(FEATURE_NAMES, FEATURE_UNITS)),
                            **dict(zip(TARGET_NAMES, TARGET_UNITS))},
        "vesselfmu.sample_time": sample_time,
        "vesselfmu.envelope": surrogate.envelope_,
        "vesselfmu.identifier": {"name": identifier_name,
                                 "hyper_parameters": surrogate.identifier.get_params(),
                                 "features": FEATURE_NAMES, "targets": TARGET_NAMES,
                                 "network_inputs": NETWORK_INPUT_NAMES,
                                 "network_outputs": NETWORK_OUTPUT_NAMES,
                                 "scaling": surrogate.scaling,
                                 "summary": surrogate.identifier.summary_},
        "vesselfmu.recipe": recipe,
        "vesselfmu.dataset_sha256": dataset_sha256,
        "vesselfmu.metrics": metrics,
        "vesselfmu.plant": plant,
        "vesselfmu.actuators": surrogate.actuators.as_dict(),
        "vesselfmu.draft": surrogate.draft,
        "vesselfmu.length": surrogate.length,
    }
    helper.set_model_props(model, {k: json.dumps(v, default=jsonable) for k, v in
                                   metadata.items()})
    onnx.checker.check_model(model, full_check=True)
    return model.SerializeToString()


def jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def metadata(model_bytes: bytes) -> dict:
    """The vesselfmu metadata of a serialized model, JSON-decoded."""
    model = onnx.load_from_string(model_bytes)
    return {p.key: json.loads(p.value) for p in model.metadata_props}
