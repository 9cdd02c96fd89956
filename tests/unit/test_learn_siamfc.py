"""SiamFC in torch: a training step learns, the export matches torch, the runtime tracker runs
(on frames the simulator rendered: none of it depends on real water)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from usvdash.bench.datasets import load_dataset  # noqa: E402
from usvdash.learn.pairs import PairConfig, PairSampler  # noqa: E402
from usvdash.learn.siamfc import SiamFcNet, labels, trainable  # noqa: E402
from usvdash.pipeline.trackers.nanotrack3 import crop  # noqa: E402


def _read(path: Path) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path))
    assert image is not None, path
    return image


@pytest.fixture(scope="module")
def batch(rendered_sequences: Path) -> dict:
    # 159-px search crops (a 5 x 5 map): the same loss at a fraction of the cost of 255
    sampler = PairSampler(list(load_dataset(rendered_sequences, "got10k").sequences),
                          PairConfig(instance_px=159, shift_px=8.0), seed=0)
    pairs = [sampler.pair(0, i) for i in range(4)]
    return {
        "z": torch.tensor(np.stack([p.z.transpose(2, 0, 1) for p in pairs]), dtype=torch.float32),
        "x": torch.tensor(np.stack([p.x.transpose(2, 0, 1) for p in pairs]), dtype=torch.float32),
        "box_x": torch.tensor(np.stack([p.box_x for p in pairs]), dtype=torch.float32),
    }


def test_labels_are_the_published_disc_around_the_target() -> None:
    centred = labels(torch.tensor([[127.0, 127.0, 20.0, 20.0]]), 17, 255, 16.0)[0, 0]
    assert centred.sum() == 13  # cells within 2 of the centre (R = 16 px, stride 8)
    assert centred[8, 8] == 1 and centred[8, 10] == 1 and centred[8, 11] == 0 and centred[10, 10] == 0
    moved = labels(torch.tensor([[127.0 + 16.0, 127.0 - 8.0, 20.0, 20.0]]), 17, 255, 16.0)[0, 0]
    assert moved[7, 10] == 1 and moved[8, 8] == 0


def test_a_training_step_lowers_the_loss_on_a_fixed_batch(batch: dict) -> None:
    torch.manual_seed(0)
    t = trainable()
    model = t.build({"width": 0.25})
    opt = torch.optim.SGD(model.parameters(), lr=0.01, momentum=0.9)
    losses = []
    for _ in range(20):
        loss = t.loss(model, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert model(batch["z"], batch["x"]).shape == (4, 1, 5, 5)
    assert losses[-1] < 0.8 * losses[0] and min(losses[-5:]) < min(losses[:5]), losses


def test_export_round_trip_matches_torch_on_crops(tmp_path: Path, rendered_sequences: Path) -> None:

    from usvdash.learn.export import export_siamfc
    from usvdash.pipeline.trackers.siamfc import Head, onnx_embed, xcorr

    torch.manual_seed(1)
    net = SiamFcNet(0.25)
    seq = load_dataset(rendered_sequences / "usvsim_0003_scale_change", "got10k").sequences[0]
    frame = _read(seq.frames[0])
    x0, y0, w, h = seq.gt[0]
    center, fill = np.array([x0 + w / 2, y0 + h / 2]), frame.reshape(-1, 3).mean(axis=0)
    z = crop(frame, center, 300.0, 127, fill)
    x = np.concatenate([crop(frame, center, s, 255, fill) for s in (580.0, 600.0, 620.0)])
    net.train()
    with torch.no_grad():  # BN running statistics that are not the identity
        net.embed(torch.from_numpy(np.concatenate([x, x[:, :, ::-1].copy()])))
    net.bias.data.fill_(0.25)
    net.eval()
    path = export_siamfc(net, tmp_path / "siamfc.onnx")
    embed, head = onnx_embed(path)
    assert head == Head(0.001, 0.25, 8)
    with torch.no_grad():
        zt, xt = net.embed(torch.from_numpy(z)).numpy(), net.embed(torch.from_numpy(x)).numpy()
        rt = net(torch.from_numpy(z).repeat(3, 1, 1, 1), torch.from_numpy(x)).numpy()[:, 0]
    zo, xo = embed(z), embed(x)
    assert zo.shape == (1, net.features[-1].out_channels, 6, 6) and xo.shape[2:] == (22, 22)
    np.testing.assert_allclose(zo, zt, atol=1e-4, rtol=0)
    np.testing.assert_allclose(xo, xt, atol=1e-4, rtol=0)
    np.testing.assert_allclose(xcorr(zo[0], xo, head), rt, atol=1e-4, rtol=0)


def test_runtime_tracker_runs_on_frames(tmp_path: Path, rendered_sequences: Path) -> None:

    from usvdash.learn.export import export_siamfc
    from usvdash.pipeline.trackers.siamfc import make_siamfc
    from usvdash.types import Box

    torch.manual_seed(2)
    path = export_siamfc(SiamFcNet(0.25).eval(), tmp_path / "siamfc.onnx")
    tracker = make_siamfc(model=str(path))
    seq = load_dataset(rendered_sequences / "usvsim_0004_fast_manoeuvre", "got10k").sequences[0]
    frames = [_read(f) for f in seq.frames[:6]]
    with pytest.raises(RuntimeError, match="call init"):
        tracker.update(frames[0])
    tracker.init(frames[0], Box(*seq.gt[0]))
    height, width = frames[0].shape[:2]
    for frame in frames[1:]:
        result = tracker.update(frame)
        assert result.ok and result.box is not None and result.box.is_finite()
        cx, cy = result.box.center
        assert 0 <= cx <= width and 0 <= cy <= height and 0.0 <= result.score <= 1.0
    assert tracker.last_response is not None and tracker.last_response.shape == (272, 272)
    with pytest.raises(ValueError, match="differs from the init frame"):
        tracker.update(frames[1][:100])
