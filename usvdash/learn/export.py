"""ONNX export of SiamFC's embedding branch; the correlation stays in numpy at run time.

One graph with dynamic batch and spatial size, so the same file embeds the 127 template and the
three 255 search crops. The head's constants (``xcorr_scale``, ``xcorr_bias``, ``total_stride``) go
into the file's metadata, which the runtime tracker (``usvdash.pipeline.trackers.siamfc``) reads.
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch

from usvdash.learn.siamfc import OUT_SCALE, TOTAL_STRIDE, SiamFcNet

OPSET = 17


class _Embedding(torch.nn.Module):
    def __init__(self, net: SiamFcNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.net.embed(image)


def export_siamfc(net: SiamFcNet, path: Path) -> Path:
    """Write ``net``'s embedding to ``path`` (ONNX, float32, CPU) with the head in its metadata."""
    import onnx

    path.parent.mkdir(parents=True, exist_ok=True)
    model = copy.deepcopy(net).cpu().eval()
    model.to(memory_format=torch.contiguous_format)  # type: ignore[call-overload]
    dummy = torch.zeros(1, 3, 127, 127)
    torch.onnx.export(
        _Embedding(model), (dummy,), str(path), input_names=["image"], output_names=["features"],
        dynamic_axes={"image": {0: "batch", 2: "height", 3: "width"},
                      "features": {0: "batch", 2: "fh", 3: "fw"}},
        opset_version=OPSET, dynamo=False,
    )
    proto = onnx.load(str(path))
    meta = {"xcorr_scale": repr(OUT_SCALE), "xcorr_bias": repr(float(model.bias.detach())),
            "total_stride": str(TOTAL_STRIDE), "width": repr(model.width), "producer": "usvdash train siamfc"}
    del proto.metadata_props[:]
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(proto, str(path))
    return path
