"""``python -m eadex`` = the ``eadex`` command."""

import sys

from eadex.cli import main

sys.exit(main())
