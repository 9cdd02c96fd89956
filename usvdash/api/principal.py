"""Who is calling: a role and a stable client id (what the control lease is held by)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Role = Literal["viewer", "operator"]


@dataclass(frozen=True)
class Principal:
    """A role and a stable id (per session for the page, per token for programs)."""

    role: Role
    client_id: str
    name: str | None = None
    """The display name given at log-in (None for programs with a Bearer token)."""

    @property
    def is_operator(self) -> bool:
        return self.role == "operator"
