"""The recorded JSON schemas in the form Foxglove's JSON-schema reader accepts (its rules, in Python).

Foxglove's own reader runs on real recordings in tests/integration/test_foxglove_check.py (node);
these checks need no node: every ``usvdash.*`` schema keeps to the reader's rules, and the rewrite
of pydantic's schema keeps each field's meaning (null allowed, tuples, dicts, arrays of arrays).
"""

from __future__ import annotations

from typing import Any, Literal

import pytest
from pydantic import BaseModel

from usvdash.recording import records as R
from usvdash.recording.schemas import model_schema

SCALARS = {"boolean", "string", "number", "integer"}


def _readable(schema: dict[str, Any], where: str) -> None:
    """Foxglove's parseJsonSchema: an object with ``properties``, each field one ``type`` string
    (or a ``oneOf`` of numeric constants), array items of a scalar or object type."""
    assert schema.get("type") == "object" and isinstance(schema.get("properties"), dict), where
    for name, field in schema["properties"].items():
        at = f"{where}.{name}"
        if isinstance(field.get("oneOf"), list):
            assert all(isinstance(a.get("const"), int) for a in field["oneOf"]), at
            continue
        assert "anyOf" not in field, at
        kind = field.get("type")
        assert kind in SCALARS | {"object", "array"}, f"{at}: type {kind!r}"
        if kind == "object":
            _readable(field, at)
        if kind == "array":
            items = field.get("items")
            assert isinstance(items, dict) and items.get("type") in SCALARS | {"object"}, f"{at}: items {items}"
            if items["type"] == "object":
                _readable(items, f"{at}[]")


@pytest.mark.parametrize("topic", R.TOPICS, ids=lambda t: t.name)
def test_every_recorded_schema_keeps_to_foxglove_readers_rules(topic: R.Topic) -> None:
    _readable(topic.schema, topic.name)


class _Sample(BaseModel):
    x_m: float | None
    rule: Literal["a", "b"] | None = None
    pair_m: tuple[float, float] | None = None
    ages_s: dict[str, float]
    rings_m: list[list[tuple[float, float]]]


def test_the_rewrite_keeps_each_fields_meaning() -> None:
    s = model_schema(_Sample)
    props = s["properties"]
    assert props["x_m"]["type"] == "number" and props["x_m"]["nullable"] is True
    assert props["rule"]["enum"] == ["a", "b", None] and props["rule"]["type"] == "string"
    assert props["pair_m"]["items"] == {"type": "number"} and props["pair_m"]["maxItems"] == 2
    assert props["ages_s"]["properties"] == {} and props["ages_s"]["additionalProperties"] == {"type": "number"}
    assert "rings_m" not in props and s["patternProperties"]["^rings_m$"]["items"]["type"] == "array"
    assert "rings_m" in s["required"]
    _readable(s, "_Sample")
