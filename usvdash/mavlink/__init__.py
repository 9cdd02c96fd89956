"""MAVLink plumbing shared by the navigation source, the autopilot actuator and the GCS camera.

``frames`` is the one place where NED/FRD become the project's ENU/FLU; ``link`` is one
connection (reader thread, latest message of each type with its arrival time, commands with
``COMMAND_ACK``), shared by everything that names the same connection string.
"""
