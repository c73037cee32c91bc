"""``python -m tpdrake.cli``: the ``tpdrake`` command."""

import sys

from tpdrake.cli import main

sys.exit(main())
