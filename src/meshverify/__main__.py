"""``python -m meshverify``: the same command line as ``meshverify``."""

import sys

from .cli import main

sys.exit(main())
