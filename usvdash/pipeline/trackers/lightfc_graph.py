"""LightFC's W8A8 tracking graph with its activations as byte lookups, rewritten with the ``onnx``
package at tracker build time (``graph="lut"``, the default).

Each ``QLinearConv -> DequantizeLinear -> Clip|Relu -> QuantizeLinear`` chain (39 in the published
file) keeps its QLinearConv and turns the other three into one ``com.microsoft.QLinearLeakyRelu``
with ``alpha=0``. onnxruntime runs that as a 256-entry table which it builds with the same
dequantise, ReLU and quantise steps, so the outputs are the published graph's to the bit (tested on
real crops), while three float passes over each activation become one byte lookup: the graph takes
about 0.85 of the published one's time here.

Two faster rewrites were measured and dropped because their outputs differ from the published
graph's by more than 1e-3: folding the chain into the convolution (one rounding where the file has
two: score maps up to 0.02 off) and a float32 graph of the dequantised weights (0.03-0.07 off, and
slower on this int8-capable CPU).
"""

from __future__ import annotations

from typing import Any

from usvdash.errors import ConfigError, ModelFileCorrupt

LOOKUP_CHAINS = 39
"""Chains turned into lookups in the published W8A8 file; another count means another file."""


def _require_onnx() -> Any:
    try:
        import onnx
    except ImportError:
        raise ConfigError(
            "lightfc graph='lut' needs the onnx package (pip install onnx), or use graph='w8a8'"
        ) from None
    return onnx


def lookup_tracking_graph(path: str) -> bytes:
    """The serialised lookup-table W8A8 tracking graph (``lookup_activations``)."""
    model, replaced = lookup_activations(path)
    if replaced != LOOKUP_CHAINS:
        raise ModelFileCorrupt(
            f"{path}: {replaced} activation chains turned into lookups, expected {LOOKUP_CHAINS}; "
            "re-fetch the file: usvdash models fetch --force lightfc_tracking_w8a8.onnx"
        )
    return bytes(model.SerializeToString())


def lookup_activations(path: str) -> tuple[Any, int]:
    """The W8A8 graph with each conv's ``DequantizeLinear -> Clip|Relu -> QuantizeLinear`` chain as one
    ``com.microsoft.QLinearLeakyRelu(alpha=0)``; returns the model and how many chains were replaced.

    ``Relu`` is LeakyRelu with ``alpha=0``; ``Clip(0, max)`` is too when its top never bites, i.e.
    ``(255 - zero) * scale <= max``, since quantising saturates there anyway. Both roundings of the
    original stay (onnxruntime builds the table with the same dequantise and quantise kernels).
    """
    onnx = _require_onnx()
    from onnx import helper

    model = onnx.load(path)
    graph = model.graph
    replaced: dict[str, Any] = {}  # nodes are keyed by their first output's name, unique in a graph
    drop: set[str] = set()
    for dq, act, q in _activation_chains(graph):
        replaced[dq.output[0]] = helper.make_node(
            "QLinearLeakyRelu", [*dq.input[:3], q.input[1], q.input[2]], [q.output[0]],
            name=f"{act.name or act.output[0]}_lookup", domain="com.microsoft", alpha=0.0,
        )
        drop |= {act.output[0], q.output[0]}
    nodes = [replaced.get(n.output[0], n) for n in graph.node if n.output[0] not in drop]
    del graph.node[:]
    graph.node.extend(nodes)
    model.opset_import.append(helper.make_opsetid("com.microsoft", 1))
    return model, len(replaced)


def _activation_chains(graph: Any) -> list[tuple[Any, Any, Any]]:
    """``(DequantizeLinear, Clip|Relu, QuantizeLinear)`` of every chain after a QLinearConv whose
    middle tensors have one consumer each and whose activation is ReLU under the output's
    saturation: a Clip's lower bound is 0 and its upper bound at or above the output's largest value."""
    from onnx import numpy_helper as nh

    inits = {i.name: nh.to_array(i) for i in graph.initializer}
    consts = {n.output[0]: nh.to_array(n.attribute[0].t) for n in graph.node if n.op_type == "Constant"}
    producer = {o: n for n in graph.node for o in n.output}
    consumers: dict[str, list[Any]] = {}
    for n in graph.node:
        for name in n.input:
            consumers.setdefault(name, []).append(n)
    chains = []
    for act in graph.node:
        if act.op_type not in ("Clip", "Relu"):
            continue
        dq = producer.get(act.input[0])
        if dq is None or dq.op_type != "DequantizeLinear" or len(consumers.get(dq.output[0], [])) != 1:
            continue
        conv = producer.get(dq.input[0])
        if conv is None or conv.op_type != "QLinearConv" or len(consumers.get(conv.output[0], [])) != 1:
            continue
        outs = consumers.get(act.output[0], [])
        if len(outs) != 1 or outs[0].op_type != "QuantizeLinear":
            continue
        q = outs[0]
        if act.op_type == "Clip":
            bounds = [consts.get(n, inits.get(n)) for n in act.input[1:3]]
            if bounds[0] is None or bounds[1] is None:
                continue
            scale, zero = float(inits[q.input[1]]), int(inits[q.input[2]])
            if float(bounds[0]) != 0.0 or (255 - zero) * scale > float(bounds[1]) + 1e-6:
                continue
        chains.append((dq, act, q))
    return chains
