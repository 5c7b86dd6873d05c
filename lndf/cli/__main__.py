"""``python -m lndf.cli``: the ``lndf`` command."""

import sys

from lndf.cli import main

sys.exit(main())
