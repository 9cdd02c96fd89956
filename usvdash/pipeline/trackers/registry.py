"""The tracker registry: name -> ``PluginSpec`` (module, factory, params dataclass, model files).

Listing trackers (``available()``, ``describe()``) and checking a name import no tracker family,
no calibration table and no OpenCV, and load no model; ``make_tracker()`` imports the one family it
needs. Plug-ins from the ``usvdash.trackers``
entry-point group join the table (built-in names win).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from usvdash.errors import ConfigError
from usvdash.pipeline.trackers import models
from usvdash.registry import PluginSpec, Registry

if TYPE_CHECKING:  # calibration pulls in pick and OpenCV: imported in make_tracker() only
    from usvdash.pipeline.trackers.base import Tracker

GROUP = "usvdash.trackers"
"""Entry-point group of external trackers (docs/trackers.md)."""

_FAMILY = "usvdash.pipeline.trackers."
BUILTIN: dict[str, PluginSpec] = {
    "mil": PluginSpec(
        _FAMILY + "opencv_classic", "make_mil",
        "OpenCV MIL: online boosting on Haar features; slow, drifts on water (no score)",
        params=_FAMILY + "opencv_classic:MilParams",
    ),
    "kcf": PluginSpec(
        _FAMILY + "opencv_classic", "make_kcf",
        "OpenCV KCF: kernelised correlation filter; fast, fixed scale, loses targets early",
        params=_FAMILY + "opencv_classic:KcfParams",
    ),
    "csrt": PluginSpec(
        _FAMILY + "opencv_classic", "make_csrt",
        "OpenCV CSRT: discriminative correlation filter with channel/spatial reliability",
        params=_FAMILY + "opencv_classic:CsrtParams",
    ),
    "nanotrack": PluginSpec(
        _FAMILY + "nanotrack", "make_nanotrack",
        "NanoTrack v2 (cv2.TrackerNano): light Siamese tracker, the default",
        params=_FAMILY + "nanotrack:NanoTrackParams",
        needs=("nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx"),
    ),
    "nanotrack-sea": PluginSpec(
        _FAMILY + "nanotrack", "make_nanotrack_sea",
        "NanoTrack v2 fine-tuned here for the sea (usvdash train nanotrack), on onnxruntime; same speed",
        params=_FAMILY + "nanotrack:NanoTrackSeaParams",
        needs=("nanotrack_sea_backbone.onnx", "nanotrack_sea_head.onnx"),
    ),
    "vittrack": PluginSpec(
        _FAMILY + "vittrack", "make_vittrack",
        "VitTrack (cv2.TrackerVit): vision transformer; its score drops on loss",
        params=_FAMILY + "vittrack:VitTrackParams",
        needs=("vittrack.onnx",),
    ),
    "nanotrack3": PluginSpec(
        _FAMILY + "nanotrack3", "make_nanotrack3",
        "NanoTrack v3: Siamese tracker with usvdash's own pre/post-processing and "
        "widened-search re-acquisition",
        params=_FAMILY + "nanotrack3:NanoTrack3Params",
        needs=("nanotrack_v3_backbone.onnx", "nanotrack_v3_head.onnx"),
    ),
    "lightfc": PluginSpec(
        _FAMILY + "lightfc", "make_lightfc",
        "LightFC: light fully convolutional tracker on onnxruntime; the most accurate on real water",
        params=_FAMILY + "lightfc:LightFcParams",
        needs=("lightfc_backbone_fp32.onnx", "lightfc_tracking_w8a8.onnx"),
    ),
    "fusion": PluginSpec(
        _FAMILY + "fusion", "make_fusion",
        "Fusion of two or more trackers (default nanotrack3 + lightfc), arbitrated per frame by "
        "calibrated confidence and agreement",
        params=_FAMILY + "fusion:FusionParams",
        needs=("nanotrack_v3_backbone.onnx", "nanotrack_v3_head.onnx",
               "lightfc_backbone_fp32.onnx", "lightfc_tracking_w8a8.onnx"),
    ),
    "oracle": PluginSpec(
        _FAMILY + "oracle", "make_oracle",
        "Ground truth from the simulator (controller trials); ignores the pixels",
        params=_FAMILY + "oracle:OracleParams",
        injected=("ground_truth",),
    ),
    "siamfc": PluginSpec(
        _FAMILY + "siamfc", "make_siamfc",
        "SiamFC-3s (the paper's Siamese baseline), trained here on synthetic sea sequences "
        "(usvdash train siamfc); onnxruntime",
        params=_FAMILY + "siamfc:SiamFcParams",
        needs=("siamfc.onnx",),
    ),
}
"""The built-in families; ``needs`` are model files in the model cache."""

TRACKERS: Registry[Tracker] = Registry(
    "tracker", group=GROUP, check_needs=lambda spec: models.missing_reason(spec.needs)
)
for _name, _spec in BUILTIN.items():
    TRACKERS.register(_name, _spec)


def make_tracker(name: str, *, calibrated: bool = True, **params: Any) -> Tracker:
    """Build the tracker registered as ``name``.

    Args:
        name: a registry name (``available()`` lists them).
        calibrated: report ``score`` as P(IoU > 0.5) (``calibration.calibrated``) for the families
            with a table, so the loss detector, the page and the supervisor read one meaning whatever
            the tracker; False keeps the family's raw score (for fitting the tables).
        **params: fields of the family's frozen params dataclass (e.g. ``CsrtParams``).
    Returns:
        An uninitialised Tracker: call ``init(frame, box)`` first.
    Raises:
        UnknownNameError listing the names; ConfigError naming unknown params (or a plug-in
        that cannot be imported);
        ModelFileMissing / ModelFileCorrupt saying how to fetch the model files.
    """
    if not isinstance(calibrated, bool):
        raise ConfigError(f"tracker '{name}': calibrated must be true or false, got {calibrated!r}")
    spec = TRACKERS.spec(name)
    if spec.origin == "built-in":
        for file_name in spec.needs:
            models.model_path(file_name)  # raises with the fix before any import of the family
    tracker = TRACKERS.make(name, **params)
    from usvdash.pipeline.trackers import calibration

    return calibration.calibrated(name, tracker, params) if calibrated else tracker


def available() -> dict[str, str | None]:
    """``{name: None}`` for trackers ready to build, ``{name: reason}`` for the others."""
    return TRACKERS.available()


def describe() -> list[dict[str, Any]]:
    """One entry per tracker for the dashboard's select: name, description, needs_models, ready, reason."""
    return [row | {"needs_models": row["needs"]} for row in TRACKERS.describe()]
