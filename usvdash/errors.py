"""Error classes on built-ins, so callers can catch them as ValueError / RuntimeError.

Messages name the field, the bad value, what is allowed, and the fix, e.g.
"tracker 'csrt2' unknown; choose one of: csrt, kcf, mil, nanotrack, vittrack".
"""

from __future__ import annotations

from collections.abc import Iterable


class ConfigError(ValueError):
    """A setting, CLI option or request field is invalid."""


class UnknownNameError(ConfigError, KeyError):
    """A name (tracker, controller, scenario, ...) is not in its registry."""

    def __init__(self, kind: str, name: str, choices: Iterable[str]) -> None:
        self.kind, self.name, self.choices = kind, name, sorted(choices)
        super().__init__(f"{kind} '{name}' unknown; choose one of: {', '.join(self.choices)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class ModelFileMissing(FileNotFoundError):
    """A tracker needs a model file that is not in the model cache (the message says how to fetch it)."""


class ModelFileCorrupt(ValueError):
    """A model file's sha256 does not match the registry."""


class ThrustWithheld(RuntimeError):
    """An actuator sent zero instead of the thrust asked (its device is unreachable or not ready);
    the message says why, and the control loop shows zero thrust with it."""


class TrackerFault(RuntimeError):
    """A tracker raised or returned garbage; the live loop treats the target as lost."""


def check_choice(kind: str, name: str, choices: Iterable[str]) -> str:
    """Return ``name`` if it is one of ``choices``, else raise UnknownNameError listing them."""
    choices = list(choices)
    if name not in choices:
        raise UnknownNameError(kind, name, choices)
    return name
