import sys

from usvdash.cli import main

sys.exit(main())
