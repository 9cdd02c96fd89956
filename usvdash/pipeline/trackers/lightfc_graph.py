"""LightFC's W8A8 tracking graph rewritten in float32 (needs the ``onnx`` package: extra ``lightfc``).

Every ``QLinearConv(x_q, s_x, z_x, w_q, s_w, z_w, s_y, z_y, b_q)`` becomes ``Conv(x, w, b)`` with the
dequantised weights ``w = (w_q - z_w) s_w`` (per output channel) and bias ``b = b_q s_x s_w``;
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
            "lightfc graph='float32' needs the onnx package: pip install 'usvdash[lightfc]' "
            "(or use graph='w8a8')"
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


def float32_tracking_graph(path: str) -> bytes:
    """The serialised float32 rewrite of the W8A8 tracking graph; its weights' sha256 is checked."""
    model, sha = rewrite(path)
    if sha != REWRITE_SHA256:
        raise ModelFileCorrupt(
            f"the float32 rewrite of {path} has weights sha256 {sha}, expected {REWRITE_SHA256}; "
            "re-fetch the file: usvdash models fetch --force lightfc_tracking_w8a8.onnx"
        )
    return bytes(model.SerializeToString())
