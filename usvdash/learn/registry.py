"""The trainable models behind ``usvdash train MODEL``: name -> a ``Trainable`` (lazy, torch-free here).

A trainable model module exposes ``trainable() -> Trainable``; the registry imports it only when
``usvdash train`` runs, so listing the names needs neither torch nor the module. ``needs`` names the
modules that must be importable (torch, and the model's own module).

To add one (e.g. ``usvdash.learn.nanotrack``): write the module with a documented ``trainable()``
factory and add its ``PluginSpec`` to ``BUILTIN`` below, together with the module (the registry
meta-test imports every entry); the command line, the pair sampler, the split, checkpoints, curves
and the validation are shared.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from usvdash.registry import PluginSpec, Registry

if TYPE_CHECKING:  # annotations only: ``usvdash train --help`` loads neither numpy nor OpenCV
    import numpy as np

    from usvdash.learn.pairs import PairConfig


@dataclass(frozen=True)
class PairBatch:
    """A batch of pairs as arrays (the trainer turns them into tensors on the device).

    ``z`` ``(B, 3, exemplar, exemplar)`` and ``x`` ``(B, 3, instance, instance)`` float32 BGR 0..255;
    ``box_z``/``box_x`` ``(B, 4)`` the target's ``(cx, cy, w, h)`` in each crop's pixels.
    """

    z: np.ndarray
    x: np.ndarray
    box_z: np.ndarray
    box_x: np.ndarray


class Trainable(Protocol):
    """What ``usvdash train`` needs from a model family; ``Any`` stands for torch types."""

    name: str
    tracker: str
    """The runtime tracker (registry name) that runs the exported files."""

    def pair_config(self, params: Mapping[str, Any]) -> PairConfig:
        """Crop sizes and augmentation of its training pairs."""
        ...

    def build(self, params: Mapping[str, Any]) -> Any:
        """A fresh ``torch.nn.Module`` (params: the model's own settings, e.g. ``width``)."""
        ...

    def loss(self, model: Any, batch: Mapping[str, Any]) -> Any:
        """The scalar loss tensor of one batch (``batch``: PairBatch fields as tensors on the device)."""
        ...

    def export(self, model: Any, out_dir: Path) -> list[Path]:
        """Write the runtime's model file(s) into ``out_dir``; returns their paths."""
        ...

    def tracker_factory(self, model: Any) -> Callable[[], Any]:
        """Fresh runtime trackers (``init``/``update``) on the in-memory model, for validation."""
        ...


_LEARN = "usvdash.learn."
BUILTIN: dict[str, PluginSpec] = {
    "siamfc": PluginSpec(
        _LEARN + "siamfc", "trainable",
        "SiamFC (Bertinetto et al. 2016): AlexNet-style embedding with BN, cross correlation; "
        "runs as tracker 'siamfc'",
        needs=("torch", _LEARN + "siamfc"),
    ),
    "nanotrack": PluginSpec(
        _LEARN + "nanotrack_finetune", "trainable",
        "NanoTrack v2 fine-tuned for the sea from the published weights; runs as tracker 'nanotrack-sea'",
        needs=("torch", _LEARN + "nanotrack_finetune"),
    ),
}

TRAINABLE: Registry[Trainable] = Registry("trainable model")
for _name, _spec in BUILTIN.items():
    TRAINABLE.register(_name, _spec)
