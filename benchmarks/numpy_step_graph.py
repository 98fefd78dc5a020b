"""The step graph evaluated with numpy, one array operation per ONNX node: one of the ways
issue 21 names to run a pythonfmu surrogate's step without onnxruntime, kept here to be measured
beside the others (bench_foundation). It is not shipped: per node it costs about what an
onnxruntime node costs (small arrays: the call, not the arithmetic), so it is no faster than
onnxruntime, while the compiled C step is an order of magnitude faster (results/foundation.md).
"""

from __future__ import annotations

import numpy as np
import onnx
from onnx import numpy_helper, shape_inference
from onnx.inliner import inline_local_functions

OPERATIONS = {"Add": "{0} + {1}", "Sub": "{0} - {1}", "Mul": "{0} * {1}", "Div": "{0} / {1}",
              "Max": "np.maximum({0}, {1})", "Min": "np.minimum({0}, {1})", "Neg": "-{0}",
              "Sqrt": "np.sqrt({0})", "Exp": "np.exp({0})", "Sin": "np.sin({0})",
              "Cos": "np.cos({0})", "Tanh": "np.tanh({0})", "Identity": "{0}",
              "MatMul": "{0} @ {1}", "Relu": "np.maximum({0}, 0.0)",
              "Sigmoid": "1.0 / (1.0 + np.exp(-{0}))"}


def _constant_list(constants, name, default):
    return constants[name].tolist() if name else default


def numpy_step(model: onnx.ModelProto):
    """A Python function of the graph's inputs (batch of one) returning its outputs (the
    model-local functions inlined: one operation per node as onnxruntime runs them)."""
    model = inline_local_functions(model)
    for value in list(model.graph.input) + list(model.graph.output):
        batch = value.type.tensor_type.shape.dim[0]
        batch.Clear()
        batch.dim_value = 1
    model = shape_inference.infer_shapes(model, strict_mode=True)
    constants = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    symbols, namespace = {}, {"np": np}

    def symbol(name):
        if name not in symbols:
            symbols[name] = f"t{len(symbols)}"
            if name in constants:
                namespace[symbols[name]] = constants[name]
        return symbols[name]

    lines = [f"def step({', '.join(symbol(i.name) for i in model.graph.input)}):"]
    for node in model.graph.node:
        inputs, out = list(node.input), symbol(node.output[0])
        if node.op_type == "Constant":
            namespace[out] = constants[node.output[0]] = numpy_helper.to_array(node.attribute[0].t)
            continue
        if node.op_type in OPERATIONS:
            expression = OPERATIONS[node.op_type].format(*(symbol(i) for i in inputs))
        elif node.op_type == "Slice":
            starts, ends = constants[inputs[1]].tolist(), constants[inputs[2]].tolist()
            axes = _constant_list(constants, inputs[3] if len(inputs) > 3 else "",
                                  list(range(len(starts))))
            steps = _constant_list(constants, inputs[4] if len(inputs) > 4 else "",
                                   [1] * len(starts))
            index = [":", ":"]
            for axis, start, end, step in zip(axes, starts, ends, steps):
                index[axis] = f"{start}:{'' if end > 2 ** 62 else end}:{step}"
            expression = f"{symbol(inputs[0])}[{', '.join(index)}]"
        elif node.op_type == "Concat":
            axis = next(a.i for a in node.attribute if a.name == "axis")
            expression = (f"np.concatenate(({', '.join(symbol(i) for i in inputs)},), "
                          f"axis={axis})")
        else:
            raise ValueError(f"operator {node.op_type} is not translated")
        lines.append(f"    {out} = {expression}")
    lines.append(f"    return {', '.join(symbol(o.name) for o in model.graph.output)}")
    exec("\n".join(lines), namespace)  # noqa: S102 - code generated from the graph above
    return namespace["step"]
