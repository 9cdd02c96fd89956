"""NanoTrack v2 in torch against the published ONNX pair, and the export back to ONNX, on crops of
frames the simulator rendered (an equivalence of two runtimes: it needs a boat, not real water).

Tolerance: ``max |torch - onnx| <= 1e-4 * max(1, max |onnx|)`` per map, i.e. relative to the map's
scale (the regression map holds distances up to ~200 crop pixels, the features reach ~25). Measured
on real boat1 crops: <= 2e-5 on every map; elementwise, one search-feature value differs by 4e-4, but
there onnxruntime itself is 3e-4 from a float64 run of the torch model (torch float32: 3e-5). On these
rendered crops: <= 2.4e-5 on every map, <= 4.7e-4 elementwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
ort = pytest.importorskip("onnxruntime")

import cv2  # noqa: E402
import onnx  # noqa: E402

from usvdash.bench.datasets import load_dataset  # noqa: E402
from usvdash.learn.nanotrack_torch import (  # noqa: E402
    NanoTrackV2,
    export_onnx,
    from_onnx,
    load_onnx_weights,
    module_path,
)
from usvdash.models import PACKAGED_DIR  # noqa: E402
from usvdash.pipeline.trackers.nanotrack3 import crop  # noqa: E402
from usvdash.pipeline.trackers.quick_eval import read_frames  # noqa: E402

ORIGINAL = (PACKAGED_DIR / "nanotrack_v2_backbone.onnx", PACKAGED_DIR / "nanotrack_v2_head.onnx")
TOL = 1e-4


def close(a: np.ndarray, b: np.ndarray) -> float:
    """``max |a - b| / max(1, max |b|)``: the largest difference relative to the map's scale."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.fixture(scope="module")
def crops(rendered_sequences: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """(template 1x3x127x127, search 1x3x255x255) from a large and a turning boat, as the tracker cuts them."""
    out = []
    for name, later in (("usvsim_0003_scale_change", 30), ("usvsim_0004_fast_manoeuvre", 12)):
        seq = load_dataset(rendered_sequences / name, "got10k").sequences[0]
        paths, gt = seq.frames, seq.gt
        first, second = read_frames([paths[0], paths[later]])
        x, y, w, h = gt[0]
        center = np.array([x + (w - 1) / 2, y + (h - 1) / 2])
        pad = 0.5 * (w + h)
        s_z = float(np.sqrt((w + pad) * (h + pad)))
        mean = first.reshape(-1, 3).mean(axis=0)
        z = crop(first, center, round(s_z), 127, mean)
        out.append((z, crop(second, center, round(s_z * 255 / 127), 255, mean)))
    return out


def onnx_maps(files: tuple[Path, Path], z: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """(template features, search features, cls, loc) the way the tracker runs the files: the template
    through cv2.dnn (onnxruntime enforces the declared 255 x 255 input), the rest through onnxruntime."""
    net = cv2.dnn.readNet(str(files[0]))
    net.setInput(z)
    z_feat = net.forward()
    backbone = ort.InferenceSession(str(files[0]), providers=["CPUExecutionProvider"])
    head = ort.InferenceSession(str(files[1]), providers=["CPUExecutionProvider"])
    x_feat = backbone.run(None, {"input": x})[0]
    cls, loc = head.run(None, {"input1": z_feat, "input2": x_feat})
    return z_feat, x_feat, cls, loc


def torch_maps(model: NanoTrackV2, z: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    with torch.no_grad():
        z_feat, x_feat = model.backbone(torch.from_numpy(z)), model.backbone(torch.from_numpy(x))
        cls, loc = model.head(z_feat, x_feat)
    return tuple(t.numpy() for t in (z_feat, x_feat, cls, loc))


def test_module_paths_follow_the_onnx_scopes() -> None:
    assert module_path("/features/features.4/conv/conv.3/Conv") == "features.4.conv.3"
    assert module_path("/features/features.0/features.0.0/Conv") == "features.0.0"
    assert module_path("/corr_pw_cls/CA_layer/fc1/Conv") == "corr_pw_cls.CA_layer.fc1"
    assert module_path("/cls_pw_tower/cls_pw_tower.12/Conv") == "cls_pw_tower.12"


def test_torch_model_matches_the_published_pair_on_crops(crops: list) -> None:
    model = from_onnx(*ORIGINAL)
    for z, x in crops:
        ref, got = onnx_maps(ORIGINAL, z, x), torch_maps(model, z, x)
        for name, a, b in zip(("template", "search", "cls", "loc"), got, ref, strict=True):
            assert a.shape == b.shape, name
            assert close(a, b) <= TOL, f"{name}: {close(a, b):.2e}"
        # Real maps, not a degenerate case: the target's cell wins and the boxes have a size.
        assert (ref[2][0, 1] - ref[2][0, 0]).max() > 2.0 and ref[3].min() > 1.0


def test_weights_are_matched_by_layer_name() -> None:
    with pytest.raises(ValueError, match="layer 'corr_pw_reg.conv_kernel.0' has no torch module"):
        load_onnx_weights(NanoTrackV2().backbone, ORIGINAL[1])


def test_export_round_trip_torch_vs_onnxruntime(crops: list, tmp_path: Path) -> None:
    model = from_onnx(*ORIGINAL)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():  # weights unlike the original's, so the export must carry them
        for param in model.parameters():
            param.mul_(1.0 + 0.05 * torch.randn(param.shape, generator=gen))
    outs = (tmp_path / "b.onnx", tmp_path / "h.onnx")
    export_onnx(model, ORIGINAL, outs)
    for new, old in zip(outs, ORIGINAL, strict=True):
        g_new, g_old = onnx.load(str(new)).graph, onnx.load(str(old)).graph
        assert [(i.name, i.type) for i in g_new.input] == [(i.name, i.type) for i in g_old.input]
        assert [(o.name, o.type) for o in g_new.output] == [(o.name, o.type) for o in g_old.output]
        assert [n.op_type for n in g_new.node] == [n.op_type for n in g_old.node]
    for z, x in crops:
        ref, got = onnx_maps(outs, z, x), torch_maps(model, z, x)
        for name, a, b in zip(("template", "search", "cls", "loc"), got, ref, strict=True):
            assert close(a, b) <= TOL, f"{name}: {close(a, b):.2e}"
        assert close(onnx_maps(ORIGINAL, z, x)[2], ref[2]) > 1e-2  # the weights did change
    reloaded = from_onnx(*outs).state_dict()
    for key, value in model.state_dict().items():
        assert torch.equal(reloaded[key], value), key
