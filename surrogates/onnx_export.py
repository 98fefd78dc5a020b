"""ONNX export of a dynamic surrogate: one graph per integration step, float64, dynamic batch.

Graph inputs (N rows, any N; column names in the metadata ``vesselfmu.inputs``; an ensemble of
M members (metadata ``vesselfmu.members``) has M blocks of S state and F feature columns):
  ``state``     (N, S)  the imitated plant's states                     [SI, rpm]
  ``command``   (N, C)  the plant's inputs (commands, depth or current)
  ``dt``        (N, 1)  step length [s]
  ``actuator``  (N, A)  the actuator settings (limits, rates, time constants)
Graph outputs:
  ``next_state``        (N, S)  the state after one classical RK4 step of dt with held inputs
  ``state_derivative``  (N, S)  the state rate at the input state (its first columns are the
                                learned accelerations: what ``predict`` returns, plus for the USV
                                the current's known term)
  ``next_features``     (N, F)  the network's features at next_state (for envelope checks; with
                                dt = 0 those of the input state)

Inside: the vehicle's formulas (:mod:`surrogates.vehicles`, written once for numpy and for this
graph), input scaling, the identifier's network, output scaling, kinematics and actuator
dynamics, exactly as :class:`surrogates.dynamics.DynamicSurrogate`. A model's state rate is a
model-local function (domain ``vesselfmu``) that the four RK4 stages call. Metadata (metadata_props,
JSON values) describe names, units, envelope, recipe and metrics
(:mod:`surrogates.model_metadata`).
"""

from __future__ import annotations

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from .model_metadata import SurrogateMetadata

OPSET = 20
# The domain of the model-local functions (a model's state rate, called by each RK4 stage).
FUNCTION_DOMAIN = "vesselfmu"
RATE_INPUTS = ("x", "command", "actuator")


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

    def call(self, function: str, *inputs: str) -> str:
        """A call of the model-local function ``function`` (domain FUNCTION_DOMAIN)."""
        output = self._name(function)
        self.nodes.append(helper.make_node(function, list(inputs), [output],
                                           domain=FUNCTION_DOMAIN))
        return output

    def matmul(self, x: str, matrix) -> str:
        return self.op("MatMul", x, np.asarray(matrix, dtype=np.float64))

    def add(self, x: str, y) -> str:
        return self.op("Add", x, np.asarray(y, dtype=np.float64) if not isinstance(y, str) else y)

    def columns(self, x: str, start: int, stop: int) -> str:
        return self.op("Slice", x, self.const([start], np.int64), self.const([stop], np.int64),
                       self.const([1], np.int64))


class Symbol:
    """A tensor of a :class:`Graph` with numpy-like arithmetic (numbers broadcast as (1, 1))."""

    def __init__(self, graph: Graph, name: str):
        self.graph, self.name = graph, name

    def _operand(self, other) -> str:
        if isinstance(other, Symbol):
            return other.name
        value = np.asarray(other, dtype=np.float64)
        return self.graph.const(value.reshape(1, 1) if value.ndim == 0 else value)

    def _binary(self, op_type: str, a, b) -> "Symbol":
        return Symbol(self.graph, self.graph.op(op_type, self._operand(a), self._operand(b)))

    def __add__(self, other):
        return self._binary("Add", self, other)

    def __radd__(self, other):
        return self._binary("Add", other, self)

    def __sub__(self, other):
        return self._binary("Sub", self, other)

    def __rsub__(self, other):
        return self._binary("Sub", other, self)

    def __mul__(self, other):
        return self._binary("Mul", self, other)

    def __rmul__(self, other):
        return self._binary("Mul", other, self)

    def __truediv__(self, other):
        return self._binary("Div", self, other)

    def __rtruediv__(self, other):
        return self._binary("Div", other, self)

    def __neg__(self):
        return Symbol(self.graph, self.graph.op("Neg", self.name))


class SymbolOps:
    """The array backend of :mod:`surrogates.vehicles` on ONNX graph tensors."""

    def __init__(self, graph: Graph):
        self.graph = graph

    def _unary(self, op_type, x):
        return Symbol(self.graph, self.graph.op(op_type, x.name))

    def sin(self, x):
        return self._unary("Sin", x)

    def cos(self, x):
        return self._unary("Cos", x)

    def sqrt(self, x):
        return self._unary("Sqrt", x)

    def maximum(self, x, y):
        return x._binary("Max", x, y) if isinstance(x, Symbol) else y._binary("Max", x, y)

    def minimum(self, x, y):
        return x._binary("Min", x, y) if isinstance(x, Symbol) else y._binary("Min", x, y)

    def columns(self, x, start: int, stop: int):
        return Symbol(self.graph, self.graph.columns(x.name, start, stop))

    def concat(self, *parts):
        return Symbol(self.graph, self.graph.op("Concat", *(p.name for p in parts), axis=1))

    def matmul(self, x, matrix):
        return Symbol(self.graph, self.graph.matmul(x.name, matrix))

    @staticmethod
    def const(values):
        return values  # Symbol arithmetic takes numpy constants


def _accelerations(graph: Graph, ops: SymbolOps, surrogate):
    """The learned map features -> accelerations as graph nodes (the surrogate's own formula)."""
    return surrogate.learned_map(ops, lambda scaled: Symbol(
        graph, surrogate.identifier.onnx_forward(graph, scaled.name)))


def _rate_function(member, name: str) -> onnx.FunctionProto:
    """The state rate of one model as a model-local ONNX function ``name`` (inputs x, command,
    actuator; output rate), its constants as Constant nodes: written once and called by each
    RK4 stage, so that the file and a compiled translation hold it once, not four times."""
    body = Graph()
    ops = SymbolOps(body)
    x, command, actuator = (Symbol(body, n) for n in RATE_INPUTS)
    rate = member.vehicle.state_rate(ops, x, command, actuator, _accelerations(body, ops, member))
    body.nodes.append(helper.make_node("Identity", [rate.name], ["rate"]))
    constants = [helper.make_node("Constant", [], [tensor.name], value=tensor)
                 for tensor in body.initializers]
    return helper.make_function(FUNCTION_DOMAIN, name, list(RATE_INPUTS), ["rate"],
                                constants + body.nodes, [helper.make_opsetid("", OPSET)])


def _member_step(graph: Graph, ops: SymbolOps, member, state, command, dt, actuator,
                 functions: list):
    """One model's RK4 step of ``state`` as graph nodes: (next state, state rate, features of
    the next state); its state rate is appended to ``functions``."""
    vehicle = member.vehicle
    name = f"state_rate_{len(functions)}"
    functions.append(_rate_function(member, name))

    def rate(x):
        return Symbol(graph, graph.call(name, x.name, command.name, actuator.name))

    state = vehicle.direct_actuators(ops, state, command, actuator)
    k1 = rate(state)
    half = dt * 0.5
    k2 = rate(state + half * k1)
    k3 = rate(state + half * k2)
    k4 = rate(state + dt * k3)
    step = state + dt / 6.0 * (k1 + k2 * 2.0 + k3 * 2.0 + k4)
    return step, k1, vehicle.features(ops, step, vehicle.environment(ops, command))


def step_graph(surrogate) -> tuple[onnx.GraphProto, list[onnx.FunctionProto]]:
    """The RK4 step graph of a fitted :class:`DynamicSurrogate`, or of an ensemble's members
    side by side (member i's states in columns i S ... (i + 1) S - 1 of ``state``,
    ``next_state`` and ``state_derivative``, its features in columns i F ... of
    ``next_features``); and the model-local functions it calls (each member's state rate)."""
    graph = Graph()
    ops = SymbolOps(graph)
    vehicle = surrogate.vehicle
    states, commands = len(vehicle.state_names), len(vehicle.command_names)
    features = len(vehicle.feature_names)
    members = surrogate.members
    state, command = Symbol(graph, "state"), Symbol(graph, "command")
    dt, actuator = Symbol(graph, "dt"), Symbol(graph, "actuator")
    functions: list[onnx.FunctionProto] = []
    if len(members) == 1:
        outputs = _member_step(graph, ops, members[0], state, command, dt, actuator, functions)
    else:
        parts = [_member_step(graph, ops, member,
                              ops.columns(state, i * states, (i + 1) * states), command, dt,
                              actuator, functions) for i, member in enumerate(members)]
        outputs = [ops.concat(*column) for column in zip(*parts)]
    for source, name in zip(outputs, ("next_state", "state_derivative", "next_features")):
        graph.nodes.append(helper.make_node("Identity", [source.name], [name]))

    def tensor(name, width):
        return helper.make_tensor_value_info(name, TensorProto.DOUBLE, ["batch", width])

    count = len(members)
    return helper.make_graph(
        graph.nodes, "vesselfmu_surrogate_step",
        [tensor("state", count * states), tensor("command", commands), tensor("dt", 1),
         tensor("actuator", len(vehicle.actuator_names))],
        [tensor("next_state", count * states), tensor("state_derivative", count * states),
         tensor("next_features", count * features)], graph.initializers), functions


def export_model(surrogate, *, identifier_name: str, recipe: dict, dataset_sha256: str,
                 sample_time: float, metrics: dict, plant: str,
                 vessel: dict | None = None) -> bytes:
    """Serialized ONNX model (checked with full_check) with vesselfmu metadata
    (:class:`surrogates.model_metadata.SurrogateMetadata`)."""
    graph, functions = step_graph(surrogate)
    model = helper.make_model(graph, producer_name="vesselfmu", functions=functions,
                              opset_imports=[helper.make_opsetid("", OPSET),
                                             helper.make_opsetid(FUNCTION_DOMAIN, 1)])
    model.ir_version = 9
    vehicle = surrogate.vehicle
    SurrogateMetadata(
        inputs={"state": vehicle.state_names, "command": vehicle.command_names, "dt": ["dt"],
                "actuator": vehicle.actuator_names},
        outputs={"next_state": vehicle.state_names,
                 "state_derivative": [f"{n}_dot" for n in vehicle.state_names],
                 "next_features": vehicle.feature_names},
        units={**dict(zip(vehicle.state_names, vehicle.state_units)),
               **dict(zip(vehicle.command_names, vehicle.command_units)), "dt": "s",
               **dict(zip(vehicle.feature_names, vehicle.feature_units)),
               **dict(zip(vehicle.target_names, vehicle.target_units))},
        sample_time=sample_time, envelope=surrogate.envelope_,
        identifier={"name": identifier_name,
                    "hyper_parameters": surrogate.identifier.get_params(),
                    "features": vehicle.feature_names, "targets": vehicle.target_names,
                    "network_inputs": vehicle.network_input_names,
                    "network_outputs": vehicle.network_output_names,
                    "scaling": surrogate.scaling, "summary": surrogate.summary},
        recipe=recipe, dataset_sha256=dataset_sha256, metrics=metrics, plant=plant,
        vehicle=vehicle.as_dict(), actuators=surrogate.actuators, draft=vehicle.draft,
        length=vehicle.length,
        members=len(surrogate.members) if len(surrogate.members) > 1 else None,
        vessel=vessel).attach(model)
    onnx.checker.check_model(model, full_check=True)
    return model.SerializeToString()
