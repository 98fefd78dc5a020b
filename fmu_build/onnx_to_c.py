"""Translate a vesselfmu step graph (ONNX, float64) into dependency-free C.

The graph is specialised to a batch of one (every shape static, from ONNX shape inference) and
each node becomes a loop nest over its output (a Tanh: one call over the layer); each distinct
initializer becomes one ``static const`` array. A model-local function (a model's state rate,
which the four RK4 stages call) becomes one C function out of line, called by each stage: about
a quarter of the code to compile, for the same arithmetic (the same bits as the graph with the
function inlined).
Supported: the operators our exporters emit (element-wise Add, Sub, Mul, Div, Max, Min with
numpy broadcasting; Neg, Sqrt, Exp, Sin, Cos, Sigmoid, Tanh, Relu, Identity; MatMul of 2-D
tensors; Slice, Concat, Unsqueeze and ReduceSum with constant parameters; Constant; calls of
model-local functions made of these). Anything else is
refused with the operator's name, so a graph never compiles into something different.

The generated function has one pointer argument per graph input and output, in graph order:
``void NAME(const double *input_0, ..., double *output_0, ...)``.

Precision "float64" (the default) computes every node in double: the ONNX graph's numbers to
rounding. "float32" computes the products by constant matrices (a network's layers, a
regression's coefficients) and tanh in single precision and the rest in double: the weights
take half the memory and a vector holds twice the lanes, for a rounding of about 1e-7 relative
in the learned accelerations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import onnx
from onnx import numpy_helper, shape_inference

from vesselfmu.plants import ConfigurationError

from .toolchains import parse_precision

UNARY = {"Neg": "-({x})", "Sqrt": "sqrt({x})", "Exp": "exp({x})", "Sin": "sin({x})",
         "Cos": "cos({x})", "Sigmoid": "1.0 / (1.0 + exp(-({x})))", "Relu": "fmax({x}, 0.0)",
         "Identity": "{x}"}
BINARY = {"Add": "{a} + {b}", "Sub": "{a} - {b}", "Mul": "{a} * {b}", "Div": "{a} / {b}",
          "Max": "fmax({a}, {b})", "Min": "fmin({a}, {b})"}


# The step compiled three times where GCC can dispatch at load time (ifunc: Linux, x86-64): for
# AVX-512, for AVX2 and for any x86-64; without fused multiply-add (ISO C, no contraction) all
# give the same bits. The helpers it calls are inlined into it, so that each clone has them for
# its instruction set; the model-local functions are cloned alike and kept out of line. One
# source serves every clone, so a product by a weight matrix is written twice, on 64-byte
# vectors (WIDE: AVX-512's registers) and on 32-byte ones, and the clone takes the one of its
# instruction set (``__builtin_cpu_supports`` is true in the AVX-512 clone alone, which the
# loader picks wherever the processor has AVX-512): a 64-byte vector compiled for AVX2 is split
# into pieces many times slower, a 32-byte one leaves half of AVX-512's width unused.
CLONES = """#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) \\
    && defined(__linux__)
#define CLONED __attribute__((target_clones("avx512f", "avx2", "default")))
#define WIDE 1
#define WIDE_HERE() __builtin_cpu_supports("avx512f")
#else
#define CLONED
#define WIDE 0
#endif
#if defined(__GNUC__)
#define INLINED inline __attribute__((always_inline))
#define OUTLINED __attribute__((noinline))
#define ALIGNED __attribute__((aligned(64)))
#define VECTORS 1
typedef double vesselfmu_doubles __attribute__((vector_size(32)));
typedef float vesselfmu_floats __attribute__((vector_size(32)));
typedef double vesselfmu_wide_doubles __attribute__((vector_size(64)));
typedef float vesselfmu_wide_floats __attribute__((vector_size(64)));
#else
#define INLINED inline
#define OUTLINED
#define ALIGNED
#define VECTORS 0
#endif"""


# Columns of a matrix product by a variable matrix summed side by side (16: four AVX2 registers
# of sums; wider blocks spill registers, narrower ones leave the adder waiting on its own
# latency).
BLOCK = 16
# A product by a constant matrix (the network's weights) is written on 32-byte vectors (GCC's
# vector extension: 4 doubles or 8 floats; plain loops over the same lanes elsewhere, the same
# sums), and on 64-byte ones for AVX-512 (CLONES): its columns padded with zeros to whole wide
# vectors, VECTOR_BLOCK vectors of sums held in registers across the k loop (eight of sixteen
# AVX2 registers, eight of AVX-512's 32: enough sums in flight to hide the adder's latency, and
# none spilled, as GCC's own vectorisation of wider blocks does; four wide ones wait on it).
VECTOR_BYTES, WIDE_VECTOR_BYTES = 32, 64
VECTOR_BLOCK = 8
# Node outputs of this many values or more (a network's layers) are placed in one arena by
# their lifetimes, so that the step's stack frame holds the layers alive at once rather than
# every layer of the four RK4 stages (hosts may step FMUs on threads with small stacks, and the
# frame shares the L1 cache with the weights). Smaller ones stay local arrays, which the
# compiler keeps in registers.
ARENA_TENSOR = 16


@dataclass(frozen=True)
class _TanhArithmetic:
    """How :func:`_tanh_source` computes in one C type: the function's name, the type, its
    unsigned integer of the same width, the suffix and cast of its literals, fabs and copysign,
    the Taylor degree of expm1(r), 1.5 times 2 to the mantissa's width (adding it rounds to an
    integer), the exponent's bias and shift, |x| beyond which tanh is +-1 in the type, log2(e),
    and ln 2 in two parts (the high part with few enough bits that its product with the count
    is exact)."""

    name: str
    real: str
    bits: str
    suffix: str
    cast: str
    fabs: str
    copysign: str
    degree: int
    shift: str
    bias: int
    exponent_shift: int
    saturation: str
    log2_e: str
    ln2_high: str
    ln2_low: str


# double: expm1 to degree 13 (truncation below 2e-17 relative); float (the input rounded to
# float, the result returned as double): degree 8 (below 1e-9), ln 2's high part of 15 bits.
_TANH_DOUBLE = _TanhArithmetic(
    "vesselfmu_tanh", "double", "uint64_t", "", "", "fabs", "copysign", 13,
    "6755399441055744.0", 1023, 52, "19.5", "1.4426950408889634", "0.6931471803691238",
    "1.9082149292705877e-10")
_TANH_SINGLE = _TanhArithmetic(
    "vesselfmu_tanh_single", "float", "uint32_t", "f", "(float)", "fabsf", "copysignf", 8,
    "12582912.0f", 127, 23, "9.5f", "1.44269504f", "0.693145751953125f",
    "1.42860677e-06f")


def _tanh_source(a: _TanhArithmetic) -> str:
    """C of tanh over an array of doubles, in ``a``'s arithmetic only and one operation at a
    time across a block of values, so that a layer's tanh vectorises with many independent lanes
    in flight (libm's tanh is a call each; a polynomial per value in turn waits on its own
    latency). tanh|x| = q / (q + 2) with q = expm1(2|x|) = 2^n expm1(r) + (2^n - 1),
    2|x| = n ln 2 + r, |r| <= ln 2 / 2 (Cody and Waite's two-part ln 2, so that r is exact),
    expm1(r) by its Taylor series, 2^n from the exponent's bits; the sign copied back. A NaN
    stays NaN. In place is allowed (x == y). Tested against numpy's tanh."""
    r, f = a.real, a.suffix
    taylor = ", ".join(repr(1.0 / math.factorial(order)) + f
                       for order in range(a.degree, 0, -1))
    return "\n".join([
        f"static INLINED void {a.name}(const double *x, double *y, long n) {{",
        f"  static const {r} taylor[{a.degree}] = {{{taylor}}};",
        f"  const {r} shift = {a.shift};  /* 1.5 * 2^{a.exponent_shift}: rounds to an integer */",
        "  for (long start = 0; start < n; start += 64) {",
        "    const long m = n - start < 64 ? n - start : 64;",
        f"    {r} value[64], reduced[64], rounded[64], series[64];",
        "    for (long j = 0; j < m; ++j) {",
        f"      value[j] = {a.cast}x[start + j];",
        f"      const {r} size = {a.fabs}(value[j]);",
        f"      const {r} twice = 2.0{f} * (size > {a.saturation} ? {a.saturation} : size);"
        "  /* a NaN stays */",
        f"      rounded[j] = twice * {a.log2_e} + shift;",
        f"      const {r} count = rounded[j] - shift;",
        f"      reduced[j] = (twice - count * {a.ln2_high}) - count * {a.ln2_low};",
        "      series[j] = taylor[0];",
        "    }",
        f"    for (int order = 1; order < {a.degree}; ++order) {{",
        f"      const {r} coefficient = taylor[order];",
        "      for (long j = 0; j < m; ++j) series[j] = coefficient + reduced[j] * series[j];",
        "    }",
        "    for (long j = 0; j < m; ++j) {",
        f"      {a.bits} bits;",
        "      memcpy(&bits, &rounded[j], sizeof bits);",
        f"      bits = (bits + {a.bias}u) << {a.exponent_shift};",
        f"      {r} power;",
        "      memcpy(&power, &bits, sizeof power);",
        f"      const {r} q = power * (reduced[j] * series[j]) + (power - 1.0{f});",
        f"      y[start + j] = {'(double)' if a.cast else ''}"
        f"{a.copysign}(q / (q + 2.0{f}), value[j]);",
        "    }",
        "  }",
        "}"])


TANH = "\n".join(["#include <math.h>", "#include <stdint.h>", "#include <string.h>",
                  _tanh_source(_TANH_DOUBLE)])
SINGLE_TANH = _tanh_source(_TANH_SINGLE)


def _literal(value: float) -> str:
    if not math.isfinite(value):
        raise ConfigurationError(f"the graph holds a non-finite constant ({value})")
    return repr(float(value))


def _strides(shape) -> list[int]:
    strides, size = [], 1
    for extent in reversed(shape):
        strides.append(size)
        size *= extent
    return strides[::-1]


class _Translator:
    """One graph (the step graph, or a model-local function's body) into one C function.
    ``parent``: the translator of the graph that calls this function; the constants, the static
    arrays and the functions' sources are shared with it (one array per distinct constant in
    the whole file)."""

    def __init__(self, model: onnx.ModelProto, precision: str = "float64", parent=None):
        self.single = parse_precision(precision) == "float32"
        self.precision = precision
        model = onnx.ModelProto.FromString(model.SerializeToString())
        for value in list(model.graph.input) + list(model.graph.output):
            dims = value.type.tensor_type.shape.dim
            if dims and not dims[0].HasField("dim_value"):
                dims[0].Clear()
                dims[0].dim_value = 1
        try:
            model = shape_inference.infer_shapes(model, strict_mode=True)
        except Exception as error:  # onnx raises several error types here
            raise ConfigurationError(f"cannot infer the graph's shapes: {error}") from None
        self.graph = model.graph
        self.constants = {i.name: numpy_helper.to_array(i) for i in self.graph.initializer}
        # Constant nodes (a model-local function's weights, an inlined function's) are constants
        # like initializers; the other nodes are translated in order.
        self.nodes = []
        for node in self.graph.node:
            if node.op_type == "Constant":
                value = next((a for a in node.attribute if a.name == "value"), None)
                if value is None:
                    raise ConfigurationError("a Constant node without a tensor value is not "
                                             "supported by the native translator")
                self.constants[node.output[0]] = numpy_helper.to_array(value.t)
            else:
                self.nodes.append(node)
        self.shapes = {}
        for value in list(self.graph.input) + list(self.graph.value_info) + list(
                self.graph.output):
            if value.name in self.constants:  # shaped by its array below, of any type
                continue
            dims = value.type.tensor_type.shape.dim
            if not all(d.HasField("dim_value") for d in dims):
                raise ConfigurationError(f"tensor '{value.name}' has no static shape")
            if value.type.tensor_type.elem_type != onnx.TensorProto.DOUBLE:
                raise ConfigurationError(f"tensor '{value.name}' is not float64")
            self.shapes[value.name] = [d.dim_value for d in dims]
        for name, array in self.constants.items():
            self.shapes[name] = list(array.shape)
        self.symbols: dict[str, str] = {}
        # A float64 constant's (shape, bytes), or a weight matrix's ("weights", shape, bytes):
        # its array; the static arrays; the C sources of the model-local functions called, and
        # each one's (domain, name) -> (C name, input shapes).
        self.shared: dict[tuple, str] = parent.shared if parent else {}
        self.statics: list[str] = parent.statics if parent else []
        self.function_sources: list[str] = parent.function_sources if parent else []
        self.translated: dict[tuple, tuple] = parent.translated if parent else {}
        self.functions = (parent.functions if parent  # a function body defines none
                          else {(f.domain, f.name): f for f in model.functions})
        self.real = "float" if self.single else "double"  # the weights' C type
        self.lines: list[str] = []
        # Layer-sized node outputs share one arena: its size so far, each live tensor's (size,
        # offset), the free offsets by size, and each tensor's last use (a node index).
        self.arena = 0
        self.placed: dict[str, tuple[int, int]] = {}
        self.free: dict[int, list[int]] = {}
        self.last_use: dict[str, int] = {}

    def symbol(self, name: str) -> str:
        if name not in self.symbols:
            constant = self.constants.get(name)
            if constant is None or constant.dtype != np.float64:
                self.symbols[name] = f"t{len(self.symbols)}"
                return self.symbols[name]
            # One array per distinct constant: a graph may repeat them (a network evaluated
            # twice for the mirror image; step graphs exported with the state rate written out
            # in each RK4 stage).
            key = (constant.shape, constant.tobytes())
            if key not in self.shared:
                self.shared[key] = f"c{len(self.shared)}"
                values = constant.reshape(-1)
                body = ", ".join(_literal(v) for v in values) if values.size else "0.0"
                self.statics.append(f"static const double {self.shared[key]}"
                                    f"[{max(values.size, 1)}] = {{{body}}};")
            self.symbols[name] = self.shared[key]
        return self.symbols[name]

    def weights(self, name: str) -> tuple[str, int]:
        """The array of the constant matrix ``name`` in the translation's precision, its columns
        padded with zeros to whole vectors and aligned for vector loads; and its padded width
        (one array per distinct constant, apart from the plain arrays of :meth:`symbol`)."""
        matrix = self.constants[name].astype(np.float32 if self.single else np.float64)
        lanes = (WIDE_VECTOR_BYTES if self.wide(matrix.shape[1]) else VECTOR_BYTES) \
            // matrix.itemsize
        padded = -(-matrix.shape[1] // lanes) * lanes
        key = ("weights", matrix.shape, matrix.tobytes())
        if key not in self.shared:
            values = np.zeros((matrix.shape[0], padded), matrix.dtype)
            values[:, :matrix.shape[1]] = matrix
            suffix = "f" if self.single else ""
            body = ", ".join(_literal(v) + suffix for v in values.reshape(-1))
            self.shared[key] = f"w{len(self.shared)}"
            self.statics.append(f"static const {self.real} ALIGNED {self.shared[key]}"
                                f"[{values.size}] = {{{body}}};")
        return self.shared[key], padded

    def integers(self, name: str) -> list[int]:
        if name not in self.constants:
            raise ConfigurationError(f"'{name}' must be a constant (initializer)")
        return [int(v) for v in self.constants[name].reshape(-1)]

    def declare(self, name: str) -> str:
        """Declare the node output ``name``: a local array, or for a layer-sized tensor a place
        in the arena that it shares with tensors no longer needed (:meth:`release`)."""
        symbol = self.symbol(name)
        size = max(1, int(np.prod(self.shapes[name])))
        if size < ARENA_TENSOR:
            self.lines.append(f"  double {symbol}[{size}];")
            return symbol
        slots = self.free.setdefault(size, [])
        if slots:
            offset = slots.pop()
        else:
            offset, self.arena = self.arena, self.arena + -(-size // 4) * 4
        self.placed[name] = (size, offset)
        self.lines.append(f"  double *const {symbol} = arena + {offset};")
        return symbol

    def release(self, index: int, node: onnx.NodeProto) -> None:
        """Give back the arena places of the inputs whose last use is node ``index``."""
        for name in set(node.input):
            if name in self.placed and self.last_use.get(name) == index:
                size, offset = self.placed.pop(name)
                self.free[size].append(offset)

    def loops(self, shape, body: str) -> None:
        """A loop nest i0, i1, ... over ``shape`` around ``body`` (which may use the indices)."""
        indent = "  "
        for axis, extent in enumerate(shape):
            self.lines.append(f"{indent}for (int i{axis} = 0; i{axis} < {extent}; ++i{axis}) {{")
            indent += "  "
        self.lines.append(indent + body)
        for _ in shape:
            indent = indent[:-2]
            self.lines.append(indent + "}")

    @staticmethod
    def index(shape, out_shape) -> str:
        """Flat index into a tensor of ``shape`` broadcast to ``out_shape`` (numpy rules)."""
        padded = [1] * (len(out_shape) - len(shape)) + list(shape)
        terms = [f"i{axis} * {stride}" for axis, (extent, stride)
                 in enumerate(zip(padded, _strides(padded))) if extent != 1]
        return " + ".join(terms) or "0"

    def node(self, node: onnx.NodeProto) -> None:
        op, out = node.op_type, node.output[0]
        attributes = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
        inputs = list(node.input)
        if (node.domain, op) in self.functions:
            function = self.function(node)
            target = self.declare(out)
            self.lines.append(f"  {function}({', '.join(self.symbol(i) for i in inputs)}, "
                              f"{target});")
        elif op == "Tanh":
            target, x = self.declare(out), self.symbol(inputs[0])
            size = max(1, int(np.prod(self.shapes[out])))
            function = "vesselfmu_tanh_single" if self.single else "vesselfmu_tanh"
            self.lines.append(f"  {function}({x}, {target}, {size});")
        elif op in UNARY:
            target, x = self.declare(out), self.symbol(inputs[0])
            shape = self.shapes[out]
            self.loops(shape, f"{target}[{self.index(shape, shape)}] = "
                       + UNARY[op].format(x=f"{x}[{self.index(shape, shape)}]") + ";")
        elif op in BINARY and len(inputs) == 2:
            shape = self.shapes[out]
            a, b = (f"{self.symbol(i)}[{self.index(self.shapes[i], shape)}]" for i in inputs)
            target = self.declare(out)
            self.loops(shape, f"{target}[{self.index(shape, shape)}] = "
                       + BINARY[op].format(a=a, b=b) + ";")
        elif op == "MatMul":
            (rows, inner), (inner_b, columns) = self.shapes[inputs[0]], self.shapes[inputs[1]]
            if len(self.shapes[inputs[0]]) != 2 or inner != inner_b:
                raise ConfigurationError("MatMul is supported for 2-D operands only")
            a, target = self.symbol(inputs[0]), self.declare(out)
            if inputs[1] in self.constants:
                self.weights_matmul(a, inputs[1], target, rows, inner, columns)
                return
            b = self.symbol(inputs[1])
            # Each output summed over k in order from 0.0, the columns in blocks of BLOCK held in
            # a local array (registers) across the k loop: a block's outputs are independent
            # sums the compiler vectorises, and nothing is stored until a block is done.
            self.lines.append(f"  for (int i0 = 0; i0 < {rows}; ++i0) {{")
            for first in range(0, columns, BLOCK):
                width = min(BLOCK, columns - first)
                self.lines += [
                    "    {",
                    f"      double sum[{width}];",
                    f"      for (int j = 0; j < {width}; ++j) sum[j] = 0.0;",
                    f"      for (int k = 0; k < {inner}; ++k) {{",
                    f"        const double scale = {a}[i0 * {inner} + k];",
                    f"        const double *row = {b} + k * {columns} + {first};",
                    f"        for (int j = 0; j < {width}; ++j) sum[j] += scale * row[j];",
                    "      }",
                    f"      for (int j = 0; j < {width}; ++j) "
                    f"{target}[i0 * {columns} + {first} + j] = sum[j];",
                    "    }"]
            self.lines.append("  }")
        elif op == "Slice":
            self.slice(inputs, out)
        elif op == "Concat":
            shape = self.shapes[out]
            axis = attributes["axis"] % len(shape)
            target, offset = self.declare(out), 0
            for name in inputs:
                part = self.shapes[name]
                index = " + ".join(f"(i{d}{' + ' + str(offset) if d == axis else ''}) * {s}"
                                   for d, s in enumerate(_strides(shape)))
                self.loops(part, f"{target}[{index}] = {self.symbol(name)}"
                           f"[{self.index(part, part)}];")
                offset += part[axis]
        elif op == "Unsqueeze":
            target, x = self.declare(out), self.symbol(inputs[0])
            self.lines.append(f"  for (int k = 0; k < {max(1, int(np.prod(self.shapes[out])))}; "
                              f"++k) {target}[k] = {x}[k];")
        elif op == "ReduceSum":
            self.reduce_sum(inputs, out)
        else:
            raise ConfigurationError(f"operator {op} is not supported by the native translator; "
                                     f"supported: {', '.join(sorted(UNARY) + sorted(BINARY))}, "
                                     "MatMul, Slice, Concat, Unsqueeze, ReduceSum")

    def function(self, node: onnx.NodeProto) -> str:
        """The C name of the model-local function that ``node`` calls, translated on its first
        call (its body as a graph of the call's input shapes)."""
        key = (node.domain, node.op_type)
        shapes = [self.shapes[name] for name in node.input]
        if key in self.translated:
            name, first = self.translated[key]
            if first != shapes:
                raise ConfigurationError(f"function {node.op_type} is called with the input "
                                         f"shapes {shapes} and {first}")
            return name
        body = self.functions[key]
        if len(body.output) != 1:
            raise ConfigurationError(f"function {node.op_type} must have one output")
        graph = onnx.helper.make_graph(
            body.node, body.name,
            [onnx.helper.make_tensor_value_info(name, onnx.TensorProto.DOUBLE, shape)
             for name, shape in zip(body.input, shapes)],
            [onnx.helper.make_tensor_value_info(body.output[0], onnx.TensorProto.DOUBLE,
                                                self.shapes[node.output[0]])])
        model = onnx.helper.make_model(graph, opset_imports=body.opset_import)
        name = f"function_{len(self.translated)}"
        self.translated[key] = (name, shapes)
        self.function_sources.append(_Translator(model, self.precision, parent=self).body(name))
        return name

    def wide(self, columns: int) -> bool:
        """Whether a product by a weight matrix of ``columns`` columns is written on 64-byte
        vectors too: where its rows fill more than one 32-byte vector (a regression's few
        equations would only double the coefficients' memory)."""
        return columns * (4 if self.single else 8) > VECTOR_BYTES

    def weights_matmul(self, a: str, matrix: str, target: str, rows: int, inner: int,
                       columns: int) -> None:
        """A @ B with B the constant ``matrix``: each output summed over k in order from 0, on
        vectors of lanes (64-byte ones in the AVX-512 clone, 32-byte ones elsewhere: CLONES),
        in blocks of VECTOR_BLOCK vectors; in single precision A's row is rounded to float
        first and the sums widened back to double."""
        b, padded = self.weights(matrix)
        real = self.real
        size = 4 if self.single else 8
        zero = "0.0f" if self.single else "0.0"
        self.lines += [f"  for (int i0 = 0; i0 < {rows}; ++i0) {{",
                       f"    {real} ALIGNED row_{target}[{inner}], sums[{padded}];",
                       f"    for (int k = 0; k < {inner}; ++k) "
                       f"row_{target}[k] = ({real}){a}[i0 * {inner} + k];"]
        if self.wide(columns):
            self.lines += ["#if WIDE", "    if (WIDE_HERE()) {"]
            self._vector_blocks(b, padded, inner, target, f"vesselfmu_wide_{real}s",
                                WIDE_VECTOR_BYTES // size, padded, zero)
            self.lines += ["    } else", "#endif"]
        self.lines += ["    {"]
        lanes = VECTOR_BYTES // size
        used = -(-columns // lanes) * lanes  # the narrow vectors that hold the columns
        self.lines += ["#if VECTORS"]
        self._vector_blocks(b, padded, inner, target, f"vesselfmu_{real}s", lanes, used, zero)
        self.lines += [
            "#else",
            f"    for (int j = 0; j < {columns}; ++j) sums[j] = {zero};",
            f"    for (int k = 0; k < {inner}; ++k)",
            f"      for (int j = 0; j < {columns}; ++j)",
            f"        sums[j] += row_{target}[k] * {b}[k * {padded} + j];",
            "#endif",
            "    }"]
        self.lines += [f"    for (int j = 0; j < {columns}; ++j) "
                       f"{target}[i0 * {columns} + j] = (double)sums[j];",
                       "  }"]

    def _vector_blocks(self, b, padded, inner, target, vector, lanes, used, zero) -> None:
        """The sums of :meth:`weights_matmul` over the first ``used`` columns on vectors of type
        ``vector`` (``lanes`` wide), VECTOR_BLOCK of them at a time."""
        real = self.real
        for first in range(0, used, VECTOR_BLOCK * lanes):
            count = min(VECTOR_BLOCK, (used - first) // lanes)
            names = [f"sum{v}" for v in range(count)]
            self.lines += [
                "    {",
                f"      {vector} {', '.join(f'{name} = {{{zero}}}' for name in names)};",
                f"      for (int k = 0; k < {inner}; ++k) {{",
                f"        const {real} scale = row_{target}[k];",
                f"        const {vector} *row = (const {vector} *)({b} + k * {padded} "
                f"+ {first});"]
            self.lines += [f"        {name} += scale * row[{v}];" for v, name in enumerate(names)]
            self.lines += ["      }"]
            self.lines += [f"      memcpy(sums + {first + v * lanes}, &{name}, sizeof {name});"
                           for v, name in enumerate(names)]
            self.lines += ["    }"]

    def slice(self, inputs, out) -> None:
        """A constant slice: its extent is the inferred output shape, its origin ``starts``."""
        shape_in = self.shapes[inputs[0]]
        starts = self.integers(inputs[1])
        self.integers(inputs[2])  # ends must be constant too (shape inference used them)
        axes = self.integers(inputs[3]) if len(inputs) > 3 and inputs[3] else list(
            range(len(starts)))
        steps = self.integers(inputs[4]) if len(inputs) > 4 and inputs[4] else [1] * len(starts)
        begin, step = [0] * len(shape_in), [1] * len(shape_in)
        for start, axis, stride in zip(starts, axes, steps):
            axis %= len(shape_in)
            if stride <= 0:
                raise ConfigurationError("Slice with a non-positive step is not supported")
            begin[axis] = min(max(start + shape_in[axis] if start < 0 else start, 0),
                              shape_in[axis])
            step[axis] = stride
        shape = self.shapes[out]
        source = " + ".join(f"({begin[d]} + i{d} * {step[d]}) * {s}"
                            for d, s in enumerate(_strides(shape_in)))
        target, x = self.declare(out), self.symbol(inputs[0])
        self.loops(shape, f"{target}[{self.index(shape, shape)}] = {x}[{source}];")

    def reduce_sum(self, inputs, out) -> None:
        """Sum over constant axes; the flat layout is the same with and without keepdims."""
        shape_in = self.shapes[inputs[0]]
        axes = [a % len(shape_in) for a in self.integers(inputs[1])]
        kept = [d for d in range(len(shape_in)) if d not in axes]
        out_strides = _strides([shape_in[d] if d in kept else 1 for d in range(len(shape_in))])
        target, x = self.declare(out), self.symbol(inputs[0])
        size = max(1, int(np.prod(self.shapes[out])))
        self.lines.append(f"  for (int k = 0; k < {size}; ++k) {target}[k] = 0.0;")
        target_index = " + ".join(f"i{d} * {out_strides[d]}" for d in kept) or "0"
        self.loops(shape_in, f"{target}[{target_index}] += "
                   f"{x}[{self.index(shape_in, shape_in)}];")

    def body(self, function: str) -> str:
        """The C function ``function`` (static, kept out of line, a clone per instruction set)
        computing the graph's outputs from its inputs; the static arrays and the functions it
        calls go to the shared lists."""
        arguments = [f"const double *{self.symbol(i.name)}" for i in self.graph.input]
        outputs = []
        ends = len(self.nodes)  # the graph's outputs live to the end
        self.last_use = {name: index for index, node in enumerate(self.nodes)
                         for name in node.input}
        self.last_use.update({value.name: ends for value in self.graph.output})
        for index, node in enumerate(self.nodes):
            self.node(node)
            self.release(index, node)
        for value in self.graph.output:
            outputs.append(f"double *out_{self.symbol(value.name)}")
            size = max(1, int(np.prod(self.shapes[value.name])))
            self.lines.append(f"  for (int k = 0; k < {size}; ++k) out_{self.symbol(value.name)}"
                              f"[k] = {self.symbol(value.name)}[k];")
        signature = (f"CLONED static OUTLINED void {function}"
                     f"({', '.join(arguments + outputs)})")
        arena = [f"  double ALIGNED arena[{max(self.arena, 1)}];"]
        return "\n".join([signature + " {"] + arena + self.lines + ["}", ""])

    def translate(self, function: str) -> str:
        """The whole C source: helpers, static arrays, the model-local functions, then
        ``function`` itself."""
        main = self.body(function)
        tanh = [TANH, SINGLE_TANH] if self.single else [TANH]
        return "\n".join([CLONES, *tanh] + self.statics + self.function_sources + [main])


def translate(model: onnx.ModelProto, function: str = "step_graph",
              precision: str = "float64") -> str:
    """C source of ``function`` computing the graph's outputs from its inputs (batch of one), in
    ``precision`` (:func:`.toolchains.parse_precision`)."""
    return _Translator(model, precision).translate(function)


# The exported entry points of a compiled step library (one step; a host's communication step of
# sub-steps with the envelope test) and the symbol holding the SHA-256 of the ONNX file it was
# translated from (a host checks it against the model beside the library).
LIBRARY_FUNCTION = "vesselfmu_step_graph"
LIBRARY_ADVANCE = "vesselfmu_step_graph_advance"
LIBRARY_DIGEST = "vesselfmu_model_sha256"


def library_source(model_bytes: bytes, digest: str) -> tuple[str, list[int]]:
    """C source of a shared library exporting :data:`LIBRARY_FUNCTION`, :data:`LIBRARY_ADVANCE`
    and :data:`LIBRARY_DIGEST`, for a Python host to call through ctypes; and the flat size of
    each graph input and output.

    Both functions take one buffer holding the graph's inputs and then its outputs, each flat and
    in graph order (the arguments of :func:`translate`'s function, packed), then the lower and
    upper bounds of the features (``next_features``' size each): one pointer to pass is the
    cheapest ctypes call. :data:`LIBRARY_ADVANCE` takes a count too: that many steps of ``dt``,
    each from the state the last one reached (a communication step's sub-steps), then 1 when
    every feature of the last step lies within its bounds, else 0 (a NaN is outside): the loop
    and the test a slave would otherwise run in Python around each step.
    """
    translator = _Translator(onnx.load_from_string(model_bytes))
    body = translator.translate("step_graph")
    values = list(translator.graph.input) + list(translator.graph.output)
    sizes = [max(1, int(np.prod(translator.shapes[v.name]))) for v in values]
    offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(int).tolist()
    forwarded = ", ".join(f"buffer + {offset}" for offset in offsets)
    offset = dict(zip((v.name for v in values), offsets))
    size = dict(zip((v.name for v in values), sizes))
    export = ('#if defined(_WIN32)\n#define EXPORT __declspec(dllexport)\n#else\n'
              '#define EXPORT __attribute__((visibility("default")))\n#endif')
    advance = [
        f"EXPORT int {LIBRARY_ADVANCE}(double *buffer, long long count) {{",
        f"  double *state = buffer + {offset['state']};",
        f"  const double *next = buffer + {offset['next_state']};",
        f"  const double *features = buffer + {offset['next_features']};",
        f"  const double *low = buffer + {sum(sizes)}, *high = low + {size['next_features']};",
        "  for (long long i = 0; i < count; ++i) {",
        f"    step_graph({forwarded});",
        f"    for (int k = 0; k < {size['state']}; ++k) state[k] = next[k];",
        "  }",
        f"  for (int k = 0; k < {size['next_features']}; ++k)",
        "    if (!(low[k] <= features[k] && features[k] <= high[k])) return 0;",
        "  return 1;", "}", ""]
    source = "\n".join([
        "/* The step graph of a vesselfmu surrogate, generated from its ONNX file. */",
        "#include <math.h>", "", export, "", body,
        f'EXPORT const char {LIBRARY_DIGEST}[] = "{digest}";', "",
        f"EXPORT void {LIBRARY_FUNCTION}(double *buffer) {{ step_graph({forwarded}); }}", "",
        *advance])
    return source, sizes
