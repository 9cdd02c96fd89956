"""Model cards of the trackers learned here: what a model was trained and validated on (torch-free).

``usvdash train`` writes ``<model file>.json`` beside the exported file; the benchmark report reads
it back for every learned tracker it scores (its "trained on" column), and warns when a scored
sequence was among the training ones.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class CardSummary:
    """The report's view of one card."""

    trained_on: str
    validated_on: str
    train_sequences: frozenset[str]
    val_auc: float | None


def _sources(entries: list[dict[str, Any]]) -> str:
    return "; ".join(f"{e['source']} ({len(e['sequences'])} seq.)" for e in entries) or "-"


def read_card(path: Path) -> CardSummary:
    """Parse a card; ValueError naming the file when it is not one."""
    try:
        doc = json.loads(path.read_text())
        train, val = list(doc["trained_on"]), list(doc["validated_on"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a model card ({exc})") from None
    names = frozenset(n for e in train for n in e["sequences"])
    auc = doc.get("val_auc")
    return CardSummary(_sources(train), _sources(val), names, None if auc is None else float(auc))


def card_path(tracker_spec: str) -> Path | None:
    """The card of a learned tracker (``name`` or ``name@model=PATH,...``), None for the others."""
    from usvdash.bench.runner import parse_tracker_spec
    from usvdash.pipeline.trackers import models
    from usvdash.pipeline.trackers.registry import TRACKERS

    try:
        name, params = parse_tracker_spec(tracker_spec)
        spec = TRACKERS.spec(name)
    except ValueError:
        return None
    if params.get("model"):
        card = Path(str(params["model"])).expanduser().with_suffix(".json")
        return card if card.is_file() else None
    for file_name in spec.needs:
        path, _ = models.locate(file_name)
        if path is not None and path.with_suffix(".json").is_file():
            return path.with_suffix(".json")
    return None


def learned_models(trackers: list[str]) -> dict[str, CardSummary]:
    """``{tracker: card}`` for the trackers that carry a model card."""
    out: dict[str, CardSummary] = {}
    for t in trackers:
        path = card_path(t)
        if path is not None:
            try:
                out[t] = read_card(path)
            except ValueError:
                continue
    return out
