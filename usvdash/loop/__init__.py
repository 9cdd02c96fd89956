"""The live loop's tick as a straight line of stages, each a module with one job.

A camera frame: ``sense`` (the frame and one navigation read) -> perceive (``pipeline.perception``:
tracker, loss verdict, guidance) -> ``publish`` (video, frame record). A control period: ``sense``
(navigation, read once per tick) -> ``avoid`` (the setpoint kept clear of the scan) -> ``health``
(what the gate needs of the track) -> control, gate, actuate (``control.loop``: controller, mixer,
supervisor, actuator) -> ``publish`` (telemetry, period record). ``core.LoopCore`` runs the line;
``threads`` runs it on the wall clock for ``serve``; ``commands`` is the operator's side;
``usvdash.live`` wires it all. Values go down the line; no stage calls back up.
"""
