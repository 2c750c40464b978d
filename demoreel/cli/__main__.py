"""``python -m demoreel.cli``: the ``demoreel`` command."""

import sys

from demoreel.cli import main

sys.exit(main())
