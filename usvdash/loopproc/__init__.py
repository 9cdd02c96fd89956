"""The control loop in its own process (``usvdash serve``): the API talks to it over a narrow,
typed, bounded channel (docs/architecture.md, "Processes").

``LoopClient`` is the API's side (an ``usvdash.operator.OperatorInterface``), ``host`` the loop
process's, ``messages`` what crosses, ``channel`` the two bounded one-way boxes, ``frames`` the
shared-memory ring of video frames and ``watchdog`` the API's judgement of the loop's health.
"""

from usvdash.loopproc.client import LoopClient, shm_prefix
from usvdash.loopproc.host import HostOptions

__all__ = ["HostOptions", "LoopClient", "shm_prefix"]
