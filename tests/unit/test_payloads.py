"""The page's payload declarations are generated from the models and must not drift."""

from __future__ import annotations

from pathlib import Path
from typing import get_args

import pytest
from pydantic import ValidationError

from usvdash.control.supervisor.gate import Mode
from usvdash.payloads import GateMode, Status, Telemetry, VideoMeta, typescript

GENERATED = Path(__file__).resolve().parents[2] / "web" / "js" / "payloads.d.ts"


def test_web_declarations_match_the_models() -> None:
    assert GENERATED.read_text() == typescript(), (
        "web/js/payloads.d.ts is out of date: run `python -m usvdash.payloads > web/js/payloads.d.ts`"
    )


def test_every_field_is_declared_with_its_type() -> None:
    text = typescript()
    for model in (Status, Telemetry, VideoMeta):
        assert f"export interface {model.__name__} {{" in text
        for name in model.model_fields:
            assert f"  {name}: " in text, (model.__name__, name)
    # the page gets every mode the gate can decide, in the gate's own words
    modes = get_args(Mode)
    assert set(get_args(GateMode)) == set(modes)
    assert "mode: " + " | ".join(f'"{m}"' for m in get_args(GateMode)) + ";" in text
    assert "range" in modes


def test_payloads_refuse_unknown_fields_and_bad_values() -> None:
    with pytest.raises(ValidationError, match="bogus"):
        Telemetry(t_s=0.0, mode="auto", frame_t_s=None, pixel_error_x_px=None,
                  heading_error_rad=None, range_m=None, range_error_m=None, thrust_left_n=0.0,
                  thrust_right_n=0.0, usv=None, target=None, bogus=1)  # type: ignore[call-arg]
    with pytest.raises(ValidationError, match="mode"):
        Telemetry(t_s=0.0, mode="flying", frame_t_s=None, pixel_error_x_px=None,  # type: ignore[arg-type]
                  heading_error_rad=None, range_m=None, range_error_m=None, thrust_left_n=0.0,
                  thrust_right_n=0.0, usv=None, target=None)
