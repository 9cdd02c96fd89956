"""A fake ArduPilot Rover for tests and demos: the project's own boat dynamics behind real links.

``usvdash fake-autopilot`` runs the simulator's ``World`` in its own process and speaks the
ArduPilot Rover subset usvdash uses over MAVLink (``server``), with packet loss and latency
(``lossy``), and serves the rendered camera as MJPEG over HTTP (``http``), so ``usvdash serve``
can run against it through real links only. It is a composition root of its own: the only
module outside ``usvdash.sim`` besides the live loop's that builds a ``World``.
"""
