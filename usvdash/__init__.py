"""usvdash: vision-guided target tracking for unmanned surface vehicles."""

__version__ = "0.1.0"
