"""``python -m lsrc_env.cli``: the ``lsrc`` command line."""

import sys

from lsrc_env.cli import main

sys.exit(main())
