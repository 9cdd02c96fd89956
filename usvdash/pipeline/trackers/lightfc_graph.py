"""LightFC's W8A8 tracking graph, rewritten with the ``onnx`` package at tracker build time.

``fuse_activations`` (the default graph, ``graph="fused"``): each ``QLinearConv -> DequantizeLinear ->
Clip|Relu -> QuantizeLinear`` chain (39 of them) becomes one QLinearConv that quantises straight at
the activation's scale. A third of the W8A8 graph's time went to those dequantise/quantise round trips
(onnxruntime's profile on this CPU, which has int8 dot-product instructions); the fused graph runs
about 1.5x faster.

``rewrite`` (``graph="float32"``): every ``QLinearConv(x_q, s_x, z_x, w_q, s_w, z_w, s_y, z_y, b_q)``
becomes ``Conv(x, w, b)`` with the dequantised weights ``w = (w_q - z_w) s_w`` (per output channel)
and bias ``b = b_q s_x s_w``;
``QuantizeLinear`` / ``DequantizeLinear`` on activations become identities. The result is the
quantised model's weights without activation quantisation: it differs from the W8A8 graph by the
activation rounding (checked in tests/unit/test_trackers_lightfc.py) and is what the float model
with those weights computes.

The rewrite is deterministic: ``REWRITE_SHA256`` is the sha256 of the rewritten weights (raw float32
bytes in node order) for the published W8A8 file, checked on every build.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from usvdash.errors import ConfigError, ModelFileCorrupt

REWRITE_SHA256 = "811f490bab61744a0baae4f8835346145589f62d9ef5e9519f91ba7fa9bc970b"


def _require_onnx() -> Any:
    try:
        import onnx
    except ImportError:
        raise ConfigError(
            "lightfc graph='fused' or 'float32' needs the onnx package (pip install onnx), "
            "or use graph='w8a8'"
        ) from None
    return onnx


def rewrite(path: str) -> tuple[Any, str]:
    """The float32 model of the W8A8 graph at ``path`` and the sha256 of its weights."""
    onnx = _require_onnx()
    from onnx import helper
    from onnx import numpy_helper as nh

    model = onnx.load(path)
    graph = model.graph
    inits = {i.name: i for i in graph.initializer}

    def arr(name: str) -> np.ndarray:
        return np.asarray(nh.to_array(inits[name]), dtype=np.float64)

    digest = hashlib.sha256()
    nodes: list[Any] = []
    added: list[Any] = []
    float_of: dict[str, str] = {}  # quantised tensor -> its float stand-in
    for node in graph.node:
        if node.op_type == "QLinearConv":
            xq, sx, _zx, wq, sw, zw = node.input[:6]
            w = arr(wq)
            shape = (-1,) + (1,) * (w.ndim - 1)
            s_w, z_w = arr(sw).reshape(shape if arr(sw).ndim else ()), arr(zw).reshape(shape if arr(zw).ndim else ())
            tensors = [((w - z_w) * s_w).astype(np.float32)]
            if len(node.input) > 8 and node.input[8]:
                tensors.append((arr(node.input[8]) * float(arr(sx)) * arr(sw).ravel()).astype(np.float32))
            names = [f"{node.name}_f32_{i}" for i in range(len(tensors))]
            for name, tensor in zip(names, tensors, strict=True):
                added.append(nh.from_array(tensor, name))
                digest.update(tensor.tobytes())
            out = node.output[0] + "_f32"
            float_of[node.output[0]] = out
            attrs = {a.name: helper.get_attribute_value(a) for a in node.attribute}
            nodes.append(helper.make_node("Conv", [float_of[xq], *names], [out], name=node.name + "_f32", **attrs))
        elif node.op_type == "QuantizeLinear":
            float_of[node.output[0]] = node.input[0]
        elif node.op_type == "DequantizeLinear":
            if node.input[0] not in float_of:
                raise ModelFileCorrupt(f"{path}: DequantizeLinear of {node.input[0]}, which no rewritten node makes")
            nodes.append(helper.make_node("Identity", [float_of[node.input[0]]], list(node.output), name=node.name))
        else:
            nodes.append(node)
    used = {name for n in nodes for name in n.input}
    kept = [i for i in graph.initializer if i.name in used]
    del graph.node[:]
    graph.node.extend(nodes)
    del graph.initializer[:]
    graph.initializer.extend(kept + added)
    return model, digest.hexdigest()


FUSED_CHAINS = 39
"""Chains folded in the published W8A8 file; another count means another file."""


def fused_tracking_graph(path: str) -> bytes:
    """The serialised activation-fused W8A8 tracking graph (``fuse_activations``)."""
    model, folded = fuse_activations(path)
    if folded != FUSED_CHAINS:
        raise ModelFileCorrupt(
            f"{path}: {folded} conv-activation chains fused, expected {FUSED_CHAINS}; "
            "re-fetch the file: usvdash models fetch --force lightfc_tracking_w8a8.onnx"
        )
    return bytes(model.SerializeToString())


def fuse_activations(path: str) -> tuple[Any, int]:
    """The W8A8 graph with each ``QLinearConv -> DequantizeLinear -> Clip|Relu -> QuantizeLinear`` chain
    folded into the QLinearConv (its output quantised straight at the activation's scale); returns the
    model and how many chains were folded.

    Valid when the activation's zero point is 0 (so uint8 saturation is the clamp at 0) and, for Clip,
    ``255 * scale <= max`` (so the upper clamp never bites): then the chain computes the same function
    with one rounding instead of two. The outputs differ from the original's by that double rounding.
    """
    onnx = _require_onnx()
    from onnx import numpy_helper as nh

    model = onnx.load(path)
    graph = model.graph
    inits = {i.name: nh.to_array(i) for i in graph.initializer}
    consts = {n.output[0]: nh.to_array(n.attribute[0].t) for n in graph.node if n.op_type == "Constant"}
    producer = {o: n for n in graph.node for o in n.output}
    consumers: dict[str, list[Any]] = {}
    for n in graph.node:
        for name in n.input:
            consumers.setdefault(name, []).append(n)
    drop: set[int] = set()
    folded = 0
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
        scale, zero = float(inits[q.input[1]]), int(inits[q.input[2]])
        if zero != 0:
            continue
        if act.op_type == "Clip":
            bounds = [consts.get(n, inits.get(n)) for n in act.input[1:3]]
            if bounds[0] is None or bounds[1] is None:
                continue
            if float(bounds[0]) != 0.0 or 255 * scale > float(bounds[1]) + 1e-6:
                continue
        conv.input[6], conv.input[7] = q.input[1], q.input[2]
        conv.output[0] = q.output[0]
        drop |= {id(dq), id(act), id(q)}
        folded += 1
    kept = [n for n in graph.node if id(n) not in drop]
    del graph.node[:]
    graph.node.extend(kept)
    return model, folded


def float32_tracking_graph(path: str) -> bytes:
    """The serialised float32 rewrite of the W8A8 tracking graph; its weights' sha256 is checked."""
    model, sha = rewrite(path)
    if sha != REWRITE_SHA256:
        raise ModelFileCorrupt(
            f"the float32 rewrite of {path} has weights sha256 {sha}, expected {REWRITE_SHA256}; "
            "re-fetch the file: usvdash models fetch --force lightfc_tracking_w8a8.onnx"
        )
    return bytes(model.SerializeToString())
