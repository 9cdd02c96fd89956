"""Display names others can tell apart: visible, one script per word, unique among live sessions.

The name shown as the control holder must not be blank to the eye (U+3164 HANGUL FILLER, U+2800
BRAILLE PATTERN BLANK, zero-width and other format characters), must not pass for another name
by mixing scripts in a word (a Cyrillic "а" inside "alice"), and must not equal a live session's
name once both are folded (NFKC and case: "Ａｌｉｃｅ" is "alice"). Built on ``unicodedata``; the
script of a letter is the first word of its Unicode name (LATIN, CYRILLIC, GREEK, CJK, ...).
Whole-script look-alikes (a name written entirely in Cyrillic letters that look Latin) are not
caught: that needs the Unicode confusables table.
"""

from __future__ import annotations

import unicodedata

_JAPANESE = frozenset({"CJK", "HIRAGANA", "KATAKANA", "KATAKANA-HIRAGANA"})
"""Scripts that mix within one Japanese word."""


def _invisible(ch: str) -> bool:
    category = unicodedata.category(ch)
    if category[0] == "C" or category in ("Zl", "Zp") or (category == "Zs" and ch != " "):
        return True
    words = unicodedata.name(ch, "").split()
    return "FILLER" in words or "BLANK" in words


def _script(ch: str) -> str | None:
    if not unicodedata.category(ch).startswith("L"):
        return None
    return unicodedata.name(ch, "UNKNOWN").split()[0]


def check_display_name(name: str) -> str:
    """The name in NFKC with runs of spaces collapsed, or ValueError saying what is wrong."""
    text = " ".join(part for part in unicodedata.normalize("NFKC", name).split(" ") if part)
    bad = next((ch for ch in text if _invisible(ch)), None)
    if bad is not None:
        raise ValueError(f"name must be visible text; U+{ord(bad):04X} "
                         f"({unicodedata.name(bad, 'unnamed')}) is not")
    if not any(unicodedata.category(ch)[0] in "LNPS" for ch in text):
        raise ValueError("name must have at least one visible letter, digit or sign")
    if unicodedata.category(text[0]).startswith("M"):
        raise ValueError("name must not start with a combining mark")
    for word in text.split(" "):
        scripts = {s for s in map(_script, word) if s is not None}
        if len(scripts) > 1 and not scripts <= _JAPANESE:
            raise ValueError(f"name mixes scripts in one word ({', '.join(sorted(scripts))}): "
                             "a look-alike of another name; write each word in one script")
    return text


def fold(name: str) -> str:
    """What two names are compared by: NFKC, case-folded, spaces collapsed."""
    return " ".join(unicodedata.normalize("NFKC", name).casefold().split())
