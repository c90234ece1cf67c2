"""``python -m services`` is the ``wingman`` command."""

import sys

from services.cli import main

sys.exit(main())
