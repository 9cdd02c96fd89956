"""Model files shipped inside the package: every tracker model usvdash offers.

Apache-2.0 or MIT, with their licences (``LICENSE-*.txt``), sha256 (``SHA256SUMS``) and origins
(``NOTICE.md``) beside them, so a plain install runs every tracker without any download. The lookup
order is in ``usvdash.pipeline.trackers.models``; ``usvdash models fetch --force`` downloads updates.
"""

from pathlib import Path

PACKAGED_DIR = Path(__file__).resolve().parent
"""The folder holding the packaged model files."""
