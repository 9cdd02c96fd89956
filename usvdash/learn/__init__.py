"""Trackers learned here, in torch (optional extra: torch)."""
