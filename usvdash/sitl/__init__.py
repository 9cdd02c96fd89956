"""The closed loop through ArduPilot's own firmware (SITL): the simulator's scene, SITL's boat.

``backend.SitlBackend`` is the world, ``launch.SitlProcess`` starts the autopilot, and
``trial.run_sitl_trials`` runs the trial scenarios on it (``usvdash trial --world sitl``).
"""
