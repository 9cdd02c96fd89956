"""Write the benchmark report: summary.json, details.json, report.md, report.html and the plots.

``summary.json`` is ``{tracker: {auc, op50, op75, precision, norm_precision, fps, frames}}`` in
percent, like the paper (plus ``ao, sr50, sr75`` with the GOT-10k option); ``details.json`` holds
the curves, per-sequence AUC, the per-condition breakdown and what was left out.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

from usvdash.bench import plots
from usvdash.bench.scoring import Evaluation, TrackerScore

COLUMNS = (("auc", "AUC"), ("op50", "OP50"), ("op75", "OP75"), ("precision", "Precision"),
           ("norm_precision", "Norm. Prec."))
PLOTS = ("success", "precision", "norm_precision", "speed")


def summary_dict(evaluation: Evaluation) -> dict[str, dict[str, float | int | None]]:
    out: dict[str, dict[str, float | int | None]] = {}
    for t in _ranked(evaluation):
        row: dict[str, float | int | None] = {k: round(getattr(t.summary, k), 4) for k, _ in COLUMNS}
        row["fps"] = round(t.fps, 2) if math.isfinite(t.fps) else None
        row["frames"] = t.summary.frames
        if t.got10k is not None:
            row.update({k: round(v, 4) for k, v in t.got10k.items()})
        out[t.name] = row
    return out


def _ranked(evaluation: Evaluation) -> list[TrackerScore]:
    return sorted(evaluation.trackers, key=lambda t: -t.summary.auc)


def _fmt_fps(fps: float) -> str:
    return f"{fps:.1f}" if math.isfinite(fps) else "n/a"


def markdown_table(evaluation: Evaluation) -> str:
    """The paper-style table: trackers by AUC, figures in percent, speed in FPS."""
    got = any(t.got10k is not None for t in evaluation.trackers)
    head = ["Tracker", *(label for _, label in COLUMNS), "FPS"] + (["AO", "SR0.5", "SR0.75"] if got else [])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t in _ranked(evaluation):
        cells = [t.name, *(f"{getattr(t.summary, k):.1f}" for k, _ in COLUMNS), _fmt_fps(t.fps)]
        if got:
            cells += [f"{(t.got10k or {}).get(k, float('nan')):.1f}" for k in ("ao", "sr50", "sr75")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def condition_tables(evaluation: Evaluation) -> str:
    """AUC per condition tag value (e.g. visibility: clear / fog), one table per tag key.

    Keys with a single value over the whole set (``object_class: boat``) say nothing and are skipped.
    """
    keys = sorted({k for t in evaluation.trackers for k in t.conditions})
    parts = []
    for key in keys:
        values = sorted({v for t in evaluation.trackers for v in t.conditions.get(key, {})})
        if len(values) < 2:
            continue
        head = ["Tracker", *values]
        lines = [f"**{key}** (AUC, %)", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for t in _ranked(evaluation):
            cond = t.conditions.get(key, {})
            lines.append("| " + " | ".join([t.name, *(f"{cond[v].auc:.1f}" if v in cond else "-"
                                                      for v in values)]) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def learned_table(evaluation: Evaluation) -> str:
    """Trained on / validated on for the learned trackers (their model cards), with a warning when
    a scored sequence was one of its training sequences."""
    from usvdash.learn.card import learned_models

    cards = learned_models([t.name for t in _ranked(evaluation)])
    if not cards:
        return ""
    lines = ["| Tracker | trained on | validated on | card val. AUC | scored sequences it trained on |",
             "|---|---|---|---|---|"]
    for name, card in cards.items():
        seen = sorted(set(evaluation.sequences) & card.train_sequences)
        auc = "-" if card.val_auc is None else f"{card.val_auc:.1f}"
        lines.append(f"| {name} | {card.trained_on} | {card.validated_on} | {auc} | "
                     f"{', '.join(seen) if seen else 'none'} |")
    return "\n".join(lines)


def write_report(evaluation: Evaluation, out_dir: Path, failures: Mapping[str, list[str]] | None = None,
                 title: str = "Tracker benchmark") -> dict[str, Path]:
    """Write every report file into ``out_dir``; returns their paths by name."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    scores = _ranked(evaluation)
    for kind in PLOTS[:3]:
        paths[kind] = plots.curve_plot(kind, scores, out_dir / f"{kind}.png")
    paths["speed"] = plots.speed_plot(scores, out_dir / "speed.png")

    paths["summary"] = out_dir / "summary.json"
    paths["summary"].write_text(json.dumps(summary_dict(evaluation), indent=2) + "\n")
    details = {
        "absent_rule": evaluation.absent,
        "sequences": list(evaluation.sequences),
        "excluded_sequences": evaluation.excluded,
        "dropped_trackers": list(evaluation.dropped_trackers),
        "failures": dict(failures or {}),
        "trackers": {t.name: {
            "summary": asdict(t.summary),
            "per_sequence_auc": dict(zip(t.curves.names, (t.curves.success.mean(axis=1) * 100).tolist(), strict=True)),
            "conditions": {k: {v: asdict(s) for v, s in vals.items()} for k, vals in t.conditions.items()},
        } for t in scores},
    }
    paths["details"] = out_dir / "details.json"
    paths["details"].write_text(json.dumps(details, indent=1) + "\n")

    notes = _notes(evaluation, failures)
    conditions = condition_tables(evaluation)
    md = [f"# {title}", "", f"{len(evaluation.sequences)} sequences, "
          f"{scores[0].summary.frames if scores else 0} frames per tracker; "
          f"absent-frame rule: `{evaluation.absent}`.", "", markdown_table(evaluation), ""]
    if conditions:
        md += ["## By condition", "", conditions, ""]
    learned = learned_table(evaluation)
    if learned:
        md += ["## Learned models", "", learned, ""]
    md += ["## Plots", ""] + [f"![{k}]({k}.png)" for k in PLOTS] + [""]
    if notes:
        md += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    paths["markdown"] = out_dir / "report.md"
    paths["markdown"].write_text("\n".join(md))
    paths["html"] = out_dir / "report.html"
    paths["html"].write_text(_html(evaluation, title, notes))
    return paths


def _notes(evaluation: Evaluation, failures: Mapping[str, list[str]] | None) -> list[str]:
    notes = []
    for seq, trackers in evaluation.excluded.items():
        notes.append(f"sequence `{seq}` left out for all trackers (no result from {', '.join(trackers)})")
    for t in evaluation.dropped_trackers:
        notes.append(f"tracker `{t}` has no results and is not in the table")
    for t, seqs in (failures or {}).items():
        if seqs:
            notes.append(f"tracker `{t}` crashed on {len(seqs)} sequence(s): {', '.join(seqs)} "
                         "(tracebacks in results/<tracker>/<seq>.failed.txt)")
    return notes


def _html(evaluation: Evaluation, title: str, notes: list[str]) -> str:
    got = any(t.got10k is not None for t in evaluation.trackers)
    head = ["Tracker", *(label for _, label in COLUMNS), "FPS"] + (["AO", "SR0.5", "SR0.75"] if got else [])
    rows = []
    for t in _ranked(evaluation):
        cells = [t.name, *(f"{getattr(t.summary, k):.1f}" for k, _ in COLUMNS), _fmt_fps(t.fps)]
        if got:
            cells += [f"{(t.got10k or {}).get(k, float('nan')):.1f}" for k in ("ao", "sr50", "sr75")]
        rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    images = "".join(f'<img src="{k}.png" alt="{k} plot" width="480">' for k in PLOTS)
    note_html = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    return (
        "<!doctype html><html><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title><style>body{{font-family:sans-serif;margin:2em}}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
        "td:first-child{text-align:left}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{len(evaluation.sequences)} sequences; absent-frame rule "
        f"<code>{html.escape(evaluation.absent)}</code>; figures in percent.</p>"
        "<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr></thead><tbody>"
        + "".join(rows) + f"</tbody></table><div>{images}</div>"
        + (f"<h2>Notes</h2><ul>{note_html}</ul>" if notes else "") + "</body></html>\n"
    )
