"""The COLREG decision of each encounter in a run's ``ctl_rule`` series (``rule_matches``)."""

from __future__ import annotations

import numpy as np

from usvdash.trials.metrics import encounter_decisions
from usvdash.trials.runner import RULES


def _series(*parts: tuple[str | None, float], dt: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    codes: list[int] = []
    for rule, dur in parts:
        codes += [RULES.index(rule) if rule else -1] * round(dur / dt)
    return np.arange(len(codes)) * dt, np.asarray(codes)


def test_the_first_settled_rule_is_the_decision_not_a_later_reading() -> None:
    t, r = _series((None, 5.0), ("crossing-give-way", 0.2), ("head-on", 8.0), (None, 1.0),
                   ("crossing-stand-on", 3.0), (None, 20.0))
    assert encounter_decisions(t, r) == ["head-on"]


def test_encounters_apart_get_a_decision_each() -> None:
    t, r = _series(("overtaking", 3.0), (None, 12.0), ("crossing-stand-on", 3.0))
    assert encounter_decisions(t, r) == ["overtaking", "crossing-stand-on"]


def test_a_flash_apart_is_no_encounter_unless_nothing_settles() -> None:
    t, r = _series(("overtaking", 3.0), (None, 40.0), ("crossing-stand-on", 0.3), (None, 2.0))
    assert encounter_decisions(t, r) == ["overtaking"]
    t, r = _series((None, 10.0))
    assert encounter_decisions(t, r) == []
    t, r = _series((None, 2.0), ("overtaken", 0.3), (None, 2.0))
    assert encounter_decisions(t, r) == ["overtaken"]
