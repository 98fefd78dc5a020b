"""Force surrogates for captive (PMM) data: seed 001's set 1, kinematics -> X, Y, N.

Inputs (u, v, r, u_dot, v_dot, r_dot, rudder_angle, shaft_speed, water_depth); outputs the
hull, rudder and propeller forces X, Y [N] and moment N [N m]. As for the dynamic surrogates the
identifier works in the prime system: inputs v/U, r L/U, u_dot L/U^2, v_dot L/U^2,
r_dot L^2/U^2, rudder angle, n L/U, z = T/(h - T) and the Froude number; outputs X/(U^2 L^2),
Y/(U^2 L^2), N/(U^2 L^3). Exported to ONNX as one float64 graph ``kinematics`` (N, 9) ->
``forces`` (N, 3) with scaling inside and metadata like the dynamic surrogates'.
"""

from __future__ import annotations

import math

import numpy as np
import onnx
from onnx import TensorProto, helper

from vesselfmu.plants import ConfigurationError

from .dynamics import Scaler
from .vehicles import GRAVITY, MINIMUM_SPEED
from .onnx_export import OPSET, Graph

INPUT_NAMES = ("u", "v", "r", "u_dot", "v_dot", "r_dot", "rudder_angle", "shaft_speed",
               "water_depth")
INPUT_UNITS = ("m/s", "m/s", "rad/s", "m/s2", "m/s2", "rad/s2", "rad", "rpm", "m")
OUTPUT_NAMES = ("X", "Y", "N")
OUTPUT_UNITS = ("N", "N", "N.m")


class ForceSurrogate:
    """An identifier mapping captive kinematics to forces, with prime-system scaling."""

    def __init__(self, identifier, length: float, draft: float):
        for name, value in (("length", length), ("draft", draft)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigurationError(f"{name} must be a finite number > 0 m, got {value!r}")
        self.identifier, self.length, self.draft = identifier, float(length), float(draft)

    def _speed(self, x):
        return np.maximum(np.hypot(x[:, 0], x[:, 1]), MINIMUM_SPEED)

    def network_inputs(self, x: np.ndarray) -> np.ndarray:
        L, U = self.length, self._speed(x)
        return np.column_stack([x[:, 1] / U, x[:, 2] * L / U, x[:, 3] * L / U ** 2,
                                x[:, 4] * L / U ** 2, x[:, 5] * L * L / U ** 2, x[:, 6],
                                x[:, 7] / 60.0 * L / U, self.draft / (x[:, 8] - self.draft),
                                U / math.sqrt(GRAVITY * L)])

    def force_scale(self, x: np.ndarray) -> np.ndarray:
        dynamic = self._speed(x) ** 2 * self.length ** 2
        return np.column_stack([dynamic, dynamic, dynamic * self.length])

    def fit(self, x, y, validation=None, progress=None) -> "ForceSurrogate":
        x, y = np.asarray(x, float), np.asarray(y, float)
        if x.ndim != 2 or x.shape[1] != len(INPUT_NAMES) or y.shape != (len(x), 3):
            raise ConfigurationError(f"captive data must be (N, 9) inputs and (N, 3) forces, got "
                                     f"{x.shape} and {y.shape}")
        if not np.all(x[:, 8] > self.draft):
            raise ConfigurationError(f"water depth must exceed the draft ({self.draft} m)")
        self.envelope_ = {n: [float(lo), float(hi)] for n, lo, hi in
                          zip(INPUT_NAMES, x.min(axis=0), x.max(axis=0))}
        inputs, outputs = self.network_inputs(x), y / self.force_scale(x)
        self.input_scaler_ = Scaler(getattr(self.identifier, "preferred_scaling",
                                            "standard")).fit(inputs)
        self.output_scaler_ = Scaler("standard").fit(outputs)
        held_out = None
        if validation is not None:
            xv, yv = np.asarray(validation[0], float), np.asarray(validation[1], float)
            held_out = (self.input_scaler_.transform(self.network_inputs(xv)),
                        self.output_scaler_.transform(yv / self.force_scale(xv)))
        self.identifier.fit(self.input_scaler_.transform(inputs),
                            self.output_scaler_.transform(outputs), validation=held_out,
                            progress=progress)
        return self

    def predict(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, float))
        scaled = self.input_scaler_.transform(self.network_inputs(x))
        return self.output_scaler_.inverse(self.identifier.predict(scaled)) * self.force_scale(x)

    def to_onnx(self, metadata) -> bytes:
        """The force graph with ``metadata`` (a captive
        :class:`surrogates.model_metadata.SurrogateMetadata`) as metadata_props, checked."""
        graph, L = Graph(), self.length
        x = "kinematics"

        def column(i):
            return graph.columns(x, i, i + 1)

        u, v = column(0), column(1)
        speed = graph.op("Max", graph.op("Sqrt", graph.add(graph.op("Mul", u, u),
                                                           graph.op("Mul", v, v))),
                         np.full((1, 1), MINIMUM_SPEED))
        squared = graph.op("Mul", speed, speed)
        draft = np.full((1, 1), self.draft)
        prime = graph.op(
            "Concat", graph.op("Div", v, speed),
            graph.op("Div", graph.op("Mul", column(2), np.full((1, 1), L)), speed),
            graph.op("Div", graph.op("Mul", column(3), np.full((1, 1), L)), squared),
            graph.op("Div", graph.op("Mul", column(4), np.full((1, 1), L)), squared),
            graph.op("Div", graph.op("Mul", column(5), np.full((1, 1), L * L)), squared),
            column(6),
            graph.op("Div", graph.op("Mul", column(7), np.full((1, 1), L / 60.0)), speed),
            graph.op("Div", draft, graph.op("Sub", column(8), draft)),
            graph.op("Mul", speed, np.full((1, 1), 1.0 / math.sqrt(GRAVITY * L))), axis=1)
        scaled = graph.op("Div", graph.op("Sub", prime, self.input_scaler_.offset_),
                          self.input_scaler_.scale_)
        network = self.identifier.onnx_forward(graph, scaled)
        unscaled = graph.add(graph.op("Mul", network, self.output_scaler_.scale_),
                             self.output_scaler_.offset_)
        factor = graph.op("Mul", graph.op("Mul", squared, np.full((1, 1), L * L)),
                          np.array([[1.0, 1.0, L]]))
        graph.nodes.append(helper.make_node("Mul", [unscaled, factor], ["forces"]))
        model = helper.make_model(
            helper.make_graph(graph.nodes, "vesselfmu_captive_forces",
                              [helper.make_tensor_value_info(x, TensorProto.DOUBLE,
                                                             ["batch", len(INPUT_NAMES)])],
                              [helper.make_tensor_value_info("forces", TensorProto.DOUBLE,
                                                             ["batch", 3])],
                              graph.initializers),
            producer_name="vesselfmu", opset_imports=[helper.make_opsetid("", OPSET)])
        model.ir_version = 9
        metadata.attach(model)
        onnx.checker.check_model(model, full_check=True)
        return model.SerializeToString()
