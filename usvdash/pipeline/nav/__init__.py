"""Navigation sources: the boat's own state (attitude, speed, position, ranges) for the loop."""

from usvdash.pipeline.nav.base import NavSource
from usvdash.pipeline.nav.registry import make_nav, nav_names

__all__ = ["NavSource", "make_nav", "nav_names"]
