"""A bounded log of ``(t_s, text)`` supervisor events for the dashboard and trial reports."""

from __future__ import annotations

from collections import deque


class EventLog:
    """The newest ``max_events`` events, oldest first. Not locked: the facade holds its lock."""

    def __init__(self, max_events: int = 200) -> None:
        if isinstance(max_events, bool) or not isinstance(max_events, int) or max_events < 1:
            raise ValueError(f"max_events must be an int >= 1, got {max_events!r}")
        self._events: deque[tuple[float, str]] = deque(maxlen=max_events)

    def add(self, t_s: float, text: str) -> None:
        self._events.append((t_s, text))

    def items(self) -> list[tuple[float, str]]:
        return list(self._events)
