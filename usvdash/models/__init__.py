"""Model files shipped inside the package: NanoTrack v2 (backbone + neck/head) and VitTrack.

Apache-2.0, with their licences (``LICENSE-*.txt``) and sha256 (``SHA256SUMS``) beside them, so a
plain install has a deep tracker without any download. The lookup order is in
``usvdash.pipeline.trackers.models``; the other model files come by ``usvdash models fetch``.
"""

from pathlib import Path

PACKAGED_DIR = Path(__file__).resolve().parent
"""The folder holding the packaged model files."""
