"""ASGI middleware of the operator API, one per module (as Starlette does)."""
