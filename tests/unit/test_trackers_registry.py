"""The tracker registry: names, descriptions, params dataclasses, unknown names/params, model state."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import shutil
from pathlib import Path

import pytest

from usvdash.errors import ConfigError, ModelFileCorrupt, ModelFileMissing, UnknownNameError
from usvdash.pipeline.trackers import available, make_tracker, models
from usvdash.pipeline.trackers.registry import BUILTIN, describe

NAMES = ["mil", "kcf", "csrt", "nanotrack", "nanotrack-sea", "vittrack", "nanotrack3", "lightfc", "siamfc", "fusion",
         "oracle"]
PARAMS_CLASSES = {
    "mil": "MilParams", "kcf": "KcfParams", "csrt": "CsrtParams", "nanotrack": "NanoTrackParams",
    "vittrack": "VitTrackParams", "nanotrack3": "NanoTrack3Params", "lightfc": "LightFcParams",
    "siamfc": "SiamFcParams",
    "fusion": "FusionParams",
    "nanotrack-sea": "NanoTrackSeaParams",
    "oracle": "OracleParams",
}


def test_builtin_names_are_the_contract() -> None:
    assert sorted(BUILTIN) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_every_tracker_has_description_docstring_and_frozen_params(name: str) -> None:
    spec = BUILTIN[name]
    assert len(spec.description) > 20
    module = importlib.import_module(spec.module)
    factory = getattr(module, spec.factory)
    assert inspect.getdoc(factory), f"{spec.factory} needs a docstring"
    params_cls = getattr(module, PARAMS_CLASSES[name])
    assert dataclasses.is_dataclass(params_cls) and vars(params_cls)["__dataclass_params__"].frozen
    assert params_cls.__doc__


@pytest.mark.parametrize("name", [n for n in NAMES if n != "oracle"])
def test_unknown_params_are_named(name: str) -> None:
    with pytest.raises(ConfigError, match=f"tracker '{name}' has no parameter 'bogus_knob'; choose from: "):
        make_tracker(name, bogus_knob=1)


def test_unknown_tracker_lists_the_choices() -> None:
    with pytest.raises(UnknownNameError, match="tracker 'csrt2' unknown; choose one of: .*csrt.*nanotrack"):
        make_tracker("csrt2")


def test_bad_param_value_names_field() -> None:
    with pytest.raises(ConfigError, match="tracking_score_threshold must be in"):
        make_tracker("vittrack", tracking_score_threshold=3.0)
    with pytest.raises(ConfigError, match="oracle needs ground_truth=callable"):
        make_tracker("oracle")


def test_every_tracker_ready_after_a_plain_install() -> None:
    state = available()
    assert {n: state[n] for n in NAMES} == {n: None for n in NAMES}
    rows = {r["name"]: r for r in describe()}
    assert rows["nanotrack"]["needs_models"] == ["nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx"]
    assert rows["csrt"]["needs_models"] == [] and rows["csrt"]["ready"]


def test_missing_models_give_reason_and_fix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An install whose package lost NanoTrack v3 and LightFC (a slimmed repackaging) says which and how."""
    slim = tmp_path / "slim-package"
    slim.mkdir()
    for name in ("nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx", "vittrack.onnx"):
        shutil.copy(models.PACKAGED_DIR / name, slim / name)
    monkeypatch.setattr(models, "PACKAGED_DIR", slim)
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = available()
    assert state["csrt"] is None and state["oracle"] is None
    assert state["nanotrack"] is None and state["vittrack"] is None
    for name in ("nanotrack3", "lightfc", "fusion"):
        assert "missing" in (state[name] or "") and "usvdash models fetch" in (state[name] or "")
    with pytest.raises(ModelFileMissing, match="nanotrack_v3_backbone.onnx missing.*run: usvdash models fetch"):
        make_tracker("nanotrack3")


def test_corrupt_model_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for f in ("nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx"):
        shutil.copy(models.PACKAGED_DIR / f, tmp_path / f)
    with (tmp_path / "nanotrack_v2_head.onnx").open("r+b") as fh:
        fh.seek(1000)
        fh.write(b"\x00\x01\x02\x03")
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path))
    assert "corrupt" in (available()["nanotrack"] or "")
    with pytest.raises(ModelFileCorrupt, match="nanotrack_v2_head.onnx is corrupt.*fetch --force"):
        make_tracker("nanotrack")
